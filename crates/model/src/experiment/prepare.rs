//! `kind = "prepare"`: the sample preparation every test of thesis Chapters 3 and 4 starts from
//! (Sec. 2.4.2), and the preparation step of the tests themselves.
//!
//! The grains of an nx × ny vectorizable random lattice, stretched to λ along x (H) or y (V),
//! optionally turned at random (HR, VR), are dealt to random sites of the tiling expanded about
//! its centre (so that the compaction cannot close the tiling again), inside four frictionless
//! stress-controlled walls, then:
//! 0. *gravity*: a centripetal field pulls every particle, and every wall, towards the centre
//!    of mass, until every wall has touched the packing and the grains have met: the kinetic
//!    energy has fallen to a tenth of its peak. The field grows with the distance from the
//!    centre (f = −m ω² r), so that everything arrives at once and the box keeps its shape (a
//!    field of constant magnitude flattens an elongated box into a strip a few grains high);
//!    ω is set so that the field's hydrostatic pressure at the centre is p₀/10. The walls start
//!    one halo radius clear of every grain, and nothing damps the fall (a background damping
//!    of 0.01/t_c would hold the grains to a crawl while the undamped walls overtook them): the
//!    construction damping starts once every wall has touched;
//! 1. *compression*: the field is switched off and the walls push with p₀, until their mean
//!    stress first reaches p₀ within 1 %;
//! 2. *relaxation*: until the kinetic energy is below `relax_energy` · N (p₀ ℓ)²/k_n (that
//!    many times the elastic energy of a contact carrying p₀ ℓ, per particle) and every wall
//!    holds p₀ within 1 %.
//!
//! Dense samples are built with μ = 0, loose ones with friction and the contact damping ×3
//! (the thesis's ×100 is not stable with an explicit integrator, see `loose_damping`); a weak
//! background damping (0.01/t_c) acts while building, so that caged grains come to rest. All
//! three are restored to the test's values when the preparation ends.
//!
//! A test that starts from a preparation (`[scene.prepare]` of `biaxial` and `shear_cell`)
//! runs the same protocol, step for step, when it builds its world, and keeps the prepared
//! sample in the preparation store beside the run folders, keyed by everything the
//! preparation depends on: the next test with the same preparation (another strain rate, a
//! stress- and a strain-controlled test, another shear rate) starts from the stored sample
//! instead of preparing it again. The stored sample is the world
//! a `prepare` run of the same keys ends with, bitwise.

use super::lattice::{self, SizeLimits};
use super::packing::measure;
use super::{BuildContext, BuildError, Common, Experiment, KeyError, Protocol};
use crate::quantity::{Quantity, Sample};
use crate::state_encoding::{decode_part, encode_part, StateError};
use polydem_engine::boundary::wall::separation;
use polydem_engine::boundary::{BodyLoad, LoadKind, WallControl, WallLength};
use polydem_engine::math::Vec2;
use polydem_engine::measure::{kinetic_energy, Monitor};
use polydem_engine::scene::{
    preparation_box, PreparationBox, BOX_BOTTOM, BOX_LEFT, BOX_RIGHT, BOX_TOP,
};
use polydem_engine::tessellation::StretchAxis;
use polydem_engine::World;
use serde::{Deserialize, Serialize};

/// Largest preparation a job may ask for.
const MAX_PARTICLES: usize = 1_000_000;

/// How the sample is made dense or loose (Sec. 2.4.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Density {
    /// μ = 0 during construction.
    #[default]
    Dense,
    /// Friction on and contact damping ×`loose_damping` (default 3) during construction.
    Loose,
}

