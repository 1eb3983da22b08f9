//! Scene assembly: from particle shapes, material, boundaries and numerics to a [`World`].
//!
//! [`SceneBuilder`] is the general entry point; [`slow_shear`] builds the Chapter 5 fault-gouge
//! cell from the intact tiling.

pub mod two_particle;

use crate::boundary::{BlockVertical, DrivenBlock, Periodic, Wall, WallControl, WallLength};
use crate::contact::material::{contact_time, oscillation_period};
use crate::contact::{DampingSpec, Material, MaterialError, TangentialModel};
use crate::integrate::Integrator;
use crate::math::{Real, Vec2};
use crate::shape::{ConvexPolygon, Disc, ShapeError, ShapeFamily};
use crate::tessellation::{self, LatticeParams, StretchAxis, TessellationError};
use crate::world::{Bodies, BodyLoad, Vec3, World};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Why a scene could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// A material value is unphysical.
    #[error(transparent)]
    Material(#[from] MaterialError),
    /// A particle shape is invalid.
    #[error("particle {index}: {cause}")]
    Shape {
        /// Particle index.
        index: usize,
        /// The shape error (in the message, not as a source: it would be printed twice).
        cause: ShapeError,
    },
    /// Sample generation failed.
    #[error(transparent)]
    Tessellation(#[from] TessellationError),
    /// The scene has no particles.
    #[error("the scene has no particles")]
    Empty,
    /// A scene holds one shape family.
    #[error("particle {0} is a {1:?} but the scene holds {2:?}s; a scene holds one shape family")]
    MixedFamilies(usize, ShapeFamily, ShapeFamily),
    /// A numeric setting is out of range.
    #[error("{name} = {value} is out of range: {allowed}")]
    OutOfRange {
        /// Setting name as in job files.
        name: &'static str,
        /// The offending value.
        value: Real,
        /// The allowed range.
        allowed: String,
    },
}

fn out_of_range(name: &'static str, value: Real, allowed: impl Into<String>) -> SceneError {
    SceneError::OutOfRange {
        name,
        value,
        allowed: allowed.into(),
    }
}

/// The time step, absolute or as a fraction of the contact time t_c (Eq. 2.15).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeStep {
    /// Δt in seconds.
    Seconds(Real),
    /// Δt = fraction · t_c, with t_c of two mean particles.
    FractionOfContactTime(Real),
}

impl TimeStep {
    /// Δt in seconds, given the contact time `tc` (Eq. 2.15) a fraction refers to.
    pub fn seconds(self, tc: Real) -> Real {
        match self {
            TimeStep::Seconds(dt) => dt,
            TimeStep::FractionOfContactTime(f) => f * tc,
        }
    }
}

/// Material and rod parameters of a scene, as job files give them; [`Material`] is the
/// resolved form the contact law reads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MaterialSpec {
    /// Normal stiffness k_n (N/m).
    pub kn: Real,
    /// k_t/k_n.
    pub kt_over_kn: Real,
    /// Friction coefficient μ.
    pub mu: Real,
    /// Contact damping.
    pub damping: DampingSpec,
    /// Background damping ν_b (1/s).
    pub nu_b: Real,
    /// Density ρ (kg/m³).
    pub density: Real,
    /// Rod thickness t (m): mass = ρ A t.
    pub thickness: Real,
}

/// One particle to add.
#[derive(Debug, Clone, PartialEq)]
pub enum ParticleShape {
    /// A convex polygon (body frame).
    Polygon(ConvexPolygon),
    /// A disc.
    Disc(Disc),
}

/// A particle and its initial state.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleSpec {
    /// Shape.
    pub shape: ParticleShape,
    /// Centroid position.
    pub position: Vec2,
    /// Orientation θ (rad) of the body frame.
    pub angle: Real,
    /// Initial (v_x, v_y, ω).
    pub velocity: Vec3,
    /// Whether x and y are integrated.
    pub translation: bool,
    /// Whether θ is integrated.
    pub rotation: bool,
}

impl ParticleSpec {
    /// A free particle at rest.
    pub fn new(shape: ParticleShape, position: Vec2) -> Self {
        Self {
            shape,
            position,
            angle: 0.0,
            velocity: Vec3::zeros(),
            translation: true,
            rotation: true,
        }
    }
}

/// Time-step guidance printed for every run (Sec. 2.7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimestepInfo {
    /// Δt (s).
    pub dt: Real,
    /// Contact duration t_c of two mean particles (Eq. 2.15).
    pub contact_time: Real,
    /// Oscillation period t_s of the lightest particle (Eq. 2.14).
    pub oscillation_period: Real,
    /// The particles' smallest dimension over their size, [`width_ratio`]: 1 for discs.
    pub width_ratio: Real,
    /// The contact time of the particles' shape, t_c* = t_c × [`width_ratio`]: the time a
    /// dense packing's fastest motion takes, which the integrators' step limits are fractions
    /// of ([`Integrator::packing_step_limit`]). Elongated particles have a shorter one.
    pub shape_contact_time: Real,
    /// The relative error of relaxation times that the Cundall spring's increment v_t Δt makes
    /// at this Δt: it adds a damping k_t Δt/2 to the contact's m_r ν_t (two mean particles),
    /// i.e. k_t Δt/(2 m_r ν_t) (Sec. 6.2, measured in the two-particle test). `None` without
    /// tangential damping or friction, or with the geometric spring, which has no such term.
    pub cundall_relaxation_error: Option<Real>,
}

