//! Boundaries (Sec. 2.6) and the other forces from outside the contact network: rigid
//! frictionless walls, periodic axes, driven rigid layers, external loads and background damping.
//!
//! Their parts of the step, called by [`crate::world::World::step`]:
//! - predict: walls and block heights take the integrator's predictor; strain-controlled walls
//!   and the horizontal block motion are then set from the time (never accumulated);
//! - forces, after the pair contacts: wall contacts through the normal slot of the contact law
//!   ([`crate::contact::law::normal_force`]; no tangential slot, walls are frictionless), then
//!   background damping, then external loads;
//! - correct: stress-controlled walls and loaded blocks integrate their own equation of motion;
//!   block members are then reset to their block's rigid motion.
//!
//! Periodic axes add no forces: they only give the neighbour list its minimum-image shifts.

pub mod driven;
pub mod loads;
pub mod periodic;
pub mod wall;

pub use driven::{BlockVertical, DrivenBlock};
pub use loads::{BodyLoad, LoadKind};
pub use periodic::Periodic;
pub use wall::{Wall, WallControl, WallLength};
