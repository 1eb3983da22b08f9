//! Avalanche events: one row of `avalanches` each (thesis Sec. 5.3, Eq. 5.2). Written by the
//! worker in the same transaction as the checkpoint that follows them, like samples, so a kill
//! and a resume neither lose nor repeat one.

use serde::Serialize;

/// One avalanche of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Avalanche {
    /// Step of the first reading above E_k⁰.
    pub start_step: u64,
    /// Step of the first reading back at or below E_k⁰.
    pub end_step: u64,
    /// Simulated time at the start (s).
    pub start_time: f64,
    /// End time minus start time (s).
    pub duration: f64,
    /// Strain γ at the start.
    pub start_strain: f64,
    /// Largest E_k of the event (J).
    pub peak_kinetic_energy: f64,
    /// E_r = Σ E_k over the event's readings (J, Eq. 5.2); depends on the interval.
    pub released_energy: f64,
    /// ∫ E_k dt ≈ Σ E_k Δt (J s); independent of the interval as Δt → 0.
    pub energy_integral: f64,
    /// The detector's interval Δt between readings (s).
    pub interval: f64,
    /// The level E_k⁰ the event rose above (J).
    pub threshold: f64,
    /// Drop of F_s/F_n from the reading before the start to the end.
    pub friction_drop: f64,
    /// Drop of the stored energy Σ ½ (k_n δ² + k_t ξ²) from start to end (J).
    pub stored_energy_drop: f64,
    /// Fraction of sliding contacts at the start.
    pub sliding_before: f64,
    /// Fraction of sliding contacts at the end.
    pub sliding_after: f64,
    /// Stiffness Δτ/Δγ over the strain increment dγ = 0.0016 (thesis Sec. 5.6) before the start
    /// (N/m), τ = F_s/L; `None` when there is no reading that far back.
    pub stiffness_before: Option<f64>,
}