/// `[scene]` of a `prepare` run, and `[scene.prepare]` of the tests that start from one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrepareConfig {
    /// Lattice cells along x.
    pub nx: usize,
    /// Lattice cells along y.
    pub ny: usize,
    /// Voronoi cell size ℓ (m).
    #[serde(default = "lattice::default_cell")]
    pub cell: f64,
    /// Disorder a/ℓ ∈ [0, 1] of the lattice.
    #[serde(default = "lattice::one")]
    pub disorder: f64,
    /// Aspect ratio λ ≥ 1.
    #[serde(default = "lattice::one")]
    pub lambda: f64,
    /// Stretch axis, "H" or "V".
    #[serde(default = "lattice::default_axis")]
    pub axis: StretchAxis,
    /// Random rotation of each polygon before the compression (HR/VR samples).
    #[serde(default)]
    pub random_rotation: bool,
    /// Seed of the tessellation.
    #[serde(default = "lattice::one_u64")]
    pub seed: u64,
    /// Isotropic confining pressure p₀ (N/m).
    pub pressure: f64,
    /// "dense" (μ = 0 while building) or "loose" (damping ×`loose_damping`).
    #[serde(default)]
    pub protocol: Density,
    /// Factor of the contact damping while a loose sample is built (with friction on). The
    /// thesis uses 100; an explicit integrator does not hold that in a compressed packing at
    /// any practical Δt (see `Integrator::dense_damping_limit`; measured on a 10 × 10 sample at
    /// p₀ = 64 kN/m, k_n = 1.6·10⁸ N/m, ε_n = 0.8, Gear: stable at ν Δt = 0.013, E_k unbounded
    /// at 0.045, blown up at 0.067), so the default is 3, which with friction during the
    /// construction already gives e ≈ 0.33 against 0.18 for the dense protocol (10 × 10, p₀ =
    /// 64 kN/m).
    #[serde(default = "default_loose_damping")]
    pub loose_damping: f64,
    /// Factor by which the centroids are moved apart before the compaction; default 2. Turned
    /// grains (HR/VR) are spread evenly: their lattice's short spacing is widened by a further λ.
    pub expansion: Option<f64>,
    /// Place the grains at a random permutation of the expanded lattice's sites (default
    /// true): the thesis does not say what keeps its compacted tiling from closing again; with
    /// every grain on its own site it does (e ≈ 0), so the grains are dealt out at random.
    #[serde(default = "lattice::yes")]
    pub shuffle: bool,
    /// Mass of each wall (kg); default √N ⟨m⟩.
    pub wall_mass: Option<f64>,
    /// Speed of random initial velocities (m/s) that jumble the expanded tiling further;
    /// default 0 (the centripetal field alone randomises the packing).
    pub agitation: Option<f64>,
    /// Background damping ν_b (1/s) while the sample is built, from the moment every wall has
    /// touched the packing, so that grains caged while moving (rattlers, which keep their
    /// energy forever in a frictionless packing) come to rest; default 0.01/t_c. The test's
    /// own ν_b is restored at the end.
    pub construction_damping: Option<f64>,
    /// Relaxation criterion: E_k < relax_energy · N (p₀ ℓ)²/k_n.
    #[serde(default = "default_relax")]
    pub relax_energy: f64,
    /// Steps after which a preparation that has not relaxed is an error (when a test prepares
    /// its own sample; a `prepare` run ends at its step budget instead).
    #[serde(default = "default_max_steps")]
    pub max_steps: u64,
}

fn default_loose_damping() -> f64 {
    3.0
}
fn default_relax() -> f64 {
    1.0e-3
}
fn default_max_steps() -> u64 {
    5_000_000
}

/// Steps between the health checks of a preparation built in memory: a check costs about one
/// step's contact geometry, so this keeps it below 0.1 % of the work.
pub const HEALTH_CHECK_EVERY: u64 = 2000;

/// Contact time t_c of two mean particles of a world (Eq. 2.15).
pub fn contact_time(w: &World) -> f64 {
    polydem_engine::scene::timestep_info(w).contact_time
}

