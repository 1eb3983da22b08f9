//! Macroscopic friction of packings (thesis Sec. 3.3.3, Figs. 3.14–3.15): the Mohr–Coulomb
//! envelope of the peak states of biaxial tests at several confining pressures, and the
//! dependence of the peak friction angle on the interparticle friction angle.
//!
//! # Envelope
//!
//! A peak state with principal stresses σ₁ ≥ σ₂ (compression positive) is the Mohr circle of
//! centre `s = (σ₁ + σ₂)/2` and radius `t = (σ₁ − σ₂)/2` ([`Circle`]). The linear failure
//! surface `τ = c + σ tan φ` is tangent to a circle when the circle's centre lies at the
//! distance `t` from the line, `t = s sin φ + c cos φ`. [`envelope`] fits this line to the
//! circles of several tests by linear least squares in (s, t): slope `A = sin φ`, intercept
//! `B = c cos φ`, so `φ = asin A` and `c = B/√(1 − A²)`, with standard errors propagated from
//! the covariance of (A, B). With circles of one pressure only the cohesion cannot be told from
//! the friction; [`envelope_without_cohesion`] then assumes `c = 0` (`t = s sin φ`).
//!
//! # Friction law
//!
//! Fig. 3.15 relates the peak friction angle to the interparticle one, `φ_micro = atan μ`, by
//! the power law `φ_peak = 5.5 φ_micro^0.53 + 6` (degrees, [`THESIS_LAW`]). [`fit_friction_law`]
//! fits `φ_peak = a φ_micro^b + d`: for each `b` on a grid the model is linear in (a, d), solved
//! by least squares; the `b` of the smallest residual is refined by golden-section search.

#![warn(missing_docs)]

use super::critical_state::{check_points, line_fit, PackingError};

/// A Mohr circle in the (σ, τ) plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre `s = (σ₁ + σ₂)/2` (N/m): the mean stress p′.
    pub s: f64,
    /// Radius `t = |σ₁ − σ₂|/2` (N/m): half the deviatoric stress q.
    pub t: f64,
}

impl Circle {
    /// The circle of principal stresses σ₁, σ₂ (either order).
    pub fn from_principal(sigma_1: f64, sigma_2: f64) -> Self {
        Self {
            s: 0.5 * (sigma_1 + sigma_2),
            t: 0.5 * (sigma_1 - sigma_2).abs(),
        }
    }

    /// The circle of mean stress p′ and deviatoric stress q: σ₁,₂ = p′ ± q/2.
    pub fn from_invariants(p: f64, q: f64) -> Self {
        Self {
            s: p,
            t: 0.5 * q.abs(),
        }
    }

    /// The principal stresses (σ₁, σ₂) = (s + t, s − t).
    pub fn principal(&self) -> (f64, f64) {
        (self.s + self.t, self.s - self.t)
    }

    /// The mobilised `sin φ = t/s = (σ₁ − σ₂)/(σ₁ + σ₂)`.
    pub fn sin_phi(&self) -> f64 {
        self.t / self.s
    }
}

/// The index of the peak (the first largest finite value) of a `sin φ` series; `None` if no
/// value is finite.
pub fn peak_index(sin_phi: &[f64]) -> Option<usize> {
    sin_phi
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .fold(None, |best: Option<(usize, f64)>, (i, &v)| match best {
            Some((_, b)) if b >= v => best,
            _ => Some((i, v)),
        })
        .map(|(i, _)| i)
}

/// The interparticle friction angle `φ_micro = atan μ` in degrees (Sec. 3.3.3).
pub fn micro_friction_angle_deg(mu: f64) -> f64 {
    mu.atan().to_degrees()
}

/// A failure envelope `τ = c + σ tan φ`.
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    /// Friction angle φ in degrees.
    pub phi_deg: f64,
    /// Its standard error in degrees (with more points than parameters).
    pub phi_se_deg: Option<f64>,
    /// Cohesion c (N/m).
    pub cohesion: f64,
    /// Its standard error (N/m); `None` when c was assumed zero or the fit is exact by count.
    pub cohesion_se: Option<f64>,
    /// Whether c = 0 was assumed ([`envelope_without_cohesion`]).
    pub cohesion_assumed_zero: bool,
    /// Number of circles.
    pub circles: usize,
    /// Root-mean-square residual of the radii, `t − (s sin φ + c cos φ)` (N/m).
    pub rms: f64,
}

