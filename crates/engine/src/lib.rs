//! polydem-engine: a 2D discrete element engine for packings of convex polygons and discs,
//! after G. A. Peña, *Influence of particle shape on the global mechanical response of granular
//! packings* (Stuttgart 2008). Equation numbers in the docs are the thesis's.
//!
//! Rooms, in data-flow order: [`shape`] and [`tessellation`] make particles; [`geometry`] says
//! what touches (pure); [`contact`] turns geometry into forces; [`boundary`] adds walls, periodic
//! axes and driven layers; [`integrate`] moves the state; [`neighbor`] keeps the pair list;
//! [`world`] holds the state and the step; [`scene`] assembles worlds; [`measure`] reads them;
//! [`snapshot`] serialises them. No async, database or CLI code lives here.
//!
//! A run goes scene configuration → [`World`] → [`World::step`] → [`measure`] / [`snapshot`].
//! The state's fields are private: [`World`] and [`world::Bodies`] offer read accessors and a
//! few set-up setters, so the step's invariants (block members follow their blocks, histories
//! match the pair list, time is step · Δt) cannot be broken from outside. The types a runner
//! needs are re-exported here.
#![warn(missing_docs)]

pub mod bodies;
pub mod boundary;
pub mod contact;
pub mod geometry;
pub mod integrate;
pub mod isa;
pub mod math;
pub mod measure;
pub mod neighbor;
pub mod scene;
pub mod shape;
pub mod snapshot;
pub mod team;
pub mod tessellation;
pub mod world;

pub use contact::{Material, TangentialModel};
pub use integrate::Integrator;
pub use scene::{
    preparation_box, slow_shear, timestep_info, MaterialSpec, PreparationBox, SceneBuilder,
    SceneError, SlowShearConfig, TimeStep, TimestepInfo,
};
pub use tessellation::StretchAxis;
pub use world::World;