/// Default speed of the initial random velocities (m/s).
const DEFAULT_AGITATION: f64 = 0.0;
/// Default expansion of the tiling.
const DEFAULT_EXPANSION: f64 = 2.0;
/// Default construction damping, in units of 1/t_c.
const CONSTRUCTION_DAMPING: f64 = 0.01;
/// Steps between relaxation checks.
const CHECK_EVERY: u64 = 50;
/// Phase 0 ends once the kinetic energy has fallen to this fraction of its peak: the grains
/// have met and jammed.
const COLLAPSED: f64 = 0.1;
/// Gravity-phase wall pressure as a fraction of p₀.
const GRAVITY_PRESSURE: f64 = 0.1;
/// Tolerance on the wall stresses.
const STRESS_TOLERANCE: f64 = 0.01;

impl PrepareConfig {
    /// Check the keys (relative to where the preparation sits in `[scene]`).
    pub fn check_keys(&self) -> Result<(), KeyError> {
        lattice::check(
            (self.nx, self.ny),
            (self.cell, self.disorder, self.lambda),
            SizeLimits {
                max_particles: MAX_PARTICLES,
                min_nx: (2, "nx >= 2"),
                min_ny: (2, "ny >= 2"),
            },
        )?;
        let expansion = self.expansion.unwrap_or(DEFAULT_EXPANSION);
        let ranges: [(&'static str, f64, bool, &str); 4] = [
            (
                "pressure",
                self.pressure,
                self.pressure > 0.0,
                "pressure > 0 N/m (the thesis uses 16e3 to 320e3)",
            ),
            (
                "loose_damping",
                self.loose_damping,
                self.loose_damping >= 1.0,
                "loose_damping >= 1",
            ),
            (
                "expansion",
                expansion,
                (1.0..=10.0).contains(&expansion),
                "1 <= expansion <= 10",
            ),
            (
                "relax_energy",
                self.relax_energy,
                self.relax_energy > 0.0,
                "relax_energy > 0",
            ),
        ];
        for (key, value, ok, allowed) in ranges {
            if !(ok && value.is_finite()) {
                return Err(KeyError::range(key, value, allowed));
            }
        }
        if let Some(a) = self.agitation.filter(|a| !(a.is_finite() && *a >= 0.0)) {
            return Err(KeyError::range("agitation", a, "agitation >= 0 m/s"));
        }
        if let Some(d) = self
            .construction_damping
            .filter(|d| !(d.is_finite() && *d >= 0.0))
        {
            return Err(KeyError::range(
                "construction_damping",
                d,
                "construction_damping >= 0 1/s",
            ));
        }
        if let Some(m) = self.wall_mass {
            if !(m.is_finite() && m > 0.0) {
                return Err(KeyError::range("wall_mass", m, "wall_mass > 0 kg"));
            }
        }
        Ok(())
    }

    /// The engine's box for this preparation.
    pub fn engine_box(&self, common: &Common) -> PreparationBox {
        let n = (self.nx * self.ny) as f64;
        let mean_mass = common.material.density * common.material.thickness * self.cell * self.cell;
        let expansion = self.expansion.unwrap_or(DEFAULT_EXPANSION);
        PreparationBox {
            nx: self.nx,
            ny: self.ny,
            ell: self.cell,
            disorder: self.disorder,
            lambda: self.lambda,
            axis: self.axis,
            random_rotation: self.random_rotation,
            seed: self.seed,
            expansion,
            wall_mass: self.wall_mass.unwrap_or(n.sqrt() * mean_mass),
            agitation: self.agitation.unwrap_or(DEFAULT_AGITATION),
            shuffle: self.shuffle,
            pressure: GRAVITY_PRESSURE * self.pressure,
            material: common.material,
            dt: common.dt,
            integrator: common.integrator,
            tangential: common.tangential,
        }
    }

    /// The box, refused when the loose protocol's damping is more than the integrator holds.
    pub fn build_box(&self, common: &Common) -> Result<World, BuildError> {
        let mut w = preparation_box(&self.engine_box(common))?;
        w.set_normal_model(common.normal);
        if self.protocol == Density::Loose {
            let m = w.material();
            let nu = m.nu_n.max(m.nu_t) * self.loose_damping;
            let nu_dt = nu * w.dt();
            let max_nu_dt = w.integrator().dense_damping_limit();
            if nu_dt > max_nu_dt {
                let tc = contact_time(&w);
                return Err(BuildError::Unstable(format!(
                    "the loose preparation multiplies the contact damping by loose_damping = {}: ν Δt = {:.3} exceeds {max_nu_dt:.4}, above which the explicit integrator was measured to gain energy or blow up in a compressed packing; use numerics.dt_over_tc <= {:.2e} (Δt = {:.3e} s) or a smaller scene.prepare.loose_damping",
                    self.loose_damping,
                    nu_dt,
                    max_nu_dt / (nu * tc),
                    max_nu_dt / nu,
                )));
            }
        }
        Ok(w)
    }

    /// Prepare the sample in memory: the box, then the protocol step by step until it has
    /// relaxed (the same steps a `prepare` run takes), health-checked every
    /// [`HEALTH_CHECK_EVERY`] steps and at the end as a run's states are.
    pub fn run(&self, common: &Common) -> Result<World, BuildError> {
        let mut w = self.build_box(common)?;
        let mut p = Preparation::new(self.clone());
        let mut health = Monitor::new(common.health);
        while !p.finished(&w) {
            if w.step_count() % HEALTH_CHECK_EVERY == 0 || health.step_check_due(w.step_count()) {
                health.check(&w)?;
            }
            if w.step_count() >= self.max_steps {
                return Err(BuildError::NotRelaxed {
                    steps: self.max_steps,
                    phase: p.state.phase,
                });
            }
            p.before_step(&mut w);
            w.step();
            p.after_step(&w);
        }
        health.check(&w)?;
        Ok(w)
    }

    /// The prepared sample: from the store of prepared samples when it holds one for these
    /// keys, otherwise prepared now and kept there.
    pub fn prepared(&self, common: &Common, ctx: &BuildContext) -> Result<World, BuildError> {
        let Some(samples) = &ctx.samples else {
            return self.run(common);
        };
        let key = self.key(common);
        samples.get_or_make(&key, &self.keys_text(common), &mut || {
            tracing::info!(
                "preparing the sample ({} × {} grains, p₀ = {} N/m, {:?}) as prepared sample {key}",
                self.nx,
                self.ny,
                self.pressure,
                self.protocol,
            );
            let world = self.run(common)?;
            tracing::info!(steps = world.step_count(), "sample prepared");
            Ok(world)
        })
    }

    /// The keys a prepared sample was made with, as pretty JSON kept beside it.
    fn keys_text(&self, common: &Common) -> String {
        serde_json::to_string_pretty(&(self, common_key(common))).unwrap_or_default()
    }

    /// The preparation store's key: a hash of the preparation keys and of everything of the
    /// material and numerics the preparation reads.
    pub fn key(&self, common: &Common) -> String {
        let text = serde_json::to_string(&(self, common_key(common))).unwrap_or_default();
        format!("{:016x}", polydem_engine::snapshot::fnv1a(text.as_bytes()))
    }
}

/// Revision of the protocol itself, part of the store's key: a stored sample made by an
/// earlier protocol (revision 1: walls that could start touching the grains, and the field's
/// phase ended when they did, before the grains had met) is not taken for one of this.
const PROTOCOL_REVISION: u32 = 2;

fn common_key(common: &Common) -> serde_json::Value {
    let mut key = serde_json::json!({
        "material": common.material,
        "dt": common.dt,
        "integrator": common.integrator,
        "tangential": common.tangential,
        "protocol_revision": PROTOCOL_REVISION,
    });
    // Only when it is not the thesis's, so that the keys of samples prepared before the
    // choice existed still find them.
    if common.normal != polydem_engine::contact::NormalModel::Thesis {
        key["normal"] = serde_json::json!(common.normal);
    }
    key
}

/// `prepare.`-prefixed key names for errors of the nested preparation.
pub fn nested_key(key: &'static str) -> &'static str {
    match key {
        "nx" => "prepare.nx",
        "ny" => "prepare.ny",
        "cell" => "prepare.cell",
        "disorder" => "prepare.disorder",
        "lambda" => "prepare.lambda",
        "pressure" => "prepare.pressure",
        "loose_damping" => "prepare.loose_damping",
        "expansion" => "prepare.expansion",
        "relax_energy" => "prepare.relax_energy",
        "wall_mass" => "prepare.wall_mass",
        "agitation" => "prepare.agitation",
        "construction_damping" => "prepare.construction_damping",
        other => other,
    }
}

impl Experiment for PrepareConfig {
    fn check(&self) -> Result<(), KeyError> {
        self.check_keys()
    }

    fn particles(&self) -> usize {
        self.nx.saturating_mul(self.ny)
    }

    fn mean_particle_area(&self) -> f64 {
        self.cell * self.cell
    }

    fn strain_rate(&self) -> Option<f64> {
        None
    }

    fn build(&self, common: &Common, _ctx: &BuildContext) -> Result<World, BuildError> {
        self.build_box(common)
    }

    fn width_ratio(&self, common: &Common) -> Result<f64, BuildError> {
        let patch = PreparationBox {
            nx: self.nx.min(super::FACE_PATCH),
            ny: self.ny.min(super::FACE_PATCH),
            ..self.engine_box(common)
        };
        Ok(polydem_engine::scene::width_ratio(
            preparation_box(&patch)?.bodies(),
        ))
    }

    /// A finished preparation becomes the prepared sample of every test with the same keys
    /// (unless the store holds it already: it is the same world, bitwise).
    fn finish(&self, world: &World, common: &Common, ctx: &BuildContext) -> Result<(), BuildError> {
        match &ctx.samples {
            Some(samples) => samples.offer(&self.key(common), &self.keys_text(common), world),
            None => Ok(()),
        }
    }

    fn protocol(&self) -> Box<dyn Protocol> {
        Box::new(Preparation::new(self.clone()))
    }

    fn columns(&self) -> &'static [Quantity] {
        COLUMNS
    }

    fn accuracy_observables(&self) -> &'static [Quantity] {
        &[
            Quantity::MeanStress,
            Quantity::DeviatoricStress,
            Quantity::VoidRatio,
            Quantity::Coordination,
            Quantity::KineticEnergy,
        ]
    }

