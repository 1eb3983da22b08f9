//! The quantities a run can sample: one column of `samples` each, named once here.
//!
//! `samples` is one wide table whose quantity columns are all nullable: an experiment fills the
//! columns it measures and leaves the others NULL, so `SELECT strain, sin_phi, void_ratio FROM
//! samples WHERE run_id = 3` works whatever kind of experiment run 3 is. The migration that
//! creates the table and [`Quantity::ALL`] must agree; a test checks that they do.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A sampled quantity (SI units; 2D, so stresses are forces per length).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Simulated time t = step · Δt (s).
    Time,
    /// The experiment's strain measure: γ = D_x/h of a shear cell (Sec. 4.3, 5.2).
    Strain,
    /// Kinetic energy E_k of the free particles, translational + rotational (J, Eq. 6.1).
    KineticEnergy,
    /// The rotational part of E_k (J).
    RotationalEnergy,
    /// Elastic energy stored in the contacts, Σ ½ (k_n δ² + k_t ξ²), δ = A/l_c (J).
    StoredEnergy,
    /// Number of touching pairs N_c.
    Contacts,
    /// Fraction of contacts at the Coulomb limit n_s.
    SlidingFraction,
    /// Shear force F_s on the driving boundary (N).
    ShearForce,
    /// Normal force F_n on the driving boundary (N).
    NormalForce,
    /// σ_xx of the contact stress tensor σ = (1/V) Σ l ⊗ f, compression positive (N/m, Sec. 2.8).
    StressXx,
    /// σ_yy (N/m).
    StressYy,
    /// σ_xy, symmetrised (N/m).
    StressXy,
    /// Mean stress p′ = (σ₁ + σ₂)/2 (N/m, Sec. 3.3).
    MeanStress,
    /// Deviatoric stress q = σ₁ − σ₂ (N/m, Sec. 3.3).
    DeviatoricStress,
    /// sin φ = (σ₁ − σ₂)/(σ₁ + σ₂) (Sec. 3.2).
    SinPhi,
    /// Void ratio e = V_v/V_s (Sec. 3.3).
    VoidRatio,
    /// Coordination number Z = 2 N_c / N, contacts per particle over all N particles (Sec. 2.8).
    Coordination,
    /// Largest E_k reached at any step since the previous sample (J): the peaks of the
    /// avalanche signal that a coarse output interval would miss (Sec. 5.3).
    KineticEnergyPeak,
    /// ⟨F⟩_xx of the mean fabric tensor ⟨F⟩ = (1/N_p) Σ_p Σ_c n̂⊗n̂ over contact normals
    /// (Eq. 2.16–2.17); trace = Z. In a biaxial test the thesis's axial direction 1 is y.
    FabricXx,
    /// ⟨F⟩_yy.
    FabricYy,
    /// ⟨F⟩_xy.
    FabricXy,
    /// θ_F: major principal direction of ⟨F⟩, degrees from +x in [0, 180) (Sec. 2.8).
    FabricAngle,
    /// ⟨I⟩_xx of the mean inertia tensor, ρ t ∫(δ_ij r² − x_i x_j) dA per particle (kg·m²,
    /// Eq. 2.18–2.19).
    InertiaXx,
    /// ⟨I⟩_yy (kg·m²).
    InertiaYy,
    /// ⟨I⟩_xy (kg·m²).
    InertiaXy,
    /// θ_I: mean long-axis direction of the particles (the axis of least moment of ⟨I⟩),
    /// degrees from +x in [0, 180) (Sec. 2.8, Fig. 4.7).
    InertiaAngle,
    /// θ_σ: major principal direction of the contact stress tensor, degrees in [0, 180).
    StressAngle,
    /// Mean stress of the viscous part of the contact forces (N/m): what the contact damping
    /// adds to p′; small in a quasi-static test.
    ViscousMeanStress,
    /// Axial strain ε₁ = (L₁⁰ − L₁)/L₁⁰ of a biaxial test (Eq. 3.1; 1 = vertical).
    Strain1,
    /// Lateral strain ε₂ = (L₂⁰ − L₂)/L₂⁰ (Eq. 3.2).
    Strain2,
    /// Axial boundary stress σ₁: the force on the top and bottom walls per length (N/m).
    Sigma1,
    /// Lateral boundary stress σ₂: the force on the side walls per length (N/m).
    Sigma2,
    /// Volume V (area, m²) of the sample: between the walls, or between the driven layers.
    Volume,
    /// Mean accumulated rotation ⟨Θ⟩ of the free particles since the test began (rad,
    /// Sec. 3.2).
    RotationMean,
    /// Mean absolute accumulated rotation ⟨|Θ|⟩ (rad).
    RotationAbsMean,
    /// Phase of a protocol with stages: 0 gravity, 1 compression, 2 relaxation, 3 the test.
    Phase,
    /// ⟨F^l⟩_xx of the fabric of the thesis's contact vectors l^c, from each particle's
    /// centroid to its contact points (Eq. 2.16–2.17, Fig. 2.9a); trace = Z. It follows an
    /// elongated grain's long axis where the normals' fabric ([`Quantity::FabricXx`]) stands
    /// across it (Sec. 4.1, Fig. 4.19).
    FabricLXx,
    /// ⟨F^l⟩_yy.
    FabricLYy,
    /// ⟨F^l⟩_xy.
    FabricLXy,
    /// θ_F of the thesis: major principal direction of ⟨F^l⟩, degrees from +x in [0, 180).
    FabricLAngle,
}

