//! Read-only measurements of a [`crate::world::World`] (Sec. 2.8): pure functions of the state,
//! so a sample taken after a resume equals the one an uninterrupted run takes.
//!
//! [`fabric`](mod@fabric) holds the tensors of Sec. 2.8: the contact list with forces, the fabric
//! tensor, the stress split into elastic and viscous parts, and the inertia tensors with the
//! particle orientations.
//!
//! [`health`](mod@health) tells a healthy state from one that has blown up (non-finite numbers,
//! overlaps too deep for the contact model, energy growth without driving).

pub mod contacts;
pub mod energy;
pub mod envelope;
pub mod fabric;
pub mod health;
pub mod step_check;
pub mod stress;

pub use contacts::{contact_summary, ContactSummary};
pub use energy::{kinetic_energy, KineticEnergy};
pub use fabric::{
    contact_points, contact_vector_fabric, fabric, mean_inertia, mean_orientation, orientation_of,
    particle_inertia, particle_orientation, stress_parts, ContactPoint, StressParts, Tensor2,
};
pub use health::{HealthError, Limits, Monitor};
pub use step_check::{step_error, StepError};
pub use stress::StressTensor;