    fn progress(&self, step: u64, dt: f64) -> String {
        format!("t = {:.3e} s", step as f64 * dt)
    }
}

const COLUMNS: &[Quantity] = crate::packing_columns!(Time, Phase);

/// The contact parameters the construction changes, as the test uses them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct TestMaterial {
    mu: f64,
    nu_n: f64,
    nu_t: f64,
    nu_b: f64,
}

/// The preparation's state: its phase and the material to restore.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
struct PrepState {
    /// 0 gravity, 1 compression, 2 relaxation, 3 done.
    phase: u8,
    /// Walls that have touched the packing (bit k for wall k).
    touched: u8,
    /// The centripetal field of phase 0: centre (x, y) and ω² (1/s²).
    field: Option<(f64, f64, f64)>,
    /// The largest kinetic energy of phase 0 so far (J).
    peak_kinetic: f64,
    /// The test's material, saved when the construction material was set (`None` before).
    test_material: Option<TestMaterial>,
}

/// The preparation protocol (Sec. 2.4.2).
#[derive(Debug, Clone)]
pub struct Preparation {
    cfg: PrepareConfig,
    state: PrepState,
}

/// The four walls' stresses (N/m): bottom, top, left, right, each its load over the
/// separation of the other pair.
pub fn wall_stresses(w: &World) -> [f64; 4] {
    let walls = w.walls();
    let width = separation(&walls[BOX_LEFT], &walls[BOX_RIGHT]);
    let height = separation(&walls[BOX_BOTTOM], &walls[BOX_TOP]);
    [
        walls[BOX_BOTTOM].load() / width,
        walls[BOX_TOP].load() / width,
        walls[BOX_LEFT].load() / height,
        walls[BOX_RIGHT].load() / height,
    ]
}

