//! The typed schema of a job file: every key, its unit and its default. Unknown keys are
//! rejected (`deny_unknown_fields`); `[scene]` is the experiment registry's
//! [`SceneSpec`], each kind owning its keys.

use polydem_engine::contact::material::contact_time;
use polydem_engine::contact::{DampingSpec, Material, MaterialError, NormalModel, TangentialModel};
use polydem_engine::integrate::Integrator;
use polydem_engine::measure::Limits;
use polydem_engine::scene::{MaterialSpec, TimeStep};
use polydem_model::experiment::{Common, SceneSpec};
use serde::{Deserialize, Serialize};

/// One run's complete parameters: a job file with its sweep applied. This is what the `params`
/// column of `runs` holds, and what a worker rebuilds the scene from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// `[job]`: bookkeeping.
    #[serde(default)]
    pub job: JobSection,
    /// `[scene]`: the experiment and its own keys.
    pub scene: SceneSpec,
    /// `[material]`: contact and rod parameters.
    pub material: MaterialSection,
    /// `[numerics]`: integrator, spring model, time step.
    #[serde(default)]
    pub numerics: NumericsSection,
    /// `[run]`: duration and output intervals.
    pub run: RunSection,
    /// `[avalanches]`: the avalanche detector, when the job asks for it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub avalanches: Option<polydem_model::observer::avalanches::AvalancheConfig>,
}

/// `[job]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobSection {
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Worker starts per run and session before a crashing run is marked failed.
    #[serde(default = "default_attempts")]
    pub max_attempts: u32,
}

impl Default for JobSection {
    fn default() -> Self {
        Self {
            description: String::new(),
            max_attempts: default_attempts(),
        }
    }
}

fn default_attempts() -> u32 {
    3
}

/// `[material]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSection {
    /// Normal stiffness k_n (N/m).
    pub kn: f64,
    /// k_t/k_n.
    pub kt_over_kn: f64,
    /// Friction coefficient μ.
    pub mu: f64,
    /// Normal restitution ε_n (0, 1]; with `eps_t` or `nu_t_over_nu_n`. Exclusive with `nu_n`.
    pub eps_n: Option<f64>,
    /// Tangential restitution ε_t (0, 1].
    pub eps_t: Option<f64>,
    /// ν_t/ν_n (the thesis takes k_t/k_n).
    pub nu_t_over_nu_n: Option<f64>,
    /// Normal viscosity ν_n (1/s); with `nu_t`.
    pub nu_n: Option<f64>,
    /// Tangential viscosity ν_t (1/s).
    pub nu_t: Option<f64>,
    /// Density ρ (kg/m³).
    pub density: f64,
    /// Rod thickness t (m).
    pub thickness: f64,
    /// Background damping ν_b (1/s).
    #[serde(default)]
    pub background_damping: f64,
}

/// `[numerics]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NumericsSection {
    /// "gear5" or "velocity_verlet".
    #[serde(default = "default_integrator")]
    pub integrator: Integrator,
    /// "cundall" or "geometric".
    #[serde(default = "default_tangential")]
    pub tangential: TangentialModel,
    /// "thesis" or "potential": the elastic normal force of polygon pairs.
    #[serde(default, skip_serializing_if = "is_thesis")]
    pub normal_model: NormalModel,
    /// Δt (s). Exclusive with `dt_over_tc`.
    pub dt: Option<f64>,
    /// Δt as a fraction of the contact time t_c of two mean particles.
    pub dt_over_tc: Option<f64>,
    /// Largest overlap, as a fraction of the smaller particle's area, before the run is
    /// stopped as blown up (default [`Limits::DEFAULT_MAX_OVERLAP_FRACTION`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_overlap_fraction: Option<f64>,
    /// Largest relative growth of the energy of an undriven scene before the run is stopped as
    /// blown up (default [`Limits::DEFAULT_MAX_ENERGY_GROWTH`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_energy_growth: Option<f64>,
    /// Steps between two Δt checks, 0 for none (default [`Limits::DEFAULT_STEP_CHECK_EVERY`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_check_every: Option<u64>,
    /// Steps a Δt check's window spans (default [`Limits::DEFAULT_STEP_CHECK_WINDOW`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_check_window: Option<u64>,
    /// Largest departure from 1 of the Δt check's kinetic-energy ratio (default
    /// [`Limits::DEFAULT_MAX_STEP_ERROR`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_step_error: Option<f64>,
}