fn circle_points(circles: &[Circle]) -> Result<(Vec<f64>, Vec<f64>), PackingError> {
    let s: Vec<f64> = circles.iter().map(|c| c.s).collect();
    let t: Vec<f64> = circles.iter().map(|c| c.t).collect();
    check_points(("circle centre", "circle radius"), &s, &t, (true, false))?;
    Ok((s, t))
}

fn below_one(sin_phi: f64) -> Result<(), PackingError> {
    if sin_phi.abs() < 1.0 {
        Ok(())
    } else {
        Err(PackingError::Degenerate(
            "the fitted sin φ is not below 1 (no tangent line)",
        ))
    }
}

/// Fit the envelope tangent to the circles: least squares of `t = s sin φ + c cos φ`.
///
/// Errors: [`PackingError::BadValue`] for a non-positive centre or a non-finite radius,
/// [`PackingError::TooFew`] with fewer than 2 circles, [`PackingError::Degenerate`] when all
/// centres are equal or the slope is not below 1.
pub fn envelope(circles: &[Circle]) -> Result<Envelope, PackingError> {
    let (s, t) = circle_points(circles)?;
    if circles.len() < 2 {
        return Err(PackingError::TooFew {
            what: "Mohr circles",
            got: circles.len(),
            need: 2,
        });
    }
    let line = line_fit(&s, &t).ok_or(PackingError::Degenerate(
        "all circles have the same centre (one confining pressure)",
    ))?;
    let (a, b) = (line.slope, line.intercept);
    below_one(a)?;
    let cos = (1.0 - a * a).sqrt();
    let cohesion = b / cos;
    // c = B/√(1 − A²): ∂c/∂A = A B/(1 − A²)^{3/2}, ∂c/∂B = 1/√(1 − A²); φ = asin A: ∂φ/∂A = 1/cos φ.
    let (dc_da, dc_db) = (a * b / cos.powi(3), 1.0 / cos);
    let cohesion_se = match (line.var_slope, line.var_intercept, line.cov) {
        (Some(va), Some(vb), Some(cab)) => Some(
            (dc_da * dc_da * va + dc_db * dc_db * vb + 2.0 * dc_da * dc_db * cab)
                .max(0.0)
                .sqrt(),
        ),
        _ => None,
    };
    Ok(Envelope {
        phi_deg: a.asin().to_degrees(),
        phi_se_deg: line.var_slope.map(|v| (v.sqrt() / cos).to_degrees()),
        cohesion,
        cohesion_se,
        cohesion_assumed_zero: false,
        circles: line.n,
        rms: (line.rss / line.n as f64).sqrt(),
    })
}

/// The envelope through the origin (c = 0 assumed): least squares of `t = s sin φ`,
/// `sin φ = Σ t s / Σ s²`, for circles of one confining pressure.
///
/// Errors: [`PackingError::BadValue`], [`PackingError::TooFew`] without circles,
/// [`PackingError::Degenerate`] if sin φ is not below 1.
pub fn envelope_without_cohesion(circles: &[Circle]) -> Result<Envelope, PackingError> {
    let (s, t) = circle_points(circles)?;
    let n = circles.len();
    if n == 0 {
        return Err(PackingError::TooFew {
            what: "Mohr circles",
            got: 0,
            need: 1,
        });
    }
    let sss: f64 = s.iter().map(|v| v * v).sum();
    let a = s.iter().zip(&t).map(|(s, t)| s * t).sum::<f64>() / sss;
    below_one(a)?;
    let rss: f64 = s.iter().zip(&t).map(|(s, t)| (t - a * s).powi(2)).sum();
    let cos = (1.0 - a * a).sqrt();
    Ok(Envelope {
        phi_deg: a.asin().to_degrees(),
        phi_se_deg: (n >= 2).then(|| ((rss / (n - 1) as f64 / sss).sqrt() / cos).to_degrees()),
        cohesion: 0.0,
        cohesion_se: None,
        cohesion_assumed_zero: true,
        circles: n,
        rms: (rss / n as f64).sqrt(),
    })
}