/// The box's area between the walls (m²).
pub fn box_volume(w: &World) -> f64 {
    let walls = w.walls();
    separation(&walls[BOX_LEFT], &walls[BOX_RIGHT])
        * separation(&walls[BOX_BOTTOM], &walls[BOX_TOP])
}

/// Boundary stresses σ₁ (vertical, the thesis's axial direction) and σ₂ (lateral) of a box,
/// and the invariants the thesis plots from them: p′, q, sin φ (Sec. 3.1).
pub fn set_boundary_stresses(w: &World, row: &mut Sample) {
    let s = wall_stresses(w);
    let s1 = 0.5 * (s[0] + s[1]);
    let s2 = 0.5 * (s[2] + s[3]);
    let sum = s1 + s2;
    row.set(Quantity::Sigma1, s1)
        .set(Quantity::Sigma2, s2)
        .set(Quantity::MeanStress, 0.5 * sum)
        .set(Quantity::DeviatoricStress, s1 - s2)
        .set(
            Quantity::SinPhi,
            if sum == 0.0 { 0.0 } else { (s1 - s2) / sum },
        );
}

impl Preparation {
    fn new(cfg: PrepareConfig) -> Self {
        Self {
            cfg,
            state: PrepState::default(),
        }
    }

    /// Set the construction material and the centripetal field (phase 0).
    fn start(&mut self, w: &mut World) {
        let m = *w.material();
        self.state.test_material = Some(TestMaterial {
            mu: m.mu,
            nu_n: m.nu_n,
            nu_t: m.nu_t,
            nu_b: m.nu_b,
        });
        let mm = w.material_mut();
        match self.cfg.protocol {
            Density::Dense => mm.mu = 0.0,
            Density::Loose => {
                mm.nu_n *= self.cfg.loose_damping;
                mm.nu_t *= self.cfg.loose_damping;
            }
        }
        mm.nu_b = 0.0;
        let b = w.bodies();
        let total: f64 = (0..b.len()).map(|k| b.mass(k)).sum();
        let centre = (0..b.len()).fold(Vec2::zeros(), |c, k| c + b.position(k) * b.mass(k)) / total;
        // The harmonic field f = −m ω² (r − c): grains and walls (pulled with M ω² d, d their
        // distance from the centre) all reach the centre at t = π/2ω, so the box shrinks
        // keeping its shape. ω is set so that the field's hydrostatic pressure at the centre,
        // ρ ω² R²/2 over the half-size R, is the walls' p₀/10.
        let walls = w.walls();
        let half = 0.5
            * separation(&walls[BOX_LEFT], &walls[BOX_RIGHT])
                .max(separation(&walls[BOX_BOTTOM], &walls[BOX_TOP]));
        let rho_2d = total / (0..b.len()).map(|k| b.area(k)).sum::<f64>();
        let omega2 = 2.0 * GRAVITY_PRESSURE * self.cfg.pressure / (rho_2d * half * half);
        let loads = (0..b.len())
            .map(|k| BodyLoad {
                body: k as u32,
                kind: LoadKind::Harmonic {
                    center: centre,
                    stiffness: b.mass(k) * omega2,
                },
            })
            .collect();
        w.set_loads(loads);
        self.state.field = Some((centre.x, centre.y, omega2));
        self.pull_walls(w);
    }