impl Default for NumericsSection {
    fn default() -> Self {
        Self {
            integrator: default_integrator(),
            tangential: default_tangential(),
            normal_model: NormalModel::Thesis,
            dt: None,
            dt_over_tc: None,
            max_overlap_fraction: None,
            max_energy_growth: None,
            step_check_every: None,
            step_check_window: None,
            max_step_error: None,
        }
    }
}

fn is_thesis(m: &NormalModel) -> bool {
    *m == NormalModel::Thesis
}

fn default_integrator() -> Integrator {
    Integrator::Gear5
}
fn default_tangential() -> TangentialModel {
    TangentialModel::Cundall
}

/// `[run]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Duration in steps. Exactly one of `steps`, `time`, `time_over_tc`, `strain`.
    pub steps: Option<u64>,
    /// Duration in simulated seconds.
    pub time: Option<f64>,
    /// Duration in contact times t_c (Eq. 2.15), so that a sweep over the stiffness or the time
    /// step covers the same physics in every run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_over_tc: Option<f64>,
    /// Duration in shear strain γ.
    pub strain: Option<f64>,
    /// A row of `samples` every this many steps. Exactly one of `sample_every` and
    /// `sample_every_tc`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_every: Option<u64>,
    /// A row of `samples` every this many contact times t_c (rounded to whole steps, at least
    /// one), so that a sweep over Δt samples the same instants.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_every_tc: Option<f64>,
    /// A checkpoint every this many steps. At least one of the two checkpoint keys.
    pub checkpoint_every: Option<u64>,
    /// A checkpoint every this many wall-clock minutes.
    pub checkpoint_minutes: Option<f64>,
    /// Keep the state every this many steps (and at step 0) as a frame that is never pruned,
    /// for `polydem render`: a checkpoint like any other, ≈550 bytes per particle each.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames_every: Option<u64>,
    /// Per-step observers to run, by name (see `polydem_model::observer`), e.g.
    /// `["kinetic_energy_peak"]`; their columns join the samples.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub observers: Vec<String>,
    /// Threads each run steps on. Absent: the scheduler's share of the free cores (a run alone
    /// gets them all). More than the machine's cores runs on the free cores, with a warning.
    /// The trajectory is bitwise the same on any count, so the key is not part of a run's
    /// identity: changing it reuses the runs (and results) already recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<u64>,
}

impl RunSpec {
    /// The run's observers, fresh: those named in `run.observers`, then the avalanche detector
    /// if configured (names checked when the job was expanded).
    pub fn observers(&self) -> Result<Vec<Box<dyn polydem_model::observer::Observer>>, String> {
        polydem_model::observer::configured(&self.run.observers, self.avalanches.as_ref())
    }

    /// What every experiment is built with: material, time step, integrator, spring model.
    pub fn common(&self) -> Common {
        Common {
            material: self.material_spec(),
            dt: self.time_step(),
            integrator: self.numerics.integrator,
            tangential: self.numerics.tangential,
            normal: self.numerics.normal_model,
            health: self.health_limits(),
        }
    }

    /// Engine material from `[material]` (the damping form chosen by which keys are present).
    pub fn material_spec(&self) -> MaterialSpec {
        let m = &self.material;
        let damping = match (m.eps_n, m.nu_n) {
            (Some(eps_n), _) => match m.eps_t {
                Some(eps_t) => DampingSpec::Restitution { eps_n, eps_t },
                None => DampingSpec::NormalRestitution {
                    eps_n,
                    nu_t_over_nu_n: m.nu_t_over_nu_n.unwrap_or(m.kt_over_kn),
                },
            },
            (None, Some(nu_n)) => DampingSpec::Viscosity {
                nu_n,
                nu_t: m.nu_t.unwrap_or(0.0),
            },
            (None, None) => DampingSpec::Viscosity {
                nu_n: 0.0,
                nu_t: 0.0,
            },
        };
        MaterialSpec {
            kn: m.kn,
            kt_over_kn: m.kt_over_kn,
            mu: m.mu,
            damping,
            nu_b: m.background_damping,
            density: m.density,
            thickness: m.thickness,
        }
    }

    /// The contact time t_c of two mean particles (Eq. 2.15), from the experiment's mean
    /// particle area and the material, as the job expansion computes it.
    pub fn contact_time(&self) -> Result<f64, MaterialError> {
        let (material, mean_mass) = self.material()?;
        Ok(contact_time(material.kn, 0.5 * mean_mass, material.nu_n))
    }