/// A power law `φ_peak = a φ_micro^b + d` (degrees).
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionLaw {
    /// Amplitude a.
    pub a: f64,
    /// Exponent b.
    pub b: f64,
    /// Offset d (degrees): φ_peak at φ_micro = 0.
    pub d: f64,
    /// Standard errors of (a, b, d) from the linearised covariance, with more than 3 points.
    pub se: Option<(f64, f64, f64)>,
    /// Number of points fitted.
    pub points: usize,
    /// Root-mean-square residual (degrees).
    pub rms: f64,
    /// Whether the best b lies at an end of the searched range ([`B_RANGE`]).
    pub b_at_bound: bool,
}

impl FrictionLaw {
    /// φ_peak at φ_micro (degrees).
    pub fn phi_peak(&self, phi_micro_deg: f64) -> f64 {
        self.a * phi_micro_deg.powf(self.b) + self.d
    }
}

/// The thesis's law of Fig. 3.15: `φ_peak = 5.5 φ_micro^0.53 + 6` (degrees, N = 400).
pub const THESIS_LAW: FrictionLaw = FrictionLaw {
    a: 5.5,
    b: 0.53,
    d: 6.0,
    se: None,
    points: 0,
    rms: 0.0,
    b_at_bound: false,
};

/// The exponents b searched by [`fit_friction_law`].
pub const B_RANGE: (f64, f64) = (0.01, 4.0);
/// Grid step of b before the refinement.
const B_STEP: f64 = 0.005;

/// Least squares of φ_peak on φ_micro^b for one b: (a, d, rss).
fn profile(phi_micro: &[f64], phi_peak: &[f64], b: f64) -> Option<(f64, f64, f64)> {
    let x: Vec<f64> = phi_micro.iter().map(|p| p.powf(b)).collect();
    line_fit(&x, phi_peak).map(|l| (l.slope, l.intercept, l.rss))
}

/// Fit `φ_peak = a φ_micro^b + d` (degrees) to at least 3 points with φ_micro > 0 (see the
/// module documentation).
///
/// Errors: [`PackingError::LengthMismatch`], [`PackingError::BadValue`] for a non-positive
/// φ_micro or a non-finite value, [`PackingError::TooFew`] with fewer than 3 points,
/// [`PackingError::Degenerate`] when the φ_micro do not differ.
pub fn fit_friction_law(phi_micro: &[f64], phi_peak: &[f64]) -> Result<FrictionLaw, PackingError> {
    check_points(
        ("phi_micro", "phi_peak"),
        phi_micro,
        phi_peak,
        (true, false),
    )?;
    let n = phi_micro.len();
    if n < 3 {
        return Err(PackingError::TooFew {
            what: "friction groups",
            got: n,
            need: 3,
        });
    }
    let rss = |b: f64| profile(phi_micro, phi_peak, b).map_or(f64::INFINITY, |p| p.2);
    let steps = ((B_RANGE.1 - B_RANGE.0) / B_STEP).round() as usize;
    let (mut best_b, mut best) = (B_RANGE.0, f64::INFINITY);
    for k in 0..=steps {
        let b = B_RANGE.0 + k as f64 * B_STEP;
        let r = rss(b);
        if r < best {
            (best_b, best) = (b, r);
        }
    }
    if !best.is_finite() {
        return Err(PackingError::Degenerate(
            "the friction angles φ_micro do not differ",
        ));
    }
    // Golden-section refinement within one grid step either side.
    let (mut lo, mut hi) = (
        (best_b - B_STEP).max(B_RANGE.0),
        (best_b + B_STEP).min(B_RANGE.1),
    );
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (rss(x1), rss(x2));
    for _ in 0..80 {
        if f1 <= f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - g * (hi - lo);
            f1 = rss(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + g * (hi - lo);
            f2 = rss(x2);
        }
    }
    let mut b = 0.5 * (lo + hi);
    if rss(b) > best {
        b = best_b;
    }
    let (a, d, r) = profile(phi_micro, phi_peak, b).ok_or(PackingError::Degenerate(
        "the friction angles φ_micro do not differ",
    ))?;
    let at_bound = (b - B_RANGE.0).abs() < B_STEP || (B_RANGE.1 - b).abs() < B_STEP;
    Ok(FrictionLaw {
        a,
        b,
        d,
        se: (n > 3)
            .then(|| covariance(phi_micro, a, b, r / (n - 3) as f64))
            .flatten(),
        points: n,
        rms: (r / n as f64).sqrt(),
        b_at_bound: at_bound,
    })
}