    /// Phase 0: every wall pulled towards the centre with its weight in the field, M ω² d.
    fn pull_walls(&self, w: &mut World) {
        let Some((cx, cy, omega2)) = self.state.field else {
            return;
        };
        for k in 0..4 {
            let wall = &w.walls()[k];
            if let WallControl::Stress { mass, .. } = wall.control() {
                let d = (Vec2::new(cx, cy).dot(&wall.normal()) - wall.offset()).max(0.0);
                w.set_wall_control(
                    k,
                    WallControl::Stress {
                        pressure: mass * omega2 * d,
                        mass,
                        length: WallLength::Fixed(1.0),
                    },
                );
            }
        }
    }

    /// Every wall pushed with `pressure` acting on the other pair's separation.
    fn set_wall_pressure(w: &mut World, pressure: f64) {
        let other = [
            (BOX_LEFT, BOX_RIGHT),
            (BOX_LEFT, BOX_RIGHT),
            (BOX_BOTTOM, BOX_TOP),
            (BOX_BOTTOM, BOX_TOP),
        ];
        for (k, (a, b)) in other.into_iter().enumerate() {
            if let WallControl::Stress { mass, .. } = w.walls()[k].control() {
                w.set_wall_control(
                    k,
                    WallControl::Stress {
                        pressure,
                        mass,
                        length: WallLength::Between(a, b),
                    },
                );
            }
        }
    }