    /// The resolved material (stiffnesses, friction, viscosities in 1/s) and the mean particle
    /// mass it was resolved with, as the engine builds them.
    pub fn material(&self) -> Result<(Material, f64), MaterialError> {
        let mean_mass = self.material.density
            * self.material.thickness
            * self.scene.experiment().mean_particle_area();
        let m = self.material_spec();
        let material = Material::new(m.kn, m.kt_over_kn, m.mu, m.damping, m.nu_b, mean_mass)?;
        Ok((material, mean_mass))
    }

    /// Steps between two `samples` rows: `run.sample_every`, or `run.sample_every_tc` contact
    /// times rounded to whole steps of the run's Δt (at least one).
    pub fn sample_interval(&self) -> Result<u64, MaterialError> {
        Ok(match (self.run.sample_every, self.run.sample_every_tc) {
            (Some(n), _) => n,
            (None, Some(f)) => {
                let tc = self.contact_time()?;
                let dt = self.time_step().seconds(tc);
                ((f * tc / dt).round() as u64).max(1)
            }
            (None, None) => 1,
        })
    }

    /// The thresholds of the blow-up check from `[numerics]`, defaults filled in.
    pub fn health_limits(&self) -> Limits {
        let d = Limits::default();
        Limits {
            max_overlap_fraction: self
                .numerics
                .max_overlap_fraction
                .unwrap_or(d.max_overlap_fraction),
            max_energy_growth: self
                .numerics
                .max_energy_growth
                .unwrap_or(d.max_energy_growth),
            step_check_every: self.numerics.step_check_every.unwrap_or(d.step_check_every),
            step_check_window: self
                .numerics
                .step_check_window
                .unwrap_or(d.step_check_window),
            max_step_error: self.numerics.max_step_error.unwrap_or(d.max_step_error),
        }
    }

    /// The thresholds of a run of `total_steps` steps: those of [`RunSpec::health_limits`],
    /// with the Δt check, unless `step_check_every` is given, every quarter of the run
    /// rounded down to 1000 steps, between 10 000 and
    /// [`Limits::DEFAULT_STEP_CHECK_EVERY`]: a short run is checked four times, not never.
    pub fn run_health_limits(&self, total_steps: u64) -> Limits {
        let mut limits = self.health_limits();
        if self.numerics.step_check_every.is_none() {
            limits.step_check_every =
                (total_steps / 4 / 1000 * 1000).clamp(10_000, Limits::DEFAULT_STEP_CHECK_EVERY);
        }
        limits
    }

    /// Engine time step from `[numerics]`.
    pub fn time_step(&self) -> TimeStep {
        match (self.numerics.dt, self.numerics.dt_over_tc) {
            (Some(dt), _) => TimeStep::Seconds(dt),
            (None, Some(f)) => TimeStep::FractionOfContactTime(f),
            (None, None) => TimeStep::FractionOfContactTime(0.02),
        }
    }
}

/// `[launcher]`: how `polydem run --launcher slurm` submits the runs. Not part of a run's
/// identity: the trajectory does not depend on where it is computed.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LauncherSection {
    /// Slurm partition (`sbatch --partition`); absent: the cluster's default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partition: Option<String>,
    /// Account charged (`sbatch --account`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub account: Option<String>,
    /// Time limit of one allocation, in Slurm's notation (`sbatch --time`: minutes, `MM:SS`,
    /// `HH:MM:SS`, `D-HH`, …). A run longer than one allocation checkpoints before the limit
    /// and continues in the next.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_limit: Option<String>,
    /// CPUs per run (`sbatch --cpus-per-task`), which the worker steps on as threads; default 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpus_per_run: Option<u64>,
    /// Seconds before the time limit at which Slurm signals the worker to checkpoint and exit
    /// (`sbatch --signal=B:USR1@grace`); default 120. Slurm may signal up to a minute early.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grace: Option<u64>,
    /// Further `sbatch` options, one per element, e.g. `["--qos=long", "--mem=4G"]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sbatch_options: Vec<String>,
}

/// The name of an integrator in job files.
pub fn integrator_name(i: Integrator) -> &'static str {
    match i {
        Integrator::Gear5 => "gear5",
        Integrator::VelocityVerlet => "velocity_verlet",
    }
}

/// The name of a tangential model in job files.
pub fn model_name(m: TangentialModel) -> &'static str {
    match m {
        TangentialModel::Cundall => "cundall",
        TangentialModel::Geometric => "geometric",
    }
}