/// Standard errors of (a, b, d) from `s² (JᵀJ)⁻¹`, J the Jacobian of `a x^b + d`.
fn covariance(x: &[f64], a: f64, b: f64, s2: f64) -> Option<(f64, f64, f64)> {
    let mut m = [[0.0f64; 3]; 3];
    for &xi in x {
        let p = xi.powf(b);
        let j = [p, a * p * xi.ln(), 1.0];
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] += j[r] * j[c];
            }
        }
    }
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    // Diagonal of the inverse: the cofactors of the diagonal over the determinant.
    let i00 = (m[1][1] * m[2][2] - m[1][2] * m[2][1]) / det;
    let i11 = (m[0][0] * m[2][2] - m[0][2] * m[2][0]) / det;
    let i22 = (m[0][0] * m[1][1] - m[0][1] * m[1][0]) / det;
    let se = |v: f64| (s2 * v).max(0.0).sqrt();
    Some((se(i00), se(i11), se(i22)))
}

#[cfg(test)]
mod tests {
    use super::super::critical_state::tests::noise;
    use super::*;

    /// The circle of a biaxial peak at confining σ₂ with envelope (φ, c): tangency gives
    /// σ₁ = σ₂ (1 + sin φ)/(1 − sin φ) + 2c cos φ/(1 − sin φ).
    fn peak_circle(sigma_2: f64, phi_deg: f64, c: f64) -> Circle {
        let (s, co) = (phi_deg.to_radians().sin(), phi_deg.to_radians().cos());
        let sigma_1 = sigma_2 * (1.0 + s) / (1.0 - s) + 2.0 * c * co / (1.0 - s);
        Circle::from_principal(sigma_1, sigma_2)
    }

    #[test]
    fn envelopes_are_recovered_from_exact_circles() {
        let pressures = [80e3, 160e3, 320e3];
        let circles: Vec<Circle> = pressures
            .iter()
            .map(|&p| peak_circle(p, 30.0, 0.0))
            .collect();
        let e = envelope(&circles).unwrap();
        assert!((e.phi_deg - 30.0).abs() < 1e-9, "{e:?}");
        assert!(e.cohesion.abs() < 1e-6, "{e:?}");
        assert!(e.phi_se_deg.unwrap() < 1e-9 && e.cohesion_se.unwrap() < 1e-6);
        assert!(!e.cohesion_assumed_zero && e.circles == 3);
        let circles: Vec<Circle> = pressures
            .iter()
            .map(|&p| peak_circle(p, 25.0, 5e3))
            .collect();
        let e = envelope(&circles).unwrap();
        assert!((e.phi_deg - 25.0).abs() < 1e-9, "{e:?}");
        assert!((e.cohesion - 5e3).abs() < 1e-6, "{e:?}");
        // Two circles: exact, no standard errors.
        let e = envelope(&circles[..2]).unwrap();
        assert!((e.cohesion - 5e3).abs() < 1e-6 && e.cohesion_se.is_none());
        // Without cohesion, from one pressure.
        let one = [peak_circle(160e3, 41.0, 0.0)];
        let e = envelope_without_cohesion(&one).unwrap();
        assert!((e.phi_deg - 41.0).abs() < 1e-9 && e.cohesion_assumed_zero);
        assert!((one[0].sin_phi() - 41f64.to_radians().sin()).abs() < 1e-12);
        // Scatter: the errors cover the truth.
        let noisy: Vec<Circle> = (0..12)
            .map(|k| {
                let c = peak_circle(pressures[k % 3], 30.0, 2e3);
                Circle {
                    t: c.t * (1.0 + 0.02 * noise(k, 11)),
                    ..c
                }
            })
            .collect();
        let e = envelope(&noisy).unwrap();
        let (se_phi, se_c) = (e.phi_se_deg.unwrap(), e.cohesion_se.unwrap());
        assert!((e.phi_deg - 30.0).abs() < 4.0 * se_phi, "{e:?}");
        assert!((e.cohesion - 2e3).abs() < 4.0 * se_c, "{e:?}");
    }

