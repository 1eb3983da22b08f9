//! The two-particle relaxation test of Sec. 6.2–6.3 (Fig. 6.3, 6.9): particle j touching a fixed
//! particle i with the line of centres at 45°, loaded by a constant force, relaxing until its
//! kinetic energy has decayed. In the elastic regime (μ large) E_k decays as exp(−t/t_R)
//! (Eq. 6.2), and the way t_R depends on Δt/t_c measures the error of the tangential spring.
//!
//! Two loadings. The thesis's: a force of fixed direction along −x at j's centre, j at rest and
//! just touching. It is well posed only with j's rotation suppressed: a free disc has a rolling
//! mode around i that does not stretch the spring, and a force of fixed direction rolls it off.
//! With rotation on, j is loaded by a central force of the same magnitude (always towards i's
//! centre), starts at the normal equilibrium overlap, so the normal mode is not excited, and
//! with a slip of its contact point that carries no rolling momentum (m l u = I ω for a centre
//! speed u along t̂ and a spin ω, l the branch length); only the tangential mode then rings.

use super::{MaterialSpec, ParticleShape, ParticleSpec, SceneBuilder, SceneError, TimeStep};
use crate::contact::TangentialModel;
use crate::integrate::Integrator;
use crate::math::{Real, Vec2};
use crate::shape::{ConvexPolygon, Disc, ShapeError};
use crate::world::{BodyLoad, LoadKind, Vec3, World};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_1_SQRT_2, PI};

/// The shape of the two particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PairShape {
    /// Two discs of radius a (Fig. 6.3).
    Disc,
    /// Two identical regular polygons of `sides` vertices (even) and circumradius a, touching
    /// face to face (Fig. 6.9).
    Polygon {
        /// Number of vertices (even, so that opposite faces are parallel).
        sides: usize,
    },
}

/// How j is loaded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PairLoading {
    /// The thesis's: a constant force along −x at j's centre, j at rest and just touching.
    Thesis,
    /// A constant force towards i's centre, j at the normal equilibrium overlap with a slip that
    /// carries no rolling momentum.
    Central,
}

/// The two-particle test's set-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoParticle {
    /// Disc radius, or the polygons' circumradius a (m).
    pub radius: Real,
    /// Shape of both particles.
    pub shape: PairShape,
    /// Loading of j.
    pub loading: PairLoading,
    /// Whether j rotates (i never moves).
    pub rotation: bool,
    /// Load magnitude F in units of k_n a: the static normal overlap is about F/k_n.
    pub load: Real,
    /// Initial slip speed of the central loading in units of δ ω₀ (δ = the equilibrium overlap,
    /// ω₀ = sqrt(k_n/m_r)): the amplitude of the tangential oscillation in units of δ, roughly.
    pub slip: Real,
    /// Contact and rod parameters.
    pub material: MaterialSpec,
    /// Time step.
    pub dt: TimeStep,
    /// Time integrator.
    pub integrator: Integrator,
    /// Tangential spring model.
    pub tangential: TangentialModel,
}

/// Unit normal of the pair, from i to j: 45° to the x axis.
const NORMAL: Vec2 = Vec2::new(FRAC_1_SQRT_2, FRAC_1_SQRT_2);
/// Unit tangent of the pair (n̂ turned by −90°).
const TANGENT: Vec2 = Vec2::new(FRAC_1_SQRT_2, -FRAC_1_SQRT_2);

impl TwoParticle {
    /// Body-frame shape, and the distance from its centroid to the face (or rim) that touches.
    fn body(&self) -> Result<(ParticleShape, Real), SceneError> {
        let a = self.radius;
        Ok(match self.shape {
            PairShape::Disc => (ParticleShape::Disc(Disc::new(a).map_err(shape_error)?), a),
            PairShape::Polygon { sides } => {
                let n = sides as Real;
                // A face normal along 45°: the face between vertices at 45° ∓ π/n.
                let phase = PI / 4.0 - PI / n;
                let world: Vec<Vec2> = (0..sides)
                    .map(|k| {
                        let t = phase + 2.0 * PI * k as Real / n;
                        Vec2::new(a * t.cos(), a * t.sin())
                    })
                    .collect();
                let (poly, _) = ConvexPolygon::from_world(&world).map_err(shape_error)?;
                (ParticleShape::Polygon(poly), a * (PI / n).cos())
            }
        })
    }