impl std::fmt::Display for TimestepInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "dt = {:.4e} s = {:.4} t_c = {:.4} t_s (t_c = {:.4e} s, t_s = {:.4e} s; the thesis advises dt < t_c/5 and dt < t_s/10)",
            self.dt,
            self.dt / self.contact_time,
            self.dt / self.oscillation_period,
            self.contact_time,
            self.oscillation_period
        )?;
        if self.width_ratio != 1.0 {
            write!(
                f,
                "; dt = {:.4} t_c* (t_c* = {:.4e} s, t_c scaled by the particles' smallest dimension, {:.3} of their size)",
                self.dt / self.shape_contact_time,
                self.shape_contact_time,
                self.width_ratio
            )?;
        }
        if let Some(e) = self.cundall_relaxation_error {
            write!(
                f,
                "; the Cundall spring's increment adds a damping k_t dt/2 that shortens the relaxation of a contact of two mean particles by about {:.3} % at this dt (the geometric spring has no such error)",
                100.0 * e
            )?;
        }
        Ok(())
    }
}

/// Assembles a [`World`].
#[derive(Debug, Clone)]
pub struct SceneBuilder {
    /// Particles.
    pub particles: Vec<ParticleSpec>,
    /// Material.
    pub material: MaterialSpec,
    /// Time step.
    pub dt: TimeStep,
    /// Integrator.
    pub integrator: Integrator,
    /// Tangential spring model.
    pub tangential: TangentialModel,
    /// Walls.
    pub walls: Vec<Wall>,
    /// Driven blocks: member indices, horizontal velocity, vertical behaviour.
    pub blocks: Vec<(Vec<u32>, Real, BlockVertical)>,
    /// Periodic axes.
    pub periodic: Periodic,
    /// External loads.
    pub loads: Vec<BodyLoad>,
    /// Verlet skin as a fraction of the mean halo radius.
    pub skin_fraction: Real,
}

impl SceneBuilder {
    /// A builder with no particles, Gear + Cundall, and a skin of 0.2 mean halo radii.
    pub fn new(material: MaterialSpec, dt: TimeStep) -> Self {
        Self {
            particles: Vec::new(),
            material,
            dt,
            integrator: Integrator::Gear5,
            tangential: TangentialModel::Cundall,
            walls: Vec::new(),
            blocks: Vec::new(),
            periodic: Periodic::default(),
            loads: Vec::new(),
            skin_fraction: 0.2,
        }
    }

    /// Mean particle mass ⟨m⟩ = ρ t ⟨A⟩.
    pub fn mean_mass(&self) -> Real {
        let n = self.particles.len().max(1) as Real;
        self.particles
            .iter()
            .map(|p| self.mass_of(&p.shape))
            .sum::<Real>()
            / n
    }

    fn mass_of(&self, s: &ParticleShape) -> Real {
        let area = match s {
            ParticleShape::Polygon(p) => p.area,
            ParticleShape::Disc(d) => d.area(),
        };
        self.material.density * self.material.thickness * area
    }

    /// Build the world. Checks run in this order and the first failure is returned: density and
    /// thickness, at least one particle, material, each particle (finite pose, one shape
    /// family), block members, periodic lengths, Δt.
    pub fn build(self) -> Result<World, SceneError> {
        let m = &self.material;
        if !(m.density.is_finite() && m.density > 0.0) {
            return Err(out_of_range("density", m.density, "ρ > 0 kg/m³"));
        }
        if !(m.thickness.is_finite() && m.thickness > 0.0) {
            return Err(out_of_range("thickness", m.thickness, "t > 0 m"));
        }
        let Some(first) = self.particles.first() else {
            return Err(SceneError::Empty);
        };
        let family = match first.shape {
            ParticleShape::Polygon(_) => ShapeFamily::Polygon,
            ParticleShape::Disc(_) => ShapeFamily::Disc,
        };
        let mean_mass = self.mean_mass();
        let material = Material::new(m.kn, m.kt_over_kn, m.mu, m.damping, m.nu_b, mean_mass)?;
        let mut b = self.bodies(family)?;
        let blocks = self.driven_blocks(&mut b)?;
        let n = b.len();
        let mean_radius = b.radius.iter().sum::<Real>() / n as Real;
        let skin = self.skin_fraction * mean_radius;
        let rmax = b.radius.iter().copied().fold(0.0, Real::max);
        self.check_periodic(2.0 * rmax + skin)?;
        let tc = contact_time(material.kn, 0.5 * mean_mass, material.nu_n);
        let dt = self.dt.seconds(tc);
        if !(dt.is_finite() && dt > 0.0) {
            return Err(out_of_range("dt", dt, "Δt > 0 s"));
        }
        Ok(World::from_parts(
            family,
            material,
            self.tangential,
            self.integrator,
            dt,
            b,
            skin,
            self.walls,
            blocks,
            self.periodic,
            self.loads,
        ))
    }