impl Quantity {
    /// Every quantity, in column order of `samples`.
    pub const ALL: [Quantity; 40] = [
        Quantity::Time,
        Quantity::Strain,
        Quantity::KineticEnergy,
        Quantity::RotationalEnergy,
        Quantity::StoredEnergy,
        Quantity::Contacts,
        Quantity::SlidingFraction,
        Quantity::ShearForce,
        Quantity::NormalForce,
        Quantity::StressXx,
        Quantity::StressYy,
        Quantity::StressXy,
        Quantity::MeanStress,
        Quantity::DeviatoricStress,
        Quantity::SinPhi,
        Quantity::VoidRatio,
        Quantity::Coordination,
        Quantity::KineticEnergyPeak,
        Quantity::FabricXx,
        Quantity::FabricYy,
        Quantity::FabricXy,
        Quantity::FabricAngle,
        Quantity::InertiaXx,
        Quantity::InertiaYy,
        Quantity::InertiaXy,
        Quantity::InertiaAngle,
        Quantity::StressAngle,
        Quantity::ViscousMeanStress,
        Quantity::Strain1,
        Quantity::Strain2,
        Quantity::Sigma1,
        Quantity::Sigma2,
        Quantity::Volume,
        Quantity::RotationMean,
        Quantity::RotationAbsMean,
        Quantity::Phase,
        Quantity::FabricLXx,
        Quantity::FabricLYy,
        Quantity::FabricLXy,
        Quantity::FabricLAngle,
    ];