    /// The normal overlap at which the contact force balances the load F: δ = F/k_n for discs;
    /// for face-to-face polygons the overlap is a strip of the face length w, A = w δ, and
    /// f_n = k_n A/l_c (Eq. 2.3) gives δ = F l_c/(k_n w).
    fn equilibrium_overlap(&self, force: Real, shape: &ParticleShape) -> Real {
        let kn = self.material.kn;
        match (self.shape, shape) {
            (PairShape::Polygon { sides }, ParticleShape::Polygon(p)) => {
                let w = 2.0 * self.radius * (PI / sides as Real).sin();
                let lc = 2.0 * (p.area / PI).sqrt();
                force * lc / (kn * w)
            }
            _ => force / kn,
        }
    }

    /// The overlap j starts at: 0 for the thesis's loading, the equilibrium one for the central.
    fn initial_overlap(&self) -> Real {
        match (self.loading, self.body()) {
            (PairLoading::Central, Ok((shape, _))) => {
                self.equilibrium_overlap(self.load * self.material.kn * self.radius, &shape)
            }
            _ => 0.0,
        }
    }

    /// The world: body 0 is i (fixed), body 1 is j (loaded), with the chosen time step.
    pub fn build(&self) -> Result<World, SceneError> {
        if let PairShape::Polygon { sides } = self.shape {
            if sides < 4 || sides % 2 != 0 {
                return Err(SceneError::OutOfRange {
                    name: "sides",
                    value: sides as Real,
                    allowed: "an even number of sides >= 4 (opposite faces parallel)".into(),
                });
            }
        }
        if !(self.load.is_finite() && self.load > 0.0 && self.load < 0.1) {
            return Err(SceneError::OutOfRange {
                name: "load",
                value: self.load,
                allowed: "0 < load < 0.1 (F/(k_n a): small overlaps)".into(),
            });
        }
        let (shape, reach) = self.body()?;
        let mut sb = SceneBuilder::new(self.material, self.dt);
        sb.integrator = self.integrator;
        sb.tangential = self.tangential;
        let mut i = ParticleSpec::new(shape.clone(), Vec2::zeros());
        i.translation = false;
        i.rotation = false;
        sb.particles.push(i);
        let force = self.load * self.material.kn * self.radius;
        let mass = sb.mean_mass();
        let (mut j, kind) = match self.loading {
            PairLoading::Thesis => (
                ParticleSpec::new(shape, NORMAL * (2.0 * reach)),
                LoadKind::Force(Vec2::new(-force, 0.0)),
            ),
            PairLoading::Central => {
                let delta = self.equilibrium_overlap(force, &shape);
                let inertia = match &shape {
                    ParticleShape::Disc(d) => mass * d.polar_second_moment() / d.area(),
                    ParticleShape::Polygon(p) => mass * p.second_moment / p.area,
                };
                let omega0 = (self.material.kn / (0.5 * mass)).sqrt();
                let u = self.slip * delta * omega0;
                let mut j = ParticleSpec::new(shape, NORMAL * (2.0 * reach - delta));
                let spin = if self.rotation {
                    mass * (reach - 0.5 * delta) * u / inertia
                } else {
                    0.0
                };
                j.velocity = Vec3::new(u * TANGENT.x, u * TANGENT.y, spin);
                (
                    j,
                    LoadKind::Central {
                        center: Vec2::zeros(),
                        magnitude: force,
                    },
                )
            }
        };
        j.rotation = self.rotation;
        sb.particles.push(j);
        sb.loads.push(BodyLoad { body: 1, kind });
        sb.build()
    }

    /// The Δt → 0 relaxation time t_R (s) where it is known in closed form: the tangential mode
    /// of j is a damped oscillator of effective mass M under the contact damping m_r ν_t
    /// (m_r = m_j, i being fixed), whose energy decays at the rate m_r ν_t/M; M = m without rotation (discs and face-to-face
    /// polygons alike), M = (1/m + l²/I)⁻¹ for a rolling-free slip of a disc, with the branch
    /// length l = a − δ/2 to the middle of the overlap (M = m/3 when δ ≪ a). `None` for
    /// polygons with rotation, whose tangential and rocking modes couple.
    pub fn relaxation_limit(&self, world: &World) -> Option<Real> {
        let b = world.bodies();
        let mj = b.mass(1);
        // i does not move, so it counts as infinitely heavy in the contact damping.
        let m_r = mj;
        let nu_t = world.material().nu_t;
        let big_m = match (self.rotation, self.shape) {
            (false, _) => mj,
            (true, PairShape::Disc) => {
                let l = self.radius - 0.5 * self.initial_overlap();
                1.0 / (1.0 / mj + l * l / b.inertia(1))
            }
            (true, PairShape::Polygon { .. }) => return None,
        };
        (nu_t > 0.0).then(|| big_m / (m_r * nu_t))
    }
}

fn shape_error(cause: ShapeError) -> SceneError {
    SceneError::Shape { index: 0, cause }
}