    /// The particles as [`Bodies`], all free; every particle must have a finite pose and be of
    /// `family`.
    fn bodies(&self, family: ShapeFamily) -> Result<Bodies, SceneError> {
        let m = &self.material;
        let mut b = Bodies::default();
        b.vertex_start.push(0);
        let rho_t = m.density * m.thickness;
        for (index, p) in self.particles.iter().enumerate() {
            if !(p.position.iter().all(|x| x.is_finite()) && p.angle.is_finite()) {
                return Err(SceneError::Shape {
                    index,
                    cause: ShapeError::NonFinite(0),
                });
            }
            let (area, j, radius, fam) = match &p.shape {
                ParticleShape::Polygon(poly) => {
                    b.body_vertices.extend_from_slice(&poly.vertices);
                    (
                        poly.area,
                        poly.second_moment,
                        poly.radius,
                        ShapeFamily::Polygon,
                    )
                }
                ParticleShape::Disc(d) => (
                    d.area(),
                    d.polar_second_moment(),
                    d.radius,
                    ShapeFamily::Disc,
                ),
            };
            if fam != family {
                return Err(SceneError::MixedFamilies(index, fam, family));
            }
            b.vertex_start.push(b.body_vertices.len() as u32);
            b.kin.push([
                Vec3::new(p.position.x, p.position.y, p.angle),
                p.velocity,
                Vec3::zeros(),
            ]);
            b.mass.push(rho_t * area);
            b.inertia.push(rho_t * j);
            b.inv_mass.push(if p.translation {
                1.0 / (rho_t * area)
            } else {
                0.0
            });
            b.inv_inertia
                .push(if p.rotation { 1.0 / (rho_t * j) } else { 0.0 });
            b.radius.push(radius);
            b.area.push(area);
            b.char_radius.push((area / std::f64::consts::PI).sqrt());
            b.group.push(0);
        }
        Ok(b)
    }

    /// The driven blocks, marking their members in `b` (group id, translation and rotation
    /// handed to the block) and recording their reference poses.
    fn driven_blocks(&self, b: &mut Bodies) -> Result<Vec<DrivenBlock>, SceneError> {
        let n = b.len();
        let mut blocks = Vec::new();
        for (bi, (members, vx, vertical)) in self.blocks.iter().enumerate() {
            let mut members = members.clone();
            members.sort_unstable();
            members.dedup();
            let mut reference = Vec::with_capacity(members.len());
            for &k in &members {
                let k = k as usize;
                if k >= n {
                    return Err(out_of_range(
                        "block member",
                        k as Real,
                        format!("particle index < {n}"),
                    ));
                }
                if b.group[k] != 0 {
                    return Err(out_of_range(
                        "block member",
                        k as Real,
                        "each particle in at most one block",
                    ));
                }
                b.group[k] = bi as u32 + 1;
                b.inv_mass[k] = 0.0;
                b.inv_inertia[k] = 0.0;
                reference.push((b.position(k), b.kin[k][0].z));
            }
            blocks.push(DrivenBlock {
                members,
                reference,
                vx: *vx,
                vertical: *vertical,
                state: [0.0; 6],
                force: Vec2::zeros(),
            });
        }
        Ok(blocks)
    }