    /// The background damping of the compression and relaxation (1/s).
    fn construction_damping(&self, w: &World) -> f64 {
        self.cfg
            .construction_damping
            .unwrap_or_else(|| CONSTRUCTION_DAMPING / contact_time(w))
    }

    fn relaxed(&self, w: &World) -> bool {
        let p0 = self.cfg.pressure;
        let held = wall_stresses(w)
            .iter()
            .all(|s| (s - p0).abs() <= STRESS_TOLERANCE * p0);
        let n = w.bodies().len() as f64;
        let scale = n * (p0 * self.cfg.cell).powi(2) / w.material().kn;
        held && kinetic_energy(w).total() < self.cfg.relax_energy * scale
    }
}

impl Protocol for Preparation {
    /// Phase changes are decided here, on the state the previous step left, and made before
    /// the next step; the step that follows the end of the relaxation is the first with the
    /// test's material.
    fn before_step(&mut self, w: &mut World) {
        if self.state.test_material.is_none() {
            self.start(w);
        }
        let p0 = self.cfg.pressure;
        for (k, wall) in w.walls().iter().enumerate() {
            if wall.load() > 0.0 {
                self.state.touched |= 1 << k;
            }
        }
        let mut collapsed = false;
        if self.state.phase == 0 {
            self.pull_walls(w);
            let e = kinetic_energy(w).total();
            self.state.peak_kinetic = self.state.peak_kinetic.max(e);
            collapsed = e <= COLLAPSED * self.state.peak_kinetic;
            if self.state.touched == 0b1111 {
                w.material_mut().nu_b = self.construction_damping(w);
            }
        }
        match self.state.phase {
            0 if self.state.touched == 0b1111 && collapsed => {
                w.set_loads(Vec::new());
                Self::set_wall_pressure(w, p0);
                self.state.phase = 1;
            }
            1 => {
                let s = wall_stresses(w);
                if s.iter().sum::<f64>() / 4.0 >= (1.0 - STRESS_TOLERANCE) * p0 {
                    self.state.phase = 2;
                }
            }
            2 if w.step_count() % CHECK_EVERY == 0 && self.relaxed(w) => {
                if let Some(m) = self.state.test_material {
                    let mm = w.material_mut();
                    mm.mu = m.mu;
                    mm.nu_n = m.nu_n;
                    mm.nu_t = m.nu_t;
                    mm.nu_b = m.nu_b;
                }
                self.state.phase = 3;
            }
            _ => {}
        }
    }

    fn finished(&self, _w: &World) -> bool {
        self.state.phase >= 3
    }

