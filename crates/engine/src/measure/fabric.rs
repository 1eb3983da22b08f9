//! Fabric, stress and inertia tensors of the contact network and the particles (Sec. 2.8,
//! Eqs. 2.16–2.21), with their principal values and directions.
//!
//! [`contact_points`] lists every touching pair once at the current positions; [`fabric`] and
//! [`stress_parts`] reduce that list, so one geometry pass serves both. The inertia tensors
//! ([`particle_inertia`], [`mean_inertia`]) and orientations ([`particle_orientation`],
//! [`mean_orientation`]) read only the bodies.
//!
//! Angles of principal directions are in degrees in [0°, 180°), measured counter-clockwise from
//! the +x axis of the world frame, as the thesis reports θ_F, θ_I, θ_σ and θᵖ.

use super::stress::StressTensor;
use crate::contact::law::reduced_mass;
use crate::geometry::clip::ClipBuffer;
use crate::math::{cross, cross_scalar, Real, Vec2};
use crate::shape::ShapeFamily;
use crate::world::{transform_vertices, World};

/// Relative anisotropy |λ₁ − λ₂| / (|λ₁ + λ₂| + |λ₁ − λ₂|) below which a tensor counts as
/// isotropic, so that its principal direction (then only rounding noise) is reported as 0°.
const ISOTROPY_TOLERANCE: Real = 1e-12;

/// A general 2×2 tensor (row-major: `xy` is row x, column y) with the invariants of its
/// symmetric part.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Tensor2 {
    /// Component xx.
    pub xx: Real,
    /// Component xy (row x, column y).
    pub xy: Real,
    /// Component yx (row y, column x).
    pub yx: Real,
    /// Component yy.
    pub yy: Real,
}

impl Tensor2 {
    /// The dyadic product a ⊗ b = a bᵀ: component (r, c) is a_r b_c.
    pub fn outer(a: Vec2, b: Vec2) -> Self {
        Self {
            xx: a.x * b.x,
            xy: a.x * b.y,
            yx: a.y * b.x,
            yy: a.y * b.y,
        }
    }

    /// Every component times `s`.
    pub fn scaled(&self, s: Real) -> Self {
        Self {
            xx: self.xx * s,
            xy: self.xy * s,
            yx: self.yx * s,
            yy: self.yy * s,
        }
    }

    /// The component-wise sum `self + o`.
    pub fn add(&self, o: &Tensor2) -> Self {
        Self {
            xx: self.xx + o.xx,
            xy: self.xy + o.xy,
            yx: self.yx + o.yx,
            yy: self.yy + o.yy,
        }
    }

    /// Trace xx + yy.
    pub fn trace(&self) -> Real {
        self.xx + self.yy
    }

    /// Centre c = tr/2 and radius r of the Mohr circle of the symmetric part: its principal
    /// values are c ± r.
    fn mohr(&self) -> (Real, Real) {
        let s = 0.5 * (self.xy + self.yx);
        let c = 0.5 * (self.xx + self.yy);
        let r = (0.25 * (self.xx - self.yy).powi(2) + s * s).sqrt();
        (c, r)
    }

    /// Whether the symmetric part is isotropic up to rounding (see [`Self::major_angle`]).
    fn is_isotropic(&self) -> bool {
        let (c, r) = self.mohr();
        r <= ISOTROPY_TOLERANCE * (c.abs() + r)
    }

    /// Principal values (major, minor), major ≥ minor, of the symmetric part.
    pub fn principal(&self) -> (Real, Real) {
        let (c, r) = self.mohr();
        (c + r, c - r)
    }

    /// Direction of the major principal axis of the symmetric part, in degrees in [0, 180),
    /// measured counter-clockwise from +x. An isotropic tensor (principal values equal to a
    /// relative 1e-12, so that the direction would be rounding noise) gives 0.
    pub fn major_angle(&self) -> Real {
        if self.is_isotropic() {
            return 0.0;
        }
        let s = 0.5 * (self.xy + self.yx);
        let deg = 0.5 * (2.0 * s).atan2(self.xx - self.yy).to_degrees();
        wrap_180(deg)
    }

    /// Direction of the minor principal axis, (major_angle + 90) mod 180 (degrees; 90 for an
    /// isotropic tensor).
    pub fn minor_angle(&self) -> Real {
        wrap_180(self.major_angle() + 90.0)
    }

    /// R T Rᵀ with R the counter-clockwise rotation by `angle` (radians): the tensor of a
    /// configuration turned by `angle`.
    pub fn rotated(&self, angle: Real) -> Self {
        let (s, c) = angle.sin_cos();
        // R T
        let (a, b) = (c * self.xx - s * self.yx, c * self.xy - s * self.yy);
        let (d, e) = (s * self.xx + c * self.yx, s * self.xy + c * self.yy);
        // (R T) Rᵀ
        Self {
            xx: a * c - b * s,
            xy: a * s + b * c,
            yx: d * c - e * s,
            yy: d * s + e * c,
        }
    }

    /// The symmetric part as a [`StressTensor`], for p′, q and sin φ.
    pub fn stress(&self) -> StressTensor {
        StressTensor {
            xx: self.xx,
            yy: self.yy,
            xy: 0.5 * (self.xy + self.yx),
        }
    }
}

impl std::ops::AddAssign for Tensor2 {
    fn add_assign(&mut self, o: Tensor2) {
        *self = Tensor2::add(self, &o);
    }
}

/// `deg` mapped into [0, 180).
fn wrap_180(deg: Real) -> Real {
    let a = deg.rem_euclid(180.0);
    // rem_euclid may round a tiny negative input up to exactly 180.
    if a >= 180.0 {
        0.0
    } else {
        a
    }
}

