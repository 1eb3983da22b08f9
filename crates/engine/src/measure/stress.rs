//! The contact stress tensor and the invariants the thesis plots (Sec. 2.8, 3.2–3.3).

use crate::math::Real;

/// σ = (1/V) Σ_c l_c ⊗ f_c over the contacts, symmetrised, compression positive (Sec. 2.8), with
/// its principal values σ₁ ≥ σ₂.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StressTensor {
    /// σ_xx (N/m in 2D).
    pub xx: Real,
    /// σ_yy.
    pub yy: Real,
    /// σ_xy = σ_yx (the symmetric part).
    pub xy: Real,
}

impl StressTensor {
    /// From the contact moment Σ l ⊗ f ([`super::ContactSummary::moment`], branch i→j times
    /// the force on j) over the volume (area) `volume` it acts in.
    pub fn from_moment(moment: &[[Real; 2]; 2], volume: Real) -> Self {
        Self {
            xx: moment[0][0] / volume,
            yy: moment[1][1] / volume,
            xy: 0.5 * (moment[0][1] + moment[1][0]) / volume,
        }
    }

    /// Principal values (σ₁, σ₂), σ₁ ≥ σ₂.
    pub fn principal(&self) -> (Real, Real) {
        let c = 0.5 * (self.xx + self.yy);
        let r = (0.25 * (self.xx - self.yy).powi(2) + self.xy * self.xy).sqrt();
        (c + r, c - r)
    }

    /// Mean stress p′ = (σ₁ + σ₂)/2.
    pub fn mean(&self) -> Real {
        0.5 * (self.xx + self.yy)
    }

    /// Deviatoric stress q = σ₁ − σ₂ (Sec. 3.3; q/p′ = 2 sin φ, Eq. 3.7).
    pub fn deviator(&self) -> Real {
        let (s1, s2) = self.principal();
        s1 - s2
    }

    /// Mobilised friction sin φ = (σ₁ − σ₂)/(σ₁ + σ₂) (Sec. 3.2); 0 for a stress-free packing.
    pub fn sin_phi(&self) -> Real {
        let (s1, s2) = self.principal();
        if s1 + s2 == 0.0 {
            0.0
        } else {
            (s1 - s2) / (s1 + s2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn principal_values_of_a_rotated_uniaxial_stress() {
        // σ₁ = 3, σ₂ = 1 rotated by 30°: invariants do not depend on the frame.
        let (a, s1, s2) = (std::f64::consts::PI / 6.0, 3.0, 1.0);
        let (c, s) = (a.cos(), a.sin());
        let m = [
            [s1 * c * c + s2 * s * s, (s1 - s2) * c * s],
            [(s1 - s2) * c * s, s1 * s * s + s2 * c * c],
        ];
        let t = StressTensor::from_moment(&m, 1.0);
        let (p1, p2) = t.principal();
        assert!((p1 - 3.0).abs() < 1e-12 && (p2 - 1.0).abs() < 1e-12);
        assert!((t.mean() - 2.0).abs() < 1e-12);
        assert!((t.deviator() - 2.0).abs() < 1e-12);
        assert!((t.sin_phi() - 0.5).abs() < 1e-12);
        assert!((t.deviator() / t.mean() - 2.0 * t.sin_phi()).abs() < 1e-12);
    }
}