    fn sample(&self, w: &World) -> Sample {
        let mut row = Sample::at(w.step_count());
        row.set(Quantity::Time, w.time())
            .set(Quantity::Phase, f64::from(self.state.phase));
        measure(w, box_volume(w), &[], &mut row);
        set_boundary_stresses(w, &mut row);
        row
    }

    fn save(&self) -> Result<Vec<u8>, StateError> {
        encode_part(&self.state)
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError> {
        self.state = decode_part(bytes)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use polydem_engine::contact::DampingSpec;
    use polydem_engine::measure::health::max_overlap;
    use polydem_engine::scene::{MaterialSpec, TimeStep};

    /// A dense 24 × 8 sample of λ = 4 needles standing across the shear, with grains 100×
    /// softer than the thesis's (k_n/p₀ = 100), at Δt = t_c/50: the small shear cell's hardest
    /// preparation.
    fn soft_needles() -> (PrepareConfig, Common) {
        let cfg: PrepareConfig = toml::from_str(
            "nx = 24\nny = 8\npressure = 16.0e3\nprotocol = \"dense\"\nlambda = 4.0\naxis = \"V\"\nseed = 1",
        )
        .expect("config");
        let common = Common {
            material: MaterialSpec {
                kn: 1.6e6,
                kt_over_kn: 0.33,
                mu: 0.5,
                damping: DampingSpec::Restitution {
                    eps_n: 0.8,
                    eps_t: 0.88,
                },
                nu_b: 12.0,
                density: 1000.0,
                thickness: 0.01,
            },
            dt: TimeStep::FractionOfContactTime(0.02),
            integrator: polydem_engine::Integrator::Gear5,
            tangential: polydem_engine::TangentialModel::Cundall,
            normal: Default::default(),
            health: Default::default(),
        };
        (cfg, common)
    }

    /// The walls start clear of every grain; the field brings the grains together before the
    /// walls push (the void ratio when they start is a small part of the expanded box's), so
    /// the walls' p₀ compresses a packing instead of striking scattered grains; and no pair
    /// ever sinks into another by more than a fifth of the smaller grain (the protocol whose
    /// walls touched a needle at the start and then struck the scattered grains with p₀ drove
    /// overlaps to 0.6 here).
    #[test]
    fn soft_needles_are_gathered_by_the_field_before_the_walls_compress_them() {
        let (cfg, common) = soft_needles();
        let mut w = cfg.build_box(&common).expect("box");
        assert!(
            max_overlap(&w).is_none_or(|o| o.fraction == 0.0),
            "a grain starts inside a wall or another grain: {:?}",
            max_overlap(&w)
        );
        let e0 = cfg.protocol().sample(&w).get(Quantity::VoidRatio);
        let mut p = Preparation::new(cfg.clone());
        let (mut deepest, mut e_walls) = (0.0_f64, None);
        while !p.finished(&w) {
            assert!(w.step_count() < 200_000, "not relaxed");
            p.before_step(&mut w);
            if p.state.phase == 1 && e_walls.is_none() {
                e_walls = p.sample(&w).get(Quantity::VoidRatio);
            }
            w.step();
            p.after_step(&w);
            if w.step_count() % 100 == 0 {
                deepest = deepest.max(max_overlap(&w).map_or(0.0, |o| o.fraction));
            }
        }
        let (e0, e_walls) = (e0.expect("e"), e_walls.expect("phase 1 reached"));
        let e_end = p.sample(&w).get(Quantity::VoidRatio).expect("e");
        assert!(e0 > 3.0, "expanded box e = {e0}");
        assert!(
            e_walls < 0.15 * e0,
            "the walls start pushing at e = {e_walls}, of an expanded e = {e0}"
        );
        assert!(e_end < e_walls, "e {e_walls} → {e_end}");
        assert!(deepest < 0.2, "deepest overlap {deepest}");
    }
}
