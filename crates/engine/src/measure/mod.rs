//! Read-only measurements of a [`crate::world::World`] (Sec. 2.8): pure functions of the state,
//! so a sample taken after a resume equals the one an uninterrupted run takes.

pub mod contacts;
pub mod energy;
pub mod stress;

pub use contacts::{contact_summary, ContactSummary};
pub use energy::{kinetic_energy, KineticEnergy};
pub use stress::StressTensor;
