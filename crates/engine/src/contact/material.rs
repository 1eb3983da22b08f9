//! Material parameters and the damping convention.
//!
//! Viscous force f_v = −m_r (ν_n v_n n̂ + ν_t v_t t̂) with ν in 1/s and m_r = (1/m_i + 1/m_j)⁻¹,
//! so ε_n = exp(−π / sqrt(4 k_n / (m_r ν_n²) − 1)) (Eq. 2.9 in this convention) and
//! t_c = π / sqrt(ω₀² − η²), ω₀ = sqrt(k_n/m_r), η = ν_n/2 (Eq. 2.15).

use crate::math::Real;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A parameter outside its physical range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MaterialError {
    /// The named value is outside the allowed range.
    #[error("{name} = {value} is out of range: {allowed}")]
    OutOfRange {
        /// Parameter name as in job files.
        name: &'static str,
        /// The offending value.
        value: Real,
        /// The allowed range, in words.
        allowed: &'static str,
    },
}

fn check(
    name: &'static str,
    value: Real,
    ok: bool,
    allowed: &'static str,
) -> Result<(), MaterialError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(MaterialError::OutOfRange {
            name,
            value,
            allowed,
        })
    }
}

/// How a scene gives its contact damping.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DampingSpec {
    /// Restitution coefficients; ν is derived with m_r of two particles of the mean mass,
    /// m_r = ⟨m⟩/2 (a head-on collision of two mean particles then reproduces ε exactly).
    Restitution {
        /// Normal restitution ε_n ∈ (0, 1].
        eps_n: Real,
        /// Tangential restitution ε_t ∈ (0, 1].
        eps_t: Real,
    },
    /// The Chapter 5 parameterisation: ε_n gives ν_n (with m_r = ⟨m⟩/2) and ν_t = ratio · ν_n
    /// (the thesis takes ν_t/ν_n = k_t/k_n, so that ε_t/ε_n = 1.0053).
    NormalRestitution {
        /// Normal restitution ε_n ∈ (0, 1].
        eps_n: Real,
        /// ν_t/ν_n ≥ 0.
        nu_t_over_nu_n: Real,
    },
    /// Viscosities ν_n, ν_t in 1/s directly.
    Viscosity {
        /// Normal damping ν_n ≥ 0.
        nu_n: Real,
        /// Tangential damping ν_t ≥ 0.
        nu_t: Real,
    },
}

/// Resolved contact material: everything the force kernel reads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Normal stiffness k_n (N/m).
    pub kn: Real,
    /// Tangential stiffness k_t (N/m).
    pub kt: Real,
    /// Friction coefficient μ.
    pub mu: Real,
    /// Normal viscosity ν_n (1/s).
    pub nu_n: Real,
    /// Tangential viscosity ν_t (1/s).
    pub nu_t: Real,
    /// Background damping ν_b (1/s), Sec. 4.3.1: f = −m ν_b v, τ = −I ν_b ω.
    pub nu_b: Real,
}