/// One touching pair at the current positions.
///
/// Forces are those on body j (body i receives the opposite); the contact law is the step's
/// (Eqs. 2.3–2.8 as in [`crate::contact::law`]), evaluated at the current (corrected) state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    /// Lower body index of the pair.
    pub i: u32,
    /// Higher body index of the pair.
    pub j: u32,
    /// Contact point in the world frame: mid-overlap on the line of centres for discs, the
    /// overlap polygon's centroid for polygons. It is r_i + l_i with r_i body i's (unwrapped)
    /// position, so under periodicity it lies next to body i, where j's image is.
    pub point: Vec2,
    /// Unit normal n̂ from i to j (oriented like the pair's history, as the step uses it).
    pub normal: Vec2,
    /// Branch vector l_ij = r_j + shift − r_i, centroid to centroid through the minimum image.
    pub branch: Vec2,
    /// Elastic contact force on j (N): k_n δ n̂ + k_t ξ t̂, with δ the penetration (discs) or
    /// A / l_c (polygons, Eq. 2.3) and ξ the tangential spring as of the last force evaluation
    /// (zero when the scene has no friction, μ = 0 or k_t = 0).
    pub elastic: Vec2,
    /// Viscous contact force on j (N), Eq. 2.8: m_r (ν_n v_n n̂ + ν_t v_t t̂) with
    /// v = v_i(c) − v_j(c) the relative velocity of i's material point at the contact with
    /// respect to j's (Eq. 2.6; the approach speed v_n is positive when closing), i.e.
    /// −m_r (ν_n u_n n̂ + ν_t u_t t̂) with u = −v the velocity of j relative to i. m_r is the
    /// step's reduced mass ([`reduced_mass`]). The step evaluates it with the predicted
    /// velocities; here the bodies' current velocities are used.
    pub viscous: Vec2,
    /// Whether the pair was at the Coulomb limit at the last force evaluation (false without
    /// friction).
    pub sliding: bool,
}

/// Every touching particle pair now, in the neighbour list's (i, j) order (deterministic).
///
/// The candidates are the Verlet list's pairs, as for [`super::contact_summary`], whose
/// elastic moment equals Σ `branch` ⊗ `elastic` (unless friction was switched off while a
/// spring was stretched: contact_summary then still counts the stale ξ, this list does not,
/// like the step). A freshly built world has an empty list until its first step, so it reports
/// no contacts. Wall contacts are not included.
pub fn contact_points(w: &World) -> Vec<ContactPoint> {
    let b = &w.bodies;
    let mat = &w.material;
    let features = w.features();
    let mut buf = ClipBuffer::default();
    let mut verts = Vec::new();
    transform_vertices(b, &mut verts);
    let mut out = Vec::new();
    for p in &w.neighbors.pairs {
        let Some((g, delta)) = w.pair_geometry(p, &verts, &mut buf) else {
            continue;
        };
        let (i, j) = (p.i as usize, p.j as usize);
        let ri = b.position(i);
        let rj = b.position(j) + p.shift(&w.periodic);
        let xi = if features.friction { p.hist.xi } else { 0.0 };
        let elastic = g.normal * (mat.kn * delta) + g.tangent * (mat.kt * xi);
        // Relative velocity at the contact point exactly as the pair kernel forms it.
        let li = g.branch_i;
        let lj = li + ri - rj;
        let (di, dj) = (b.kin[i][1], b.kin[j][1]);
        let mut vc = Vec2::new(di.x - dj.x, di.y - dj.y);
        if features.rotation {
            vc += cross_scalar(di.z, li) - cross_scalar(dj.z, lj);
        }
        let m_r = reduced_mass(b.inv_mass[i], b.inv_mass[j], b.mass[i], b.mass[j]);
        let viscous = g.normal * (m_r * mat.nu_n * vc.dot(&g.normal))
            + g.tangent * (m_r * mat.nu_t * vc.dot(&g.tangent));
        out.push(ContactPoint {
            i: p.i,
            j: p.j,
            point: ri + li,
            normal: g.normal,
            branch: rj - ri,
            elastic,
            viscous,
            sliding: features.friction && p.hist.sliding,
        });
    }
    out
}

/// Mean fabric tensor ⟨F⟩ = (1/N_p) Σ_p Σ_{c∈p} n̂⊗n̂ (Eqs. 2.16–2.17) over all N_p bodies of
/// the world; each contact counts for both its particles, so trace ⟨F⟩ = Z = 2 N_c / N_p, the
/// mean coordination number. The thesis writes the unit vector of Eq. 2.16 as l^c; here it is
/// the contact normal n̂ (for discs the same as the unit branch vector). Zero for an empty world.
pub fn fabric(w: &World, contacts: &[ContactPoint]) -> Tensor2 {
    let n = w.bodies.len();
    if n == 0 {
        return Tensor2::default();
    }
    let mut f = Tensor2::default();
    for c in contacts {
        f += Tensor2::outer(c.normal, c.normal);
    }
    f.scaled(2.0 / n as Real)
}

/// Mean fabric tensor of the thesis's contact vectors, ⟨F^l⟩ = (1/N_p) Σ_p Σ_{c∈p} l̂ᶜ⊗l̂ᶜ
/// (Eqs. 2.16–2.17) with lᶜ the vector from particle p's centroid to the contact point, as the
/// thesis draws its l^c (Fig. 2.9a); trace ⟨F^l⟩ = Z like [`fabric`]'s. For round grains it is
/// close to the normals' fabric; for an elongated grain the contacts on its long sides lie
/// towards its ends, so its major axis follows the long axis (Fig. 4.19), where the normals'
/// stands across it. A contact point at a centroid (never for convex overlapping bodies)
/// counts for nothing. Zero for an empty world.
pub fn contact_vector_fabric(w: &World, contacts: &[ContactPoint]) -> Tensor2 {
    let n = w.bodies.len();
    if n == 0 {
        return Tensor2::default();
    }
    let mut f = Tensor2::default();
    for c in contacts {
        let li = c.point - w.bodies.position(c.i as usize);
        let lj = li - c.branch;
        for l in [li, lj] {
            let length = l.norm();
            if length > 0.0 {
                let u = l / length;
                f += Tensor2::outer(u, u);
            }
        }
    }
    f.scaled(1.0 / n as Real)
}

/// The stress tensor σ = (1/V) Σ_c l_c ⊗ f_c (Eq. 2.21) split into the part of the elastic and
/// of the viscous contact forces; unsymmetrised (use [`Tensor2::stress`] for the invariants).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StressParts {
    /// (1/V) Σ l ⊗ f_elastic (N/m in 2D).
    pub elastic: Tensor2,
    /// (1/V) Σ l ⊗ f_viscous (N/m in 2D).
    pub viscous: Tensor2,
}

