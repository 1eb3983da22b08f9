//! Contact laws: turn contact geometry and relative motion into forces. Never moves particles.
//!
//! A contact model is composed of slots run in order — normal elastic, tangential spring with
//! Coulomb limit, viscous damping — in the manner of LAMMPS GRANULAR; the same model serves
//! particle–particle and particle–wall contacts. Parameters live in [`material`], per-contact
//! state in [`history`], geometry in `crate::geometry`.

pub mod history;
pub mod law;
pub mod material;
pub mod normal;
pub mod tangential;

pub use history::ContactHistory;
pub use material::{DampingSpec, Material, MaterialError};
pub use normal::NormalModel;
pub use tangential::TangentialModel;