    #[test]
    fn envelope_errors() {
        let c = peak_circle(100e3, 30.0, 0.0);
        assert!(matches!(
            envelope(&[c]),
            Err(PackingError::TooFew {
                got: 1,
                need: 2,
                ..
            })
        ));
        assert!(matches!(
            envelope(&[c, c]),
            Err(PackingError::Degenerate(_))
        ));
        assert!(matches!(
            envelope(&[c, Circle { s: -1.0, t: 1.0 }]),
            Err(PackingError::BadValue { index: 1, .. })
        ));
        // Radii growing faster than the centres: no tangent line.
        let steep = [Circle { s: 1.0, t: 0.5 }, Circle { s: 2.0, t: 2.0 }];
        assert!(matches!(envelope(&steep), Err(PackingError::Degenerate(_))));
        assert!(matches!(
            envelope_without_cohesion(&[]),
            Err(PackingError::TooFew { .. })
        ));
    }

    #[test]
    fn circles_and_peaks() {
        let c = Circle::from_invariants(100.0, 60.0);
        assert_eq!(c.principal(), (130.0, 70.0));
        assert_eq!(Circle::from_principal(70.0, 130.0), c);
        assert!((c.sin_phi() - 0.3).abs() < 1e-15);
        assert_eq!(peak_index(&[0.1, 0.4, f64::NAN, 0.4, 0.2]), Some(1));
        assert_eq!(peak_index(&[f64::NAN]), None);
        assert_eq!(peak_index(&[]), None);
        assert!((micro_friction_angle_deg(1.0) - 45.0).abs() < 1e-12);
    }

    #[test]
    fn the_friction_law_is_recovered_from_exact_points() {
        for (a, b, d) in [(5.5, 0.53, 6.0), (2.0, 1.2, 3.0), (10.0, 0.3, -2.0)] {
            let phi_micro: Vec<f64> = [0.1, 0.2, 0.3, 0.4, 0.55, 0.7]
                .iter()
                .map(|&mu| micro_friction_angle_deg(mu))
                .collect();
            let phi_peak: Vec<f64> = phi_micro.iter().map(|p| a * p.powf(b) + d).collect();
            let f = fit_friction_law(&phi_micro, &phi_peak).unwrap();
            assert!((f.b - b).abs() < 1e-5, "{f:?}");
            assert!((f.a - a).abs() < 1e-3 * a, "{f:?}");
            assert!((f.d - d).abs() < 1e-3, "{f:?}");
            assert!(f.rms < 1e-6 && !f.b_at_bound && f.points == 6);
            // Three points determine the law exactly.
            let f = fit_friction_law(&phi_micro[..3], &phi_peak[..3]).unwrap();
            assert!((f.b - b).abs() < 1e-4 && f.se.is_none(), "{f:?}");
        }
        let p = micro_friction_angle_deg(0.55);
        assert!((THESIS_LAW.phi_peak(p) - (5.5 * p.powf(0.53) + 6.0)).abs() < 1e-12);
        assert!(matches!(
            fit_friction_law(&[10.0, 20.0], &[20.0, 30.0]),
            Err(PackingError::TooFew { got: 2, .. })
        ));
        assert!(matches!(
            fit_friction_law(&[0.0, 10.0, 20.0], &[6.0, 20.0, 30.0]),
            Err(PackingError::BadValue { index: 0, .. })
        ));
        assert!(matches!(
            fit_friction_law(&[10.0, 10.0, 10.0], &[6.0, 20.0, 30.0]),
            Err(PackingError::Degenerate(_))
        ));
    }
}
