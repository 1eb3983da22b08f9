//! Statistics of simulation output, pure functions with no database.
//!
//! Avalanche catalogues (thesis Chapter 5): `catalogue` (events rebuilt from a run's recorded
//! signal under any level and interval), `power_law` (Gutenberg–Richter, Sec. 5.4), `omori`
//! (aftershock sequences, Sec. 5.5), `stationary_level` (the level E_k⁰ between avalanches,
//! Sec. 5.3), `failure` (conditional failure probabilities by Bayes,
//! Eq. 5.4, Sec. 5.6). Packings under large deformation (Chapter 3): `critical_state`
//! (steady-state detection, the critical state line of Eq. 3.6 and M of Eq. 3.7, Sec. 3.3.1),
//! `mohr_coulomb` (the failure envelope of peak states and the friction law of Fig. 3.15,
//! Sec. 3.3.3), `shear_band` (the inclination of the band a displacement field localises on,
//! Sec. 3.3.2); under small deformation, `dropoffs` (the collapses of the sliding contacts and
//! their frequency, Sec. 3.2).

pub mod catalogue;
pub mod critical_state;
pub mod dropoffs;
pub mod failure;
pub mod mohr_coulomb;
pub mod omori;
pub mod power_law;
pub mod relaxation;
pub mod shear_band;
pub mod stationary_level;

pub use critical_state::PackingError;
pub use power_law::FitError;