    /// Each periodic length must exceed twice the interaction `range` (2 R_max + skin) so that
    /// the minimum image of a pair is unique (Sec. 2.6.2).
    fn check_periodic(&self, range: Real) -> Result<(), SceneError> {
        for (name, l) in [
            ("periodic length x", self.periodic.lx),
            ("periodic length y", self.periodic.ly),
        ] {
            if let Some(l) = l {
                if !(l.is_finite() && l > 2.0 * range) {
                    return Err(out_of_range(
                        name,
                        l,
                        format!(
                            "> 2 (2 R_max + skin) = {:.4e} m so that the minimum image is unique",
                            2.0 * range
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The smallest dimension of the free particles relative to their size: the mean over them of
/// the minimum width w (the smallest distance between two parallel lines enclosing the
/// particle) over the diameter 2c of the disc of the same area (Eq. 2.3's c). 1 for discs,
/// about 0.86 for the thesis's λ = 1 Voronoi cells, and falling as 1/√λ for cells stretched
/// at constant area (0.66 at λ = 2.3, 0.51 at λ = 4). The time step an integrator needs in a
/// dense packing was measured to scale with it (docs/accuracy.md): [`TimestepInfo::shape_contact_time`].
pub fn width_ratio(b: &Bodies) -> Real {
    let (mut sum, mut count) = (0.0, 0usize);
    for k in (0..b.len()).filter(|&k| b.group[k] == 0) {
        let v = &b.body_vertices[b.vertex_start[k] as usize..b.vertex_start[k + 1] as usize];
        if v.len() < 3 || b.char_radius[k] <= 0.0 {
            continue;
        }
        sum += min_width(v) / (2.0 * b.char_radius[k]);
        count += 1;
    }
    if count == 0 {
        1.0
    } else {
        sum / count as Real
    }
}

/// Minimum width of a convex polygon: the smallest, over its sides, of the largest distance of
/// a vertex from the side's line (the minimum is always attained against a side).
fn min_width(v: &[Vec2]) -> Real {
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            let side = b - a;
            let len = side.norm();
            v.iter()
                .map(|p| crate::math::cross(side, p - a).abs() / len)
                .fold(0.0, Real::max)
        })
        .fold(Real::INFINITY, Real::min)
}

/// Time-step guidance for a built world.
pub fn timestep_info(w: &World) -> TimestepInfo {
    let b = &w.bodies;
    let n = b.len().max(1) as Real;
    let mean = b.mass.iter().sum::<Real>() / n;
    let min = b.mass.iter().copied().fold(Real::INFINITY, Real::min);
    let m = &w.material;
    let cundall = w.tangential == TangentialModel::Cundall && m.mu > 0.0 && m.nu_t > 0.0;
    TimestepInfo {
        dt: w.dt,
        contact_time: contact_time(m.kn, 0.5 * mean, m.nu_n),
        oscillation_period: oscillation_period(m.kn, min),
        width_ratio: width_ratio(b),
        shape_contact_time: contact_time(m.kn, 0.5 * mean, m.nu_n) * width_ratio(b),
        cundall_relaxation_error: cundall.then(|| m.kt * w.dt / (2.0 * 0.5 * mean * m.nu_t)),
    }
}

/// The Chapter 5 slow-shear (fault gouge) cell: the intact tiling of an nx × ny vectorizable
/// random lattice, periodic in x, whose bottom and top rows are driven rigid blocks moving at
/// ∓γ̇h/2 (h the sample height) at constant volume.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlowShearConfig {
    /// Lattice cells along x.
    pub nx: usize,
    /// Lattice cells along y (including the two driven rows).
    pub ny: usize,
    /// Cell size ℓ (m).
    pub ell: Real,
    /// Disorder a/ℓ of the lattice.
    pub disorder: Real,
    /// Aspect ratio λ ≥ 1.
    pub lambda: Real,
    /// Stretch axis.
    pub axis: StretchAxis,
    /// Random rotation of each polygon (HR/VR samples).
    pub random_rotation: bool,
    /// Seed of the tessellation and of the random rotations.
    pub seed: u64,
    /// Material.
    pub material: MaterialSpec,
    /// Time step.
    pub dt: TimeStep,
    /// Shear rate γ̇ (1/s).
    pub shear_rate: Real,
    /// Integrator.
    pub integrator: Integrator,
    /// Tangential model.
    pub tangential: TangentialModel,
    /// Whether the gouge particles may rotate.
    pub rotation: bool,
}

impl Default for SlowShearConfig {
    /// The thesis's parameters (Sec. 5.2, 6.2): 16×16, k_n = 400 N/m, ε_n = 0.9875, μ = 0.5,
    /// k_t/k_n = 1/3, ν_t/ν_n = k_t/k_n, Δt = 0.005 s, γ̇ = 1.25·10⁻⁵ 1/s. The density
    /// 3·10⁶ kg/m³ with t = 1 cm gives ⟨m⟩ = 3 kg and t_c = 0.192 s, so that Δt = 13/500 t_c.
    fn default() -> Self {
        Self {
            nx: 16,
            ny: 16,
            ell: 0.01,
            disorder: 1.0,
            lambda: 1.0,
            axis: StretchAxis::H,
            random_rotation: false,
            seed: 1,
            material: MaterialSpec {
                kn: 400.0,
                kt_over_kn: 1.0 / 3.0,
                mu: 0.5,
                damping: DampingSpec::NormalRestitution {
                    eps_n: 0.9875,
                    nu_t_over_nu_n: 1.0 / 3.0,
                },
                nu_b: 0.0,
                density: 3.0e6,
                thickness: 0.01,
            },
            dt: TimeStep::Seconds(0.005),
            shear_rate: 1.25e-5,
            integrator: Integrator::Gear5,
            tangential: TangentialModel::Cundall,
            rotation: true,
        }
    }
}

/// The vectorizable random lattice of (nx, ny, ℓ, a/ℓ), periodic in x or not, stretched to λ
/// along `axis` and, for HR/VR samples, turned at random (Sec. 2.4), from `rng`.
fn stretched_lattice(
    (nx, ny, ell, disorder): (usize, usize, Real, Real),
    (lambda, axis, random_rotation): (Real, StretchAxis, bool),
    periodic_x: bool,
    rng: &mut ChaCha8Rng,
) -> Result<tessellation::Tessellation, SceneError> {
    let mut t = tessellation::vectorizable_lattice(
        &LatticeParams {
            nx,
            ny,
            ell,
            a: disorder * ell,
            periodic_x,
            periodic_y: false,
        },
        rng,
    )?;
    tessellation::stretch(&mut t, lambda, axis)?;
    if random_rotation {
        tessellation::rotate_randomly(&mut t, rng);
    }
    Ok(t)
}

/// Build the slow-shear cell described by `cfg`.
pub fn slow_shear(cfg: &SlowShearConfig) -> Result<World, SceneError> {
    if cfg.ny < 3 {
        return Err(out_of_range(
            "ny",
            cfg.ny as Real,
            "ny >= 3 (two driven rows and a gouge)",
        ));
    }
    if !cfg.shear_rate.is_finite() {
        return Err(out_of_range("shear_rate", cfg.shear_rate, "finite"));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let t = stretched_lattice(
        (cfg.nx, cfg.ny, cfg.ell, cfg.disorder),
        (cfg.lambda, cfg.axis, cfg.random_rotation),
        true,
        &mut rng,
    )?;
    let mut sb = SceneBuilder::new(cfg.material, cfg.dt);
    sb.integrator = cfg.integrator;
    sb.tangential = cfg.tangential;
    sb.periodic = Periodic {
        lx: Some(t.width),
        ly: None,
    };
    let mut bottom = Vec::new();
    let mut top = Vec::new();
    for (k, cell) in t.cells.iter().enumerate() {
        let (poly, c) = ConvexPolygon::from_world(cell).map_err(|source| SceneError::Shape {
            index: k,
            cause: source,
        })?;
        let row = k / t.nx;
        let mut p = ParticleSpec::new(ParticleShape::Polygon(poly), c);
        p.rotation = cfg.rotation;
        sb.particles.push(p);
        if row == 0 {
            bottom.push(k as u32);
        } else if row == t.ny - 1 {
            top.push(k as u32);
        }
    }
    let v = 0.5 * cfg.shear_rate * t.height;
    sb.blocks.push((bottom, -v, BlockVertical::Fixed));
    sb.blocks.push((top, v, BlockVertical::Fixed));
    sb.build()
}

/// The box of a sample preparation (Sec. 2.4.2): an nx × ny vectorizable random lattice,
/// stretched to λ and optionally turned at random, its centroids moved apart from the centre by
/// `expansion` (the shapes are kept), inside four frictionless stress-controlled walls one
/// largest halo radius beyond the farthest vertex on each side. Walls, in this order: 0 bottom, 1 top, 2 left, 3 right; each pair
/// is pushed by `pressure` acting on the current separation of the other pair, so `pressure`
/// is an isotropic stress (N/m). The protocol that compacts and compresses the box (gravity,
/// pressure steps, relaxation) is the caller's: the engine provides the box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PreparationBox {
    /// Lattice cells along x.
    pub nx: usize,
    /// Lattice cells along y.
    pub ny: usize,
    /// Cell size ℓ (m).
    pub ell: Real,
    /// Disorder a/ℓ of the lattice.
    pub disorder: Real,
    /// Aspect ratio λ ≥ 1.
    pub lambda: Real,
    /// Stretch axis.
    pub axis: StretchAxis,
    /// Random rotation of each polygon (HR/VR samples).
    pub random_rotation: bool,
    /// Seed of the tessellation and of the random rotations.
    pub seed: u64,
    /// Factor (≥ 1) by which the centroids are moved apart from the centre.
    pub expansion: Real,
    /// Mass of each wall (kg).
    pub wall_mass: Real,
    /// Speed (m/s) of the random initial velocities that jumble the expanded tiling, so that
    /// the compression builds a random packing instead of closing the tiling again: each
    /// particle gets a velocity of this magnitude in a random direction and an angular velocity
    /// uniform in ±agitation/ℓ (drawn after the tessellation, in particle order).
    pub agitation: Real,
    /// Put the grains at a random permutation of the expanded tiling's sites (keeping each
    /// grain's shape and orientation), so that the compaction cannot close the tiling again.
    pub shuffle: bool,
    /// Initial pressure on the walls (N/m).
    pub pressure: Real,
    /// Material.
    pub material: MaterialSpec,
    /// Time step.
    pub dt: TimeStep,
    /// Integrator.
    pub integrator: Integrator,
    /// Tangential model.
    pub tangential: TangentialModel,
}

/// Index of the bottom wall of a [`PreparationBox`] world (then top, left, right).
pub const BOX_BOTTOM: usize = 0;
/// Index of the top wall.
pub const BOX_TOP: usize = 1;
/// Index of the left wall.
pub const BOX_LEFT: usize = 2;
/// Index of the right wall.
pub const BOX_RIGHT: usize = 3;

/// Build the preparation box described by `cfg`.
pub fn preparation_box(cfg: &PreparationBox) -> Result<World, SceneError> {
    check_preparation_box(cfg)?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let t = stretched_lattice(
        (cfg.nx, cfg.ny, cfg.ell, cfg.disorder),
        (cfg.lambda, cfg.axis, cfg.random_rotation),
        false,
        &mut rng,
    )?;
    use rand::Rng;
    let centre = Vec2::new(0.5 * t.width, 0.5 * t.height);
    let mut sb = SceneBuilder::new(cfg.material, cfg.dt);
    sb.integrator = cfg.integrator;
    sb.tangential = cfg.tangential;
    let mut shapes = Vec::with_capacity(t.cells.len());
    for (k, cell) in t.cells.iter().enumerate() {
        let (poly, c) = ConvexPolygon::from_world(cell).map_err(|source| SceneError::Shape {
            index: k,
            cause: source,
        })?;
        shapes.push((poly, c));
    }
    let mut sites: Vec<Vec2> = shapes.iter().map(|(_, c)| *c).collect();
    if cfg.shuffle {
        for k in (1..sites.len()).rev() {
            let j = rng.random_range(0..=k);
            sites.swap(k, j);
        }
    }
    // Turned grains have no preferred direction, so their sites are spread evenly: the short
    // spacing of the stretched lattice is widened by λ to match the long one, and the box
    // shrinks to the shape of an unstretched one (otherwise the compaction jams the short
    // direction first and leaves a strip a few grains high).
    let scale = if cfg.random_rotation {
        match cfg.axis {
            StretchAxis::H => Vec2::new(cfg.expansion, cfg.expansion * cfg.lambda),
            StretchAxis::V => Vec2::new(cfg.expansion * cfg.lambda, cfg.expansion),
        }
    } else {
        Vec2::new(cfg.expansion, cfg.expansion)
    };
    for (poly, c) in shapes.into_iter().zip(sites).map(|((p, _), c)| (p, c)) {
        let mut p = ParticleSpec::new(
            ParticleShape::Polygon(poly),
            centre + (c - centre).component_mul(&scale),
        );
        let direction = rng.random::<Real>() * std::f64::consts::TAU;
        let spin = (2.0 * rng.random::<Real>() - 1.0) * cfg.agitation / cfg.ell;
        p.velocity = Vec3::new(
            cfg.agitation * direction.cos(),
            cfg.agitation * direction.sin(),
            spin,
        );
        sb.particles.push(p);
    }
    // The walls stand one largest halo radius beyond the farthest vertex on each side. Dealt
    // to random sites, a grain may reach past the expanded tiling's edge, and a wall the
    // packing touches at the start ends the centripetal compaction before it has begun; the
    // clearance lets the field bring the grains together before the walls, which it pulls in
    // proportion, arrive.
    let mut reach = Vec2::zeros();
    let mut halo: Real = 0.0;
    for p in &sb.particles {
        if let ParticleShape::Polygon(poly) = &p.shape {
            halo = halo.max(poly.radius);
            for v in &poly.vertices {
                let d = p.position + v - centre;
                reach = reach.sup(&d.abs());
            }
        }
    }
    let half = reach + Vec2::new(halo, halo);
    sb.walls = preparation_walls(cfg, centre, half);
    sb.build()
}

/// The preparation box's parameters are in range.
fn check_preparation_box(cfg: &PreparationBox) -> Result<(), SceneError> {
    if !(cfg.expansion.is_finite() && cfg.expansion >= 1.0) {
        return Err(out_of_range("expansion", cfg.expansion, "expansion >= 1"));
    }
    if !(cfg.agitation.is_finite() && cfg.agitation >= 0.0) {
        return Err(out_of_range(
            "agitation",
            cfg.agitation,
            "agitation >= 0 m/s",
        ));
    }
    for (name, v) in [("wall_mass", cfg.wall_mass), ("pressure", cfg.pressure)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(out_of_range(name, v, "> 0"));
        }
    }
    Ok(())
}

/// The four stress-controlled walls of the preparation box (bottom, top, left, right, as
/// [`BOX_BOTTOM`] … [`BOX_RIGHT`] index them), `half` the box's half sizes about `centre`.
fn preparation_walls(cfg: &PreparationBox, centre: Vec2, half: Vec2) -> Vec<Wall> {
    let stress = |between: (usize, usize)| WallControl::Stress {
        pressure: cfg.pressure,
        mass: cfg.wall_mass,
        length: WallLength::Between(between.0, between.1),
    };
    vec![
        Wall::new(
            centre - Vec2::new(0.0, half.y),
            Vec2::new(0.0, 1.0),
            stress((BOX_LEFT, BOX_RIGHT)),
        ),
        Wall::new(
            centre + Vec2::new(0.0, half.y),
            Vec2::new(0.0, -1.0),
            stress((BOX_LEFT, BOX_RIGHT)),
        ),
        Wall::new(
            centre - Vec2::new(half.x, 0.0),
            Vec2::new(1.0, 0.0),
            stress((BOX_BOTTOM, BOX_TOP)),
        ),
        Wall::new(
            centre + Vec2::new(half.x, 0.0),
            Vec2::new(-1.0, 0.0),
            stress((BOX_BOTTOM, BOX_TOP)),
        ),
    ]
}

/// A fully periodic packing of `n × n` Voronoi polygons for benchmarks and neighbour-list tests:
/// the intact periodic tiling with every polygon scaled about its centroid by `scale` (1: dense),
/// displaced by up to `jitter` ℓ and turned by up to `jitter` rad at random, with random
/// velocities of order `speed`; Gear + `tangential`.
pub fn dense_polygon_packing(
    n: usize,
    scale: Real,
    jitter: Real,
    speed: Real,
    tangential: TangentialModel,
    seed: u64,
) -> Result<World, SceneError> {
    use rand::Rng;
    let ell = 0.01;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let t = tessellation::vectorizable_lattice(
        &LatticeParams {
            nx: n,
            ny: n,
            ell,
            a: ell,
            periodic_x: true,
            periodic_y: true,
        },
        &mut rng,
    )?;
    let mut sb = SceneBuilder::new(bench_material(0.5), TimeStep::FractionOfContactTime(0.02));
    sb.tangential = tangential;
    sb.periodic = Periodic {
        lx: Some(t.width),
        ly: Some(t.height),
    };
    for (k, cell) in t.cells.iter().enumerate() {
        let (mut poly, c) =
            ConvexPolygon::from_world(cell).map_err(|source| SceneError::Shape {
                index: k,
                cause: source,
            })?;
        if scale != 1.0 {
            let scaled: Vec<Vec2> = poly.vertices.iter().map(|v| v * scale).collect();
            poly = ConvexPolygon::from_world(&scaled)
                .map_err(|source| SceneError::Shape {
                    index: k,
                    cause: source,
                })?
                .0;
        }
        let shift = Vec2::new(rng.random::<Real>() - 0.5, rng.random::<Real>() - 0.5)
            * (2.0 * jitter * ell);
        let mut p = ParticleSpec::new(ParticleShape::Polygon(poly), c + shift);
        p.angle = (rng.random::<Real>() - 0.5) * 2.0 * jitter;
        p.velocity = Vec3::new(
            (rng.random::<Real>() - 0.5) * speed,
            (rng.random::<Real>() - 0.5) * speed,
            (rng.random::<Real>() - 0.5) * speed / ell,
        );
        sb.particles.push(p);
    }
    sb.build()
}

/// Largest packing that [`dense_disc_packing`] relaxes as a whole; larger ones are tiled.
pub const DISC_RELAX_MAX: usize = 1 << 17;

/// Largest tile of a tiled [`dense_disc_packing`].
pub const DISC_TILE_MAX: usize = 1 << 14;

/// A dense, fully periodic bidisperse disc packing (radii 1 : 1.4, equal numbers) of `n` discs at
/// area fraction `phi`, from random positions relaxed with strong background damping, then
/// renumbered in space (rows of cells two large diameters wide, each row in the opposite sense
/// of the previous one), started afresh (no contact history, as a packing read from a file) with
/// background damping off and velocities of order `speed`; Velocity Verlet + Cundall.
///
/// Up to [`DISC_RELAX_MAX`] discs the whole packing is relaxed (3000 steps). A larger one is
/// k × k copies of a relaxed packing of n/k² discs (the smallest k for which that is a whole even
/// number of at most [`DISC_TILE_MAX`]), renumbered in space over the whole cell, with fresh
/// velocities and its neighbour list built: relaxing 10⁶
/// discs from random positions takes tens of minutes, a tile of 10⁴ seconds. Each copy has the
/// same contacts, so the structure is periodic beyond the tile size. Without such a k the whole
/// packing is relaxed.
pub fn dense_disc_packing(
    n: usize,
    phi: Real,
    speed: Real,
    seed: u64,
) -> Result<World, SceneError> {
    if n > DISC_RELAX_MAX {
        let fits = |k: &usize| n % (k * k) == 0 && (n / (k * k)) % 2 == 0;
        if let Some(k) = (2..=n).find(|k| fits(k) && n / (k * k) <= DISC_TILE_MAX) {
            return tiled_disc_packing(n / (k * k), k, phi, speed, seed);
        }
    }
    use rand::Rng;
    if !(phi > 0.0 && phi < 1.0) {
        return Err(out_of_range("phi", phi, "0 < φ < 1"));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (r1, r2) = DISC_RADII;
    let area: Real = (0..n)
        .map(|k| if k % 2 == 0 { r1 * r1 } else { r2 * r2 })
        .sum::<Real>()
        * std::f64::consts::PI;
    let side = (area / phi).sqrt();
    let mut sb = disc_builder(Periodic {
        lx: Some(side),
        ly: Some(side),
    });
    sb.material.nu_b = 200.0;
    for k in 0..n {
        let r = if k % 2 == 0 { r1 } else { r2 };
        let pos = Vec2::new(rng.random::<Real>() * side, rng.random::<Real>() * side);
        let disc = Disc::new(r).map_err(|source| SceneError::Shape {
            index: k,
            cause: source,
        })?;
        sb.particles
            .push(ParticleSpec::new(ParticleShape::Disc(disc), pos));
    }
    let mut w = sb.build()?;
    w.run(3000);
    let periodic = Periodic {
        lx: Some(side),
        ly: Some(side),
    };
    let b = w.bodies();
    let wrapped: Vec<Vec2> = (0..n).map(|k| periodic.wrap(b.position(k))).collect();
    let mut sb = disc_builder(periodic);
    for (index, k) in spatial_order(&wrapped, side).into_iter().enumerate() {
        sb.particles
            .push(disc_at(index, b.radius(k), b.position(k), Vec3::zeros())?);
    }
    let mut w = sb.build()?;
    for k in 0..n {
        w.set_velocity(
            k,
            Vec3::new(
                (rng.random::<Real>() - 0.5) * speed,
                (rng.random::<Real>() - 0.5) * speed,
                (rng.random::<Real>() - 0.5) * speed / r1,
            ),
        );
    }
    Ok(w)
}

/// Indices of discs at `positions` (inside the periodic square of side `side`) in the order
/// of square cells two large diameters wide, row by row and each row in the opposite sense of
/// the previous one: discs near in space come near in memory and in the pair list (sorted by
/// index), so a step reads the bodies of nearby pairs from the same cache lines, and the threads
/// of a step, which take contiguous shares of the bodies and of the list, share few of them.
fn spatial_order(positions: &[Vec2], side: Real) -> Vec<usize> {
    let cell = 4.0 * DISC_RADII.1;
    let cells = (side / cell).floor().max(1.0) as u64;
    let of = |x: Real| ((x / cell).floor().max(0.0) as u64).min(cells - 1);
    let key = |p: Vec2| {
        let (cx, cy) = (of(p.x), of(p.y));
        cy * cells + if cy % 2 == 0 { cx } else { cells - 1 - cx }
    };
    let mut order: Vec<usize> = (0..positions.len()).collect();
    order.sort_by_key(|&q| (key(positions[q]), q));
    order
}

/// Radii (m) of the small and large discs of the benchmark packings.
const DISC_RADII: (Real, Real) = (0.005, 0.007);

/// The builder of the benchmark disc scenes: benchmark material, Δt = t_c/50, Velocity Verlet +
/// Cundall, no particles yet.
fn disc_builder(periodic: Periodic) -> SceneBuilder {
    let mut sb = SceneBuilder::new(bench_material(0.5), TimeStep::FractionOfContactTime(0.02));
    sb.integrator = Integrator::VelocityVerlet;
    sb.periodic = periodic;
    sb
}

/// A disc of radius `r` at `position` with velocity `velocity`.
fn disc_at(
    index: usize,
    r: Real,
    position: Vec2,
    velocity: Vec3,
) -> Result<ParticleSpec, SceneError> {
    let disc = Disc::new(r).map_err(|cause| SceneError::Shape { index, cause })?;
    let mut p = ParticleSpec::new(ParticleShape::Disc(disc), position);
    p.velocity = velocity;
    Ok(p)
}

/// [`dense_disc_packing`] of `k² · tile` discs as `k × k` copies of a relaxed packing of `tile`.
fn tiled_disc_packing(
    tile: usize,
    k: usize,
    phi: Real,
    speed: Real,
    seed: u64,
) -> Result<World, SceneError> {
    use rand::Rng;
    let t = dense_disc_packing(tile, phi, speed, seed)?;
    let side = t.periodic().lx.unwrap_or_default();
    let b = t.bodies();
    let mut sites = Vec::with_capacity(k * k * tile);
    for cy in 0..k {
        for cx in 0..k {
            let shift = Vec2::new(cx as Real, cy as Real) * side;
            for q in 0..tile {
                sites.push((b.radius(q), t.periodic().wrap(b.position(q)) + shift));
            }
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7469_6c65);
    let positions: Vec<Vec2> = sites.iter().map(|s| s.1).collect();
    let order = spatial_order(&positions, k as Real * side);
    let mut sb = disc_builder(Periodic {
        lx: Some(k as Real * side),
        ly: Some(k as Real * side),
    });
    sb.particles.reserve(sites.len());
    for (index, (r, pos)) in order.into_iter().map(|q| sites[q]).enumerate() {
        let v = Vec3::new(
            (rng.random::<Real>() - 0.5) * speed,
            (rng.random::<Real>() - 0.5) * speed,
            (rng.random::<Real>() - 0.5) * speed / DISC_RADII.0,
        );
        sb.particles.push(disc_at(index, r, pos, v)?);
    }
    let mut w = sb.build()?;
    w.refresh_neighbors();
    Ok(w)
}

/// Thickness of each driven layer of [`disc_shear`], in diameters of the large disc.
pub const DISC_SHEAR_LAYER: Real = 2.0;

/// A sheared disc cell: the packing of [`dense_disc_packing`] (`n` discs at `phi`, velocities of
/// order `speed`, `seed`) cut open along y, periodic in x only, its discs within
/// [`DISC_SHEAR_LAYER`] large diameters of the bottom and top edge made two rigid rough layers
/// (driven blocks, fixed height: constant volume) moving at ∓v. The shear rate `shear_rate` is
/// nominal over the free gouge between the layers: 2v = γ̇ H, H the cell height less both
/// layers. The same discs, material, Δt and skin as the static packing, so that the two compare.
pub fn disc_shear(
    n: usize,
    phi: Real,
    speed: Real,
    shear_rate: Real,
    seed: u64,
) -> Result<World, SceneError> {
    if !shear_rate.is_finite() {
        return Err(out_of_range("shear_rate", shear_rate, "finite"));
    }
    let p = dense_disc_packing(n, phi, speed, seed)?;
    let side = p.periodic().lx.unwrap_or_default();
    let layer = DISC_SHEAR_LAYER * 2.0 * DISC_RADII.1;
    let gouge = side - 2.0 * layer;
    if gouge <= 0.0 {
        return Err(out_of_range(
            "n",
            n as Real,
            "enough discs for a gouge between the two layers",
        ));
    }
    let v = 0.5 * shear_rate * gouge;
    let mut sb = disc_builder(Periodic {
        lx: Some(side),
        ly: None,
    });
    let (mut bottom, mut top) = (Vec::new(), Vec::new());
    let b = p.bodies();
    for k in 0..b.len() {
        let pos = p.periodic().wrap(b.position(k));
        let vel = if pos.y < layer {
            bottom.push(k as u32);
            Vec3::new(-v, 0.0, 0.0)
        } else if pos.y >= side - layer {
            top.push(k as u32);
            Vec3::new(v, 0.0, 0.0)
        } else {
            let u = b.velocity(k);
            Vec3::new(u.x, u.y, b.angular_velocity(k))
        };
        sb.particles.push(disc_at(k, b.radius(k), pos, vel)?);
    }
    sb.blocks.push((bottom, -v, BlockVertical::Fixed));
    sb.blocks.push((top, v, BlockVertical::Fixed));
    sb.build()
}

/// Material of the benchmark packings with friction coefficient `mu`: k_n = 10⁵ N/m,
/// k_t/k_n = 1/3, ε_n = ε_t = 0.8, ρ = 1000 kg/m³, rods 1 cm thick, no background damping. Public
/// so that tests and benchmarks build their own scenes of the same grains.
pub fn bench_material(mu: Real) -> MaterialSpec {
    MaterialSpec {
        kn: 1.0e5,
        kt_over_kn: 1.0 / 3.0,
        mu,
        damping: DampingSpec::Restitution {
            eps_n: 0.8,
            eps_t: 0.8,
        },
        nu_b: 0.0,
        density: 1000.0,
        thickness: 0.01,
    }
}