impl Material {
    /// Resolve a material from stiffness, friction and damping; `mean_mass` is ⟨m⟩ of the scene.
    pub fn new(
        kn: Real,
        kt_over_kn: Real,
        mu: Real,
        damping: DampingSpec,
        nu_b: Real,
        mean_mass: Real,
    ) -> Result<Self, MaterialError> {
        check("kn", kn, kn > 0.0, "k_n > 0 N/m")?;
        check("kt_over_kn", kt_over_kn, kt_over_kn >= 0.0, "k_t/k_n >= 0")?;
        check("mu", mu, mu >= 0.0, "μ >= 0")?;
        check("nu_b", nu_b, nu_b >= 0.0, "ν_b >= 0 1/s")?;
        check(
            "mean mass",
            mean_mass,
            mean_mass > 0.0,
            "> 0 kg (density and thickness > 0)",
        )?;
        let kt = kn * kt_over_kn;
        let m_r = 0.5 * mean_mass;
        let (nu_n, nu_t) = match damping {
            DampingSpec::Restitution { eps_n, eps_t } => {
                check("eps_n", eps_n, eps_n > 0.0 && eps_n <= 1.0, "0 < ε_n <= 1")?;
                check("eps_t", eps_t, eps_t > 0.0 && eps_t <= 1.0, "0 < ε_t <= 1")?;
                (
                    viscosity_from_restitution(eps_n, kn, m_r),
                    viscosity_from_restitution(eps_t, kt, m_r),
                )
            }
            DampingSpec::NormalRestitution {
                eps_n,
                nu_t_over_nu_n,
            } => {
                check("eps_n", eps_n, eps_n > 0.0 && eps_n <= 1.0, "0 < ε_n <= 1")?;
                check(
                    "nu_t_over_nu_n",
                    nu_t_over_nu_n,
                    nu_t_over_nu_n >= 0.0,
                    "ν_t/ν_n >= 0",
                )?;
                let nu_n = viscosity_from_restitution(eps_n, kn, m_r);
                (nu_n, nu_n * nu_t_over_nu_n)
            }
            DampingSpec::Viscosity { nu_n, nu_t } => {
                check("nu_n", nu_n, nu_n >= 0.0, "ν_n >= 0 1/s")?;
                check("nu_t", nu_t, nu_t >= 0.0, "ν_t >= 0 1/s")?;
                (nu_n, nu_t)
            }
        };
        check(
            "nu_n",
            nu_n,
            nu_n * nu_n < 4.0 * kn / m_r,
            "under-damped: ν_n² < 4 k_n / m_r (ε_n > 0)",
        )?;
        Ok(Self {
            kn,
            kt,
            mu,
            nu_n,
            nu_t,
            nu_b,
        })
    }
}

/// ν from ε for a spring k and reduced mass m_r, inverting Eq. 2.9 in this module's convention:
/// with L = −ln ε / π, ν = 2 ω₀ L / sqrt(1 + L²).
pub fn viscosity_from_restitution(eps: Real, k: Real, m_r: Real) -> Real {
    if k == 0.0 {
        return 0.0;
    }
    let l = -eps.ln() / PI;
    2.0 * (k / m_r).sqrt() * l / (1.0 + l * l).sqrt()
}

/// ε from ν (Eq. 2.9 in this module's convention).
pub fn restitution_from_viscosity(nu: Real, k: Real, m_r: Real) -> Real {
    if nu == 0.0 {
        return 1.0;
    }
    (-PI / (4.0 * k / (m_r * nu * nu) - 1.0).sqrt()).exp()
}

/// Contact duration t_c = π / sqrt(ω₀² − η²) (Eq. 2.15) for a pair of reduced mass m_r.
pub fn contact_time(kn: Real, m_r: Real, nu_n: Real) -> Real {
    let eta = 0.5 * nu_n;
    PI / (kn / m_r - eta * eta).sqrt()
}

/// Characteristic oscillation period t_s = 2π sqrt(m_min / k_n) (Eq. 2.14).
pub fn oscillation_period(kn: Real, m_min: Real) -> Real {
    2.0 * PI * (m_min / kn).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn restitution_roundtrip_and_thesis_ratio() {
        let (kn, m) = (400.0, 3.0);
        let nu = viscosity_from_restitution(0.9875, kn, m / 2.0);
        assert!((restitution_from_viscosity(nu, kn, m / 2.0) - 0.9875).abs() < 1e-14);
        // Sec. 6.2: k_t/k_n = 1/3 and ν_t/ν_n = k_t/k_n give ε_t/ε_n = 1.0053.
        let et = restitution_from_viscosity(nu / 3.0, kn / 3.0, m / 2.0);
        assert!((et / 0.9875 - 1.0053).abs() < 1e-4, "{}", et / 0.9875);
    }

    #[test]
    fn bad_values_are_named() {
        let d = DampingSpec::Restitution {
            eps_n: 1.2,
            eps_t: 0.5,
        };
        let e = Material::new(1.0, 0.3, 0.5, d, 0.0, 1.0).unwrap_err();
        assert!(e.to_string().contains("eps_n = 1.2"), "{e}");
        let e = Material::new(-1.0, 0.3, 0.5, d, 0.0, 1.0).unwrap_err();
        assert!(e.to_string().contains("kn = -1"), "{e}");
    }
}