impl StressParts {
    /// Elastic + viscous.
    pub fn total(&self) -> Tensor2 {
        self.elastic.add(&self.viscous)
    }
}

/// Stress σ = (1/V) Σ_c l_c ⊗ f_c (Eq. 2.21), compression positive with l = branch i→j and f
/// the force on j, split into the elastic and the viscous part, for a volume (area) `volume`
/// (> 0, m² in 2D). The elastic part's symmetric part equals
/// [`StressTensor::from_moment`]`(&contact_summary(w).moment, volume)` up to rounding.
pub fn stress_parts(contacts: &[ContactPoint], volume: Real) -> StressParts {
    let mut s = StressParts::default();
    for c in contacts {
        s.elastic += Tensor2::outer(c.branch, c.elastic);
        s.viscous += Tensor2::outer(c.branch, c.viscous);
    }
    let inv = 1.0 / volume;
    StressParts {
        elastic: s.elastic.scaled(inv),
        viscous: s.viscous.scaled(inv),
    }
}

/// Second moments of area (∫x², ∫xy, ∫y²) dA of a polygon whose vertices (counter-clockwise)
/// are relative to the point the moments are taken about (exact shoelace-type formulas).
fn polygon_area_moments(v: &[Vec2]) -> (Real, Real, Real) {
    let n = v.len();
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let p = v[k];
        let q = v[(k + 1) % n];
        let w = cross(p, q);
        sxx += w * (p.x * p.x + p.x * q.x + q.x * q.x);
        syy += w * (p.y * p.y + p.y * q.y + q.y * q.y);
        sxy += w * (p.x * q.y + 2.0 * p.x * p.y + 2.0 * q.x * q.y + q.x * p.y);
    }
    (sxx / 12.0, sxy / 24.0, syy / 12.0)
}

/// The second moment of area M = ∫ x ⊗ x dA of body k about its centroid, world frame (m⁴).
fn area_moment(w: &World, k: usize) -> Tensor2 {
    let b = &w.bodies;
    match w.family {
        ShapeFamily::Disc => {
            let m = 0.25 * std::f64::consts::PI * b.radius[k].powi(4);
            Tensor2 {
                xx: m,
                xy: 0.0,
                yx: 0.0,
                yy: m,
            }
        }
        ShapeFamily::Polygon => {
            let (xx, xy, yy) = polygon_area_moments(b.vertices(k));
            Tensor2 { xx, xy, yx: xy, yy }.rotated(b.angle(k))
        }
    }
}

/// Inertia tensor of body k in the world frame, I_ij = ρ t ∫(δ_ij r² − x_i x_j) dA (Eq. 2.18)
/// about its centroid (kg·m²), with ρ t = m / A. Polygons: from the exact second moments of
/// the body-frame vertices, turned by the body's angle; discs: isotropic, ρ t π a⁴/4 on the
/// diagonal. Its trace is the polar moment [`crate::world::Bodies::inertia`] (up to rounding).
pub fn particle_inertia(w: &World, k: usize) -> Tensor2 {
    let b = &w.bodies;
    let rho_t = b.mass[k] / b.area[k];
    let m = area_moment(w, k);
    Tensor2 {
        xx: m.yy,
        xy: -m.xy,
        yx: -m.yx,
        yy: m.xx,
    }
    .scaled(rho_t)
}

/// Mean inertia tensor ⟨I⟩ = (1/N_p) Σ_p Iᵖ (Eq. 2.19) over all bodies; zero for an empty world.
pub fn mean_inertia(w: &World) -> Tensor2 {
    let n = w.bodies.len();
    if n == 0 {
        return Tensor2::default();
    }
    let mut s = Tensor2::default();
    for k in 0..n {
        s += particle_inertia(w, k);
    }
    s.scaled(1.0 / n as Real)
}

/// The long-axis direction of an inertia tensor: its minor principal direction (the axis of
/// least moment), or 0 when it is isotropic.
fn long_axis(i: &Tensor2) -> Real {
    if i.is_isotropic() {
        0.0
    } else {
        i.minor_angle()
    }
}

/// Orientation θᵖ of body k: the direction of its long axis, the principal axis of least moment
/// of inertia, in degrees in [0, 180) from +x. The thesis defines θᵖ as the "major principal
/// direction" of Iᵖ and reports θ_I ≈ 180° for horizontally stretched samples (Fig. 4.7), which
/// is the long axis, so that is what is returned: the minor principal direction of Iᵖ
/// ([`Tensor2::minor_angle`] of [`particle_inertia`]). Isotropic bodies (discs, squares,
/// regular polygons) have no long axis and give 0.
pub fn particle_orientation(w: &World, k: usize) -> Real {
    long_axis(&particle_inertia(w, k))
}

/// Mean orientation θ_I of the assembly: the long-axis direction of ⟨I⟩ (its minor principal
/// direction, see [`particle_orientation`]), degrees in [0, 180); 0 when ⟨I⟩ is isotropic.
pub fn mean_orientation(w: &World) -> Real {
    long_axis(&mean_inertia(w))
}