    /// An axis label: what the quantity is, its symbol, and its unit (2D, so stresses are
    /// forces per length and volumes are areas).
    pub fn label(self) -> &'static str {
        match self {
            Quantity::Time => "time t (s)",
            Quantity::Strain => "strain",
            Quantity::KineticEnergy => "kinetic energy E_k (J)",
            Quantity::RotationalEnergy => "rotational kinetic energy (J)",
            Quantity::StoredEnergy => "elastic energy in the contacts (J)",
            Quantity::Contacts => "contacts N_c",
            Quantity::SlidingFraction => "sliding contacts n_s",
            Quantity::ShearForce => "shear force F_s (N)",
            Quantity::NormalForce => "normal force F_n (N)",
            Quantity::StressXx => "stress σ_xx (N/m)",
            Quantity::StressYy => "stress σ_yy (N/m)",
            Quantity::StressXy => "stress σ_xy (N/m)",
            Quantity::MeanStress => "mean stress p′ (N/m)",
            Quantity::DeviatoricStress => "deviatoric stress q (N/m)",
            Quantity::SinPhi => "sin φ",
            Quantity::VoidRatio => "void ratio e",
            Quantity::Coordination => "coordination number Z",
            Quantity::KineticEnergyPeak => "peak kinetic energy (J)",
            Quantity::FabricXx => "fabric F_xx",
            Quantity::FabricYy => "fabric F_yy",
            Quantity::FabricXy => "fabric F_xy",
            Quantity::FabricAngle => "fabric direction θ_F (°)",
            Quantity::InertiaXx => "inertia I_xx (kg m²)",
            Quantity::InertiaYy => "inertia I_yy (kg m²)",
            Quantity::InertiaXy => "inertia I_xy (kg m²)",
            Quantity::InertiaAngle => "long-axis direction θ_I (°)",
            Quantity::StressAngle => "stress direction θ_σ (°)",
            Quantity::ViscousMeanStress => "viscous mean stress (N/m)",
            Quantity::Strain1 => "axial strain ε₁",
            Quantity::Strain2 => "lateral strain ε₂",
            Quantity::Sigma1 => "axial stress σ₁ (N/m)",
            Quantity::Sigma2 => "lateral stress σ₂ (N/m)",
            Quantity::Volume => "volume V (m²)",
            Quantity::RotationMean => "mean rotation ⟨Θ⟩ (rad)",
            Quantity::RotationAbsMean => "mean absolute rotation ⟨|Θ|⟩ (rad)",
            Quantity::Phase => "phase",
            Quantity::FabricLXx => "contact-vector fabric F^l_xx",
            Quantity::FabricLYy => "contact-vector fabric F^l_yy",
            Quantity::FabricLXy => "contact-vector fabric F^l_xy",
            Quantity::FabricLAngle => "contact-vector fabric direction θ_F (°)",
        }
    }

    /// The column name in `samples`.
    pub fn column(self) -> &'static str {
        match self {
            Quantity::Time => "time",
            Quantity::Strain => "strain",
            Quantity::KineticEnergy => "kinetic_energy",
            Quantity::RotationalEnergy => "rotational_energy",
            Quantity::StoredEnergy => "stored_energy",
            Quantity::Contacts => "contacts",
            Quantity::SlidingFraction => "sliding_fraction",
            Quantity::ShearForce => "shear_force",
            Quantity::NormalForce => "normal_force",
            Quantity::StressXx => "stress_xx",
            Quantity::StressYy => "stress_yy",
            Quantity::StressXy => "stress_xy",
            Quantity::MeanStress => "mean_stress",
            Quantity::DeviatoricStress => "deviatoric_stress",
            Quantity::SinPhi => "sin_phi",
            Quantity::VoidRatio => "void_ratio",
            Quantity::Coordination => "coordination",
            Quantity::KineticEnergyPeak => "kinetic_energy_peak",
            Quantity::FabricXx => "fabric_xx",
            Quantity::FabricYy => "fabric_yy",
            Quantity::FabricXy => "fabric_xy",
            Quantity::FabricAngle => "fabric_angle",
            Quantity::InertiaXx => "inertia_xx",
            Quantity::InertiaYy => "inertia_yy",
            Quantity::InertiaXy => "inertia_xy",
            Quantity::InertiaAngle => "inertia_angle",
            Quantity::StressAngle => "stress_angle",
            Quantity::ViscousMeanStress => "viscous_mean_stress",
            Quantity::Strain1 => "strain_1",
            Quantity::Strain2 => "strain_2",
            Quantity::Sigma1 => "sigma_1",
            Quantity::Sigma2 => "sigma_2",
            Quantity::Volume => "volume",
            Quantity::RotationMean => "rotation_mean",
            Quantity::RotationAbsMean => "rotation_abs_mean",
            Quantity::Phase => "phase",
            Quantity::FabricLXx => "fabric_l_xx",
            Quantity::FabricLYy => "fabric_l_yy",
            Quantity::FabricLXy => "fabric_l_xy",
            Quantity::FabricLAngle => "fabric_l_angle",
        }
    }

    /// Whether the column holds whole numbers (SQLite INTEGER) rather than REAL.
    pub fn is_integer(self) -> bool {
        matches!(self, Quantity::Contacts | Quantity::Phase)
    }
}

/// One row of `samples`: the step and the quantities measured at it, by name. Quantities an
/// experiment does not measure are absent (NULL in the table).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Step number.
    pub step: u64,
    /// Measured values by quantity; integer quantities hold whole numbers.
    pub values: BTreeMap<Quantity, f64>,
}

impl Sample {
    /// An empty row at `step`.
    pub fn at(step: u64) -> Self {
        Self {
            step,
            values: BTreeMap::new(),
        }
    }

    /// Set a quantity.
    pub fn set(&mut self, q: Quantity, value: f64) -> &mut Self {
        self.values.insert(q, value);
        self
    }

    /// A quantity's value, if measured.
    pub fn get(&self, q: Quantity) -> Option<f64> {
        self.values.get(&q).copied()
    }
}
