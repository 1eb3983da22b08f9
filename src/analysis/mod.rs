//! Statistics of avalanche catalogues (thesis Chapter 5): pure functions of event lists, no
//! database. `power_law` (Gutenberg–Richter, Sec. 5.4), `omori` (aftershock sequences, Sec. 5.5),
//! `failure` (conditional failure probabilities by Bayes, Eq. 5.4, Sec. 5.6).

pub mod failure;
pub mod omori;
pub mod power_law;

pub use power_law::FitError;