/// Mean orientation θ_I of some of the bodies: the long-axis direction of the sum of their
/// inertia tensors, as [`mean_orientation`] over all of them; degrees in [0, 180), 0 when the
/// sum is isotropic or the set empty. Layer by layer it shows where a shear cell's grains have
/// turned (the shear zone) and where they keep the orientation of a driven layer (Sec. 4.3.3).
pub fn orientation_of(w: &World, bodies: impl IntoIterator<Item = usize>) -> Real {
    let mut s = Tensor2::default();
    for k in bodies {
        s += particle_inertia(w, k);
    }
    long_axis(&s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::law::pair_force;
    use crate::contact::DampingSpec;
    use crate::measure::contact_summary;
    use crate::scene::{MaterialSpec, ParticleShape, ParticleSpec, SceneBuilder, TimeStep};
    use crate::shape::{ConvexPolygon, Disc};
    use crate::world::Vec3;
    use std::f64::consts::PI;

    const KN: Real = 1.0e5;
    const KT_OVER_KN: Real = 0.5;
    const NU_N: Real = 100.0;
    const NU_T: Real = 40.0;
    const RHO: Real = 1000.0;
    const THICK: Real = 0.01;

    fn material(mu: Real) -> MaterialSpec {
        MaterialSpec {
            kn: KN,
            kt_over_kn: KT_OVER_KN,
            mu,
            damping: DampingSpec::Viscosity {
                nu_n: NU_N,
                nu_t: NU_T,
            },
            nu_b: 0.0,
            density: RHO,
            thickness: THICK,
        }
    }

    fn rot(v: Vec2, a: Real) -> Vec2 {
        let (s, c) = a.sin_cos();
        crate::math::rotate(v, c, s)
    }

    fn disc(a: Real, pos: Vec2) -> ParticleSpec {
        ParticleSpec::new(ParticleShape::Disc(Disc::new(a).unwrap()), pos)
    }

    /// A polygon given by body-frame-ish vertices `v` (any position), placed with its centroid
    /// at `pos` and turned by `angle`.
    fn polygon(v: &[Vec2], pos: Vec2, angle: Real) -> ParticleSpec {
        let (poly, _) = ConvexPolygon::from_world(v).unwrap();
        let mut p = ParticleSpec::new(ParticleShape::Polygon(poly), pos);
        p.angle = angle;
        p
    }

    fn rect(a: Real, b: Real) -> Vec<Vec2> {
        vec![
            Vec2::new(-a / 2.0, -b / 2.0),
            Vec2::new(a / 2.0, -b / 2.0),
            Vec2::new(a / 2.0, b / 2.0),
            Vec2::new(-a / 2.0, b / 2.0),
        ]
    }

    fn build(particles: Vec<ParticleSpec>, mu: Real) -> World {
        let mut s = SceneBuilder::new(material(mu), TimeStep::Seconds(1e-6));
        s.particles = particles;
        let mut w = s.build().unwrap();
        refresh_neighbors(&mut w);
        w
    }

    /// Build the Verlet list at the current positions without stepping (nothing moves).
    fn refresh_neighbors(w: &mut World) {
        let pos: Vec<Vec2> = (0..w.bodies.len()).map(|k| w.bodies.position(k)).collect();
        w.neighbors
            .update(&pos, &w.bodies.radius, &w.bodies.group, &w.periodic);
    }

    fn set_xi(w: &mut World, i: u32, j: u32, xi: Real) {
        let p = w
            .neighbors
            .pairs
            .iter_mut()
            .find(|p| p.i == i && p.j == j)
            .expect("pair listed");
        p.hist.xi = xi;
    }

    fn max_abs(t: &Tensor2) -> Real {
        [t.xx, t.xy, t.yx, t.yy]
            .iter()
            .fold(0.0, |m: Real, x| m.max(x.abs()))
    }

    /// Every component of `a` equals `b`'s to `rel` times b's largest component.
    fn assert_tensor_close(a: &Tensor2, b: &Tensor2, rel: Real, what: &str) {
        let tol = rel * max_abs(b);
        let d = [a.xx - b.xx, a.xy - b.xy, a.yx - b.yx, a.yy - b.yy];
        assert!(
            d.iter().all(|x| x.abs() <= tol),
            "{what}: {a:?} != {b:?} (tol {tol:e})"
        );
    }

    fn assert_angle_close(a: Real, b: Real, tol: Real, what: &str) {
        let d = (a - b).rem_euclid(180.0);
        assert!(d.min(180.0 - d) <= tol, "{what}: {a} != {b} (mod 180)");
    }

    // ---------------------------------------------------------------- Tensor2

    // One long test on purpose: a table of hand-made tensors, each checked against its
    // principal values and angles worked out by hand.
    #[test]
    fn tensor_principal_values_and_angles_of_hand_made_tensors() {
        let t = Tensor2 {
            xx: 3.0,
            xy: 1.0,
            yx: 1.0,
            yy: 3.0,
        };
        let (a, b) = t.principal();
        assert!((a - 4.0).abs() < 1e-14 && (b - 2.0).abs() < 1e-14);
        assert!((t.major_angle() - 45.0).abs() < 1e-12);
        assert!((t.minor_angle() - 135.0).abs() < 1e-12);
        assert_eq!(t.trace(), 6.0);

        let t = Tensor2 {
            xx: 1.0,
            yy: 2.0,
            ..Default::default()
        };
        assert_eq!(t.principal(), (2.0, 1.0));
        assert_eq!(t.major_angle(), 90.0);
        assert_eq!(t.minor_angle(), 0.0);

        // Major axis at −30° is reported as 150°.
        let t = Tensor2 {
            xx: 2.0,
            yy: 1.0,
            ..Default::default()
        }
        .rotated(-PI / 6.0);
        assert!(
            (t.major_angle() - 150.0).abs() < 1e-12,
            "{}",
            t.major_angle()
        );
        assert!((t.minor_angle() - 60.0).abs() < 1e-12);

        // Only the symmetric part counts: [[2, 1], [−1, 1]] has the principal axes of diag(2, 1).
        let t = Tensor2 {
            xx: 2.0,
            xy: 1.0,
            yx: -1.0,
            yy: 1.0,
        };
        assert_eq!(t.principal(), (2.0, 1.0));
        assert_eq!(t.major_angle(), 0.0);
        let s = t.stress();
        assert_eq!((s.xx, s.yy, s.xy), (2.0, 1.0, 0.0));
        assert!((s.sin_phi() - 1.0 / 3.0).abs() < 1e-15);

        // Isotropic: the direction is undefined and reported as 0 (minor 90), also with noise.
        let iso = Tensor2 {
            xx: 5.0,
            xy: 1e-16,
            yx: 1e-16,
            yy: 5.0 + 1e-15,
        };
        assert_eq!(iso.major_angle(), 0.0);
        assert_eq!(iso.minor_angle(), 90.0);
        assert_eq!(Tensor2::default().major_angle(), 0.0);

        // A major axis a hair below 0° wraps into [0, 180), never to 180 itself.
        let t = Tensor2 {
            xx: 2.0,
            xy: -1e-300,
            yx: -1e-300,
            yy: 1.0,
        };
        let a = t.major_angle();
        assert!((0.0..180.0).contains(&a), "{a}");

        // outer, scaled, add
        let o = Tensor2::outer(Vec2::new(1.0, 2.0), Vec2::new(3.0, 5.0));
        assert_eq!(
            o,
            Tensor2 {
                xx: 3.0,
                xy: 5.0,
                yx: 6.0,
                yy: 10.0
            }
        );
        let mut acc = o.scaled(2.0);
        assert_eq!(acc.xy, 10.0);
        acc += o;
        assert_eq!(acc, o.add(&o).add(&o));
    }

    #[test]
    fn tensor_rotation_moves_the_axes_and_keeps_the_invariants() {
        let t = Tensor2 {
            xx: 3.0,
            xy: 0.7,
            yx: -0.2,
            yy: 1.2,
        };
        let (p1, p2) = t.principal();
        for deg in [0.0, 17.0, 90.0, 135.0, 179.0, 200.0, -75.0] {
            let a: Real = (deg as Real).to_radians();
            let r = t.rotated(a);
            assert_angle_close(r.major_angle(), t.major_angle() + deg, 1e-9, "major");
            assert_angle_close(r.minor_angle(), t.minor_angle() + deg, 1e-9, "minor");
            assert!((0.0..180.0).contains(&r.major_angle()));
            assert!((r.trace() - t.trace()).abs() < 1e-14);
            let (q1, q2) = r.principal();
            assert!((q1 - p1).abs() < 1e-14 && (q2 - p2).abs() < 1e-14);
            // The antisymmetric part (xy − yx) is invariant too, and R T Rᵀ of a ⊗ b is
            // (R a) ⊗ (R b).
            assert!(((r.xy - r.yx) - (t.xy - t.yx)).abs() < 1e-14);
            let (u, v) = (Vec2::new(0.3, -1.1), Vec2::new(2.0, 0.4));
            let lhs = Tensor2::outer(u, v).rotated(a);
            let rhs = Tensor2::outer(rot(u, a), rot(v, a));
            assert_tensor_close(&lhs, &rhs, 1e-14, "outer");
            assert_tensor_close(&r.rotated(-a), &t, 1e-14, "round trip");
        }
        // The rotation's sense: diag(1, 0) turned by +90° is diag(0, 1).
        let r = Tensor2 {
            xx: 1.0,
            ..Default::default()
        }
        .rotated(PI / 2.0);
        assert!(r.xx.abs() < 1e-15 && (r.yy - 1.0).abs() < 1e-15);
    }

    // ---------------------------------------------------------------- contacts

    const A: Real = 0.01;

    /// Centre disc 0 with neighbours at 0°, 90°, 180° (overlaps δ₁, δ₂, δ₃) and a fifth disc
    /// touching nothing, the whole turned by `phi` about `origin`.
    fn t_config(phi: Real, deltas: [Real; 3]) -> (Vec<ParticleSpec>, [Real; 3]) {
        let origin = Vec2::new(0.3, -0.2);
        let dirs = [0.0, 0.5 * PI, PI];
        let mut ps = vec![disc(A, origin)];
        let mut dist = [0.0; 3];
        for k in 0..3 {
            dist[k] = 2.0 * A - deltas[k];
            let d = Vec2::new(dirs[k].cos(), dirs[k].sin()) * dist[k];
            ps.push(disc(A, origin + rot(d, phi)));
        }
        ps.push(disc(A, origin + rot(Vec2::new(0.0, -5.0 * A), phi)));
        (ps, dist)
    }

    #[test]
    fn three_neighbours_give_the_hand_computed_fabric_and_stress() {
        let deltas = [1.0e-4, 2.0e-4, 0.5e-4];
        let xis = [2.0e-5, -1.0e-5, 1.5e-5];
        let volume = 0.02;
        let (ps, dist) = t_config(0.0, deltas);
        let mut w = build(ps, 0.5);
        for (j, &xi) in (1..).zip(&xis) {
            set_xi(&mut w, 0, j, xi);
        }
        let c = contact_points(&w);
        assert_eq!(
            c.iter().map(|c| (c.i, c.j)).collect::<Vec<_>>(),
            [(0, 1), (0, 2), (0, 3)]
        );
        // Branch vectors, normals and contact points by hand.
        let n = [
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(-1.0, 0.0),
        ];
        let r0 = w.bodies.position(0);
        for k in 0..3 {
            assert!((c[k].normal - n[k]).norm() < 1e-12);
            assert!((c[k].branch - n[k] * dist[k]).norm() < 1e-15);
            let point = r0 + n[k] * (A - 0.5 * deltas[k]);
            assert!((c[k].point - point).norm() < 1e-15);
            assert!(!c[k].sliding);
            assert_eq!(c[k].viscous, Vec2::zeros());
        }

        // ⟨F⟩ = (2/5)(2 x̂x̂ + ŷŷ): trace 2 N_c / N_p = 6/5, major axis along x.
        let f = fabric(&w, &c);
        let f_hand = Tensor2 {
            xx: 0.8,
            yy: 0.4,
            ..Default::default()
        };
        assert_tensor_close(&f, &f_hand, 1e-14, "fabric");
        assert!((f.trace() - 1.2).abs() < 1e-14);
        assert_eq!(f.major_angle(), 0.0);

        // σ = (1/V) Σ d_k (k_n δ_k n̂⊗n̂ + k_t ξ_k n̂⊗t̂), t̂ = (n_y, −n_x).
        let kt = KN * KT_OVER_KN;
        let s_hand = Tensor2 {
            xx: (dist[0] * KN * deltas[0] + dist[2] * KN * deltas[2]) / volume,
            xy: -(dist[0] * kt * xis[0] + dist[2] * kt * xis[2]) / volume,
            yx: dist[1] * kt * xis[1] / volume,
            yy: dist[1] * KN * deltas[1] / volume,
        };
        let s = stress_parts(&c, volume);
        assert_tensor_close(&s.elastic, &s_hand, 1e-9, "elastic stress");
        assert_eq!(s.viscous, Tensor2::default());
        assert_eq!(s.total(), s.elastic);

        // The elastic part is contact_summary's moment over V, exactly.
        let m = contact_summary(&w).moment;
        let from_summary = Tensor2 {
            xx: m[0][0],
            xy: m[0][1],
            yx: m[1][0],
            yy: m[1][1],
        }
        .scaled(1.0 / volume);
        assert_tensor_close(&s.elastic, &from_summary, 1e-15, "contact_summary");
        let (a, b) = (s.elastic.stress(), StressTensor::from_moment(&m, volume));
        let sym = |t: StressTensor| Tensor2 {
            xx: t.xx,
            xy: t.xy,
            yx: t.xy,
            yy: t.yy,
        };
        assert_tensor_close(&sym(a), &sym(b), 1e-15, "symmetric part");
    }

    #[test]
    fn four_neighbours_give_an_isotropic_fabric_and_a_row_gives_xx_only() {
        let d = 2.0 * A - 1e-4;
        let mut ps = vec![disc(A, Vec2::zeros())];
        for k in 0..4 {
            let t = 0.5 * PI * k as Real;
            ps.push(disc(A, Vec2::new(t.cos(), t.sin()) * d));
        }
        let w = build(ps, 0.5);
        let c = contact_points(&w);
        assert_eq!(c.len(), 4);
        let f = fabric(&w, &c);
        let iso = Tensor2 {
            xx: 0.8,
            yy: 0.8,
            ..Default::default()
        };
        assert_tensor_close(&f, &iso, 1e-14, "isotropic fabric");
        assert!((f.trace() - 2.0 * 4.0 / 5.0).abs() < 1e-14);
        assert_eq!(f.major_angle(), 0.0);
        // Equal overlaps: an isotropic stress 2 d k_n δ / V on the diagonal.
        let s = stress_parts(&c, 1.0).elastic;
        let p = 2.0 * d * KN * 1e-4;
        assert_tensor_close(&s, &iso.scaled(p / 0.8), 1e-9, "isotropic stress");
        assert!(s.stress().sin_phi().abs() < 1e-9);

        let ps = (0..3)
            .map(|k| disc(A, Vec2::new(k as Real * d, 0.0)))
            .collect();
        let w = build(ps, 0.5);
        let c = contact_points(&w);
        assert_eq!(c.len(), 2);
        let f = fabric(&w, &c);
        let row = Tensor2 {
            xx: 4.0 / 3.0,
            ..Default::default()
        };
        assert_tensor_close(&f, &row, 1e-14, "row fabric");
    }

    #[test]
    fn rotating_a_disc_configuration_rotates_fabric_and_stress() {
        let deltas = [1.0e-4, 2.0e-4, 0.5e-4];
        let xis = [2.0e-5, -1.0e-5, 1.5e-5];
        let measure = |phi: Real| {
            let (ps, _) = t_config(phi, deltas);
            let mut w = build(ps, 0.5);
            for (j, &xi) in (1..).zip(&xis) {
                set_xi(&mut w, 0, j, xi);
            }
            let c = contact_points(&w);
            assert_eq!(c.len(), 3);
            (fabric(&w, &c), stress_parts(&c, 0.02).elastic)
        };
        let (f0, s0) = measure(0.0);
        for deg in [30.0, 75.0, 160.0, -50.0] {
            let phi: Real = (deg as Real).to_radians();
            let (f, s) = measure(phi);
            assert_tensor_close(&f, &f0.rotated(phi), 1e-9, "fabric");
            assert_tensor_close(&s, &s0.rotated(phi), 1e-9, "stress");
            assert_angle_close(f.major_angle(), deg, 1e-7, "θ_F");
            assert_angle_close(s.major_angle(), s0.major_angle() + deg, 1e-7, "θ_σ");
        }
    }

    /// Three squares of side `s`: 1 overlaps 0 on the right (offset up), 2 overlaps 0 from
    /// above (offset left), 3 is far away; the whole turned by `phi`.
    fn square_config(phi: Real) -> Vec<ParticleSpec> {
        let s = 0.02;
        let sq = rect(s, s);
        let centres = [
            Vec2::zeros(),
            Vec2::new(s - 0.1 * s, 0.3 * s),
            Vec2::new(-0.2 * s, s - 0.05 * s),
            Vec2::new(3.0 * s, -3.0 * s),
        ];
        centres
            .iter()
            .map(|&c| polygon(&sq, Vec2::new(0.1, 0.1) + rot(c, phi), phi))
            .collect()
    }

    #[test]
    fn contact_vectors_of_staggered_long_grains_follow_their_length() {
        // Two 1 × 4 grains standing side by side, the right one raised by 1.5: they touch along
        // x ∈ [0.5 − δ, 0.5], y ∈ [−0.5, 2] (units of 1 cm), so the contact point is at
        // (0.5 − δ/2, 0.75) from the left grain's centroid and the same the other way from the
        // right one's. The normals' fabric is along x; the contact vectors' along l = (0.5, 0.75).
        let u = 0.01;
        let d = 1e-3 * u;
        let c0 = Vec2::new(0.1, 0.1);
        let c1 = c0 + Vec2::new(u - d, 1.5 * u);
        let mut w = build(
            vec![
                polygon(&rect(u, 4.0 * u), c0, 0.0),
                polygon(&rect(u, 4.0 * u), c1, 0.0),
            ],
            0.5,
        );
        refresh_neighbors(&mut w);
        let c = contact_points(&w);
        assert_eq!(c.len(), 1);
        let normals = fabric(&w, &c);
        // The normal stands across the line through the two boundary crossings: δ/2.5 off x.
        assert_angle_close(normals.major_angle(), 0.0, 0.1, "normals");
        let f = contact_vector_fabric(&w, &c);
        let l = Vec2::new(0.5 * u - 0.5 * d, 0.75 * u);
        let expected = Tensor2::outer(l, l).scaled(1.0 / l.norm_squared());
        assert_tensor_close(&f, &expected, 1e-9, "contact vectors");
        assert!(
            (f.trace() - normals.trace()).abs() < 1e-12,
            "both traces are Z"
        );
        assert_angle_close(
            f.major_angle(),
            (0.75f64 / 0.4995).atan().to_degrees(),
            1e-6,
            "θ_F",
        );
    }

    #[test]
    fn square_contacts_and_their_rotation() {
        let s = 0.02;
        let measure = |phi: Real| {
            let mut w = build(square_config(phi), 0.5);
            set_xi(&mut w, 0, 1, 1e-5);
            set_xi(&mut w, 0, 2, -2e-5);
            let c = contact_points(&w);
            assert_eq!(
                c.iter().map(|c| (c.i, c.j)).collect::<Vec<_>>(),
                [(0, 1), (0, 2)]
            );
            (w, c)
        };
        let (w0, c0) = measure(0.0);
        // Contact point of (0, 1): the centroid of the overlap rectangle
        // [s/2 − 0.1 s, s/2] × [−0.2 s, s/2].
        let p = Vec2::new(0.1, 0.1) + Vec2::new(0.5 * s - 0.05 * s, 0.15 * s);
        assert!((c0[0].point - p).norm() < 1e-14, "{:?}", c0[0].point);
        // δ = A / l_c with l_c = 2 s / sqrt(π); force along the (oblique) contact normal.
        let delta = (0.1 * s * 0.7 * s) / (2.0 * s / PI.sqrt());
        let el_n = c0[0].elastic.dot(&c0[0].normal);
        assert!((el_n - KN * delta).abs() < 1e-9 * KN * delta);
        let f0 = fabric(&w0, &c0);
        assert!((f0.trace() - 2.0 * 2.0 / 4.0).abs() < 1e-14);
        let s0 = stress_parts(&c0, 1.0).elastic;
        for deg in [20.0, 90.0, 145.0] {
            let phi: Real = (deg as Real).to_radians();
            let (w, c) = measure(phi);
            assert_tensor_close(&fabric(&w, &c), &f0.rotated(phi), 1e-9, "fabric");
            assert_tensor_close(
                &stress_parts(&c, 1.0).elastic,
                &s0.rotated(phi),
                1e-9,
                "stress",
            );
            let q = Vec2::new(0.1, 0.1) + rot(c0[0].point - Vec2::new(0.1, 0.1), phi);
            assert!((c[0].point - q).norm() < 1e-12);
        }
    }

    #[test]
    fn periodic_pair_uses_the_minimum_image_branch() {
        let l = 0.1;
        let delta = 1e-4;
        let d = 2.0 * A - delta;
        let mut s = SceneBuilder::new(material(0.5), TimeStep::Seconds(1e-6));
        s.particles = vec![
            disc(A, Vec2::new(0.005, 0.05)),
            disc(A, Vec2::new(l + 0.005 - d, 0.05)),
        ];
        s.periodic.lx = Some(l);
        let mut w = s.build().unwrap();
        refresh_neighbors(&mut w);
        let c = contact_points(&w);
        assert_eq!(c.len(), 1);
        assert!((c[0].branch - Vec2::new(-d, 0.0)).norm() < 1e-14);
        assert!((c[0].normal - Vec2::new(-1.0, 0.0)).norm() < 1e-12);
        assert!((c[0].point - Vec2::new(0.005 - A + 0.5 * delta, 0.05)).norm() < 1e-14);
        let s = stress_parts(&c, 1.0).elastic;
        assert!(
            (s.xx - d * KN * delta).abs() < 1e-9 * d * KN * delta,
            "{s:?}"
        );
        assert!((fabric(&w, &c).xx - 1.0).abs() < 1e-14);
    }

    // ---------------------------------------------------------------- viscous part

    #[test]
    fn head_on_approach_gives_the_hand_computed_viscous_force() {
        let delta = 1e-4;
        let d = 2.0 * A - delta;
        let u = 0.3;
        let mut pi = disc(A, Vec2::zeros());
        pi.velocity = Vec3::new(u, 0.0, 0.0);
        let mut pj = disc(A, Vec2::new(d, 0.0));
        pj.velocity = Vec3::new(-u, 0.0, 0.0);
        let w = build(vec![pi, pj], 0.5);
        let c = contact_points(&w);
        assert_eq!(c.len(), 1);
        let m = RHO * THICK * PI * A * A;
        let m_r = 0.5 * m;
        // v_n of j relative to i along n̂ = x̂ is −2u; the force on j is −m_r ν_n v_n n̂.
        let vn = -2.0 * u;
        let f = -m_r * NU_N * vn;
        assert!(
            (c[0].viscous - Vec2::new(f, 0.0)).norm() < 1e-12 * f.abs(),
            "{:?}",
            c[0]
        );
        let s = stress_parts(&c, 0.5);
        assert!((s.viscous.xx - d * f / 0.5).abs() < 1e-12 * (d * f / 0.5));
        assert_eq!((s.viscous.xy, s.viscous.yx, s.viscous.yy), (0.0, 0.0, 0.0));
        assert_tensor_close(&s.total(), &s.elastic.add(&s.viscous), 0.0, "total");
    }

    #[test]
    fn spinning_disc_viscous_force_matches_the_contact_law() {
        // i at rest, j spinning at ω: its contact point moves at ω ẑ × l_j = (0, −ω L), so the
        // tangential damping pushes j along +y with m_r ν_t ω L.
        let delta = 1e-4;
        let d = 2.0 * A - delta;
        let omega = 20.0;
        let mut pj = disc(A, Vec2::new(d, 0.0));
        pj.velocity = Vec3::new(0.05, -0.02, omega);
        let mut w = build(vec![disc(A, Vec2::zeros()), pj], 0.5);
        set_xi(&mut w, 0, 1, 3e-6);
        let c = contact_points(&w);
        assert_eq!(c.len(), 1);
        let m_r = 0.5 * RHO * THICK * PI * A * A;
        let big_l = A - 0.5 * delta;
        // v = v_i − v_j(c) = −(0.05, −0.02) − (0, −ω L)
        let v = Vec2::new(-0.05, 0.02 + omega * big_l);
        let (n, t) = (Vec2::new(1.0, 0.0), Vec2::new(0.0, -1.0));
        let hand = n * (m_r * NU_N * v.dot(&n)) + t * (m_r * NU_T * v.dot(&t));
        assert!(
            (c[0].viscous - hand).norm() < 1e-12 * hand.norm(),
            "{:?}",
            c[0]
        );
        assert!(c[0].viscous.y > 0.0);

        // The same numbers through the step's law: force on i is −(elastic + viscous).
        let p = w.neighbors.pairs[0];
        let (g, dl) = w
            .pair_geometry(&p, &[], &mut ClipBuffer::default())
            .unwrap();
        let mut hist = p.hist;
        hist.touching = true;
        let f_i = pair_force::<true>(&w.material, KN * dl, m_r, &g, v, 0.0, &mut hist);
        assert!(!hist.sliding);
        let f_j = c[0].elastic + c[0].viscous;
        assert!(
            (f_i + f_j).norm() < 1e-12 * f_j.norm(),
            "{f_i:?} vs {f_j:?}"
        );
    }

    // ---------------------------------------------------------------- inertia

    #[test]
    fn rectangle_inertia_tensor_and_orientation() {
        let (a, b) = (0.03, 0.01);
        let rho_t = RHO * THICK;
        let w = build(vec![polygon(&rect(a, b), Vec2::new(0.2, 0.1), 0.0)], 0.5);
        let i = particle_inertia(&w, 0);
        let hand = Tensor2 {
            xx: rho_t * a * b.powi(3) / 12.0,
            yy: rho_t * a.powi(3) * b / 12.0,
            ..Default::default()
        };
        assert_tensor_close(&i, &hand, 1e-12, "unrotated rectangle");
        assert!((i.trace() - w.bodies.inertia(0)).abs() < 1e-12 * w.bodies.inertia(0));
        assert_eq!(particle_orientation(&w, 0), 0.0);

        for deg in [30.0, 120.0, -30.0] {
            let phi: Real = (deg as Real).to_radians();
            let w = build(vec![polygon(&rect(a, b), Vec2::new(0.2, 0.1), phi)], 0.5);
            let i = particle_inertia(&w, 0);
            assert_tensor_close(&i, &hand.rotated(phi), 1e-12, "rotated rectangle");
            assert_angle_close(particle_orientation(&w, 0), deg, 1e-9, "θ^p");
            assert!((i.trace() - w.bodies.inertia(0)).abs() < 1e-12 * w.bodies.inertia(0));
        }
        let w = build(
            vec![polygon(&rect(a, b), Vec2::zeros(), 30f64.to_radians())],
            0.5,
        );
        assert!((particle_orientation(&w, 0) - 30.0).abs() < 1e-9);
        assert!((mean_orientation(&w) - 30.0).abs() < 1e-9);
    }

    #[test]
    fn triangle_product_of_inertia_and_disc_inertia() {
        // Right triangle (0,0), (p,0), (0,h): ∫xy dA about the centroid is −p²h²/72, so
        // I_xy = +ρ t p² h² / 72; ∫x² = p³h/36, ∫y² = p h³/36.
        let (p, h) = (0.04, 0.015);
        let tri = [Vec2::zeros(), Vec2::new(p, 0.0), Vec2::new(0.0, h)];
        let w = build(vec![polygon(&tri, Vec2::zeros(), 0.0)], 0.5);
        let rho_t = RHO * THICK;
        let i = particle_inertia(&w, 0);
        let hand = Tensor2 {
            xx: rho_t * p * h.powi(3) / 36.0,
            xy: rho_t * p * p * h * h / 72.0,
            yx: rho_t * p * p * h * h / 72.0,
            yy: rho_t * p.powi(3) * h / 36.0,
        };
        assert_tensor_close(&i, &hand, 1e-12, "triangle");
        assert!((i.trace() - w.bodies.inertia(0)).abs() < 1e-12 * w.bodies.inertia(0));

        let w = build(
            vec![disc(A, Vec2::zeros()), disc(2.0 * A, Vec2::new(1.0, 0.0))],
            0.5,
        );
        for (k, a) in [(0, A), (1, 2.0 * A)] {
            let i = particle_inertia(&w, k);
            let q = rho_t * PI * a.powi(4) / 4.0;
            assert!((i.xx - q).abs() < 1e-12 * q && (i.yy - q).abs() < 1e-12 * q);
            assert_eq!((i.xy, i.yx), (0.0, 0.0));
            assert!((i.trace() - w.bodies.inertia(k)).abs() < 1e-12 * w.bodies.inertia(k));
            assert_eq!(particle_orientation(&w, k), 0.0);
        }
        let m = mean_inertia(&w);
        let q = rho_t * PI * (A.powi(4) + 16.0 * A.powi(4)) / 8.0;
        assert!((m.xx - q).abs() < 1e-12 * q && (m.yy - q).abs() < 1e-12 * q);
        assert_eq!(mean_orientation(&w), 0.0);
    }

    /// 3 × 1 cm rectangles 10 cm apart along x, turned by `degrees`.
    fn rectangles_at(degrees: &[Real]) -> World {
        let ps = degrees
            .iter()
            .enumerate()
            .map(|(k, deg)| {
                polygon(
                    &rect(0.03, 0.01),
                    Vec2::new(0.1 * k as Real, 0.0),
                    deg.to_radians(),
                )
            })
            .collect();
        build(ps, 0.5)
    }

    #[test]
    fn the_orientation_of_a_subset_is_that_of_its_own_bodies() {
        let w = rectangles_at(&[10.0, 50.0, 120.0, 120.0]);
        assert!((orientation_of(&w, [0, 1]) - 30.0).abs() < 1e-9);
        assert!((orientation_of(&w, [2, 3]) - 120.0).abs() < 1e-9);
        assert!((orientation_of(&w, 0..4) - mean_orientation(&w)).abs() < 1e-9);
        assert_eq!(orientation_of(&w, []), 0.0);
    }

    #[test]
    fn mean_orientation_of_rectangles_at_10_and_50_degrees_is_30() {
        let w = rectangles_at(&[10.0, 50.0, 10.0, 50.0]);
        assert!((particle_orientation(&w, 0) - 10.0).abs() < 1e-9);
        assert!((particle_orientation(&w, 1) - 50.0).abs() < 1e-9);
        assert!(
            (mean_orientation(&w) - 30.0).abs() < 1e-9,
            "{}",
            mean_orientation(&w)
        );
        let m = mean_inertia(&w);
        let avg = particle_inertia(&w, 0)
            .add(&particle_inertia(&w, 1))
            .scaled(0.5);
        assert_tensor_close(&m, &avg, 1e-14, "mean inertia");
        // Rectangles at 170° and 10° average to a horizontal long axis (0°, i.e. ≈ 180°).
        let w = rectangles_at(&[170.0, 10.0]);
        assert_angle_close(mean_orientation(&w), 0.0, 1e-9, "θ_I");
    }
}
