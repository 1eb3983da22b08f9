//! The experiment registry: one file per experiment kind, each owning its typed `[scene]`
//! config (checked once, in [`Experiment::check`]), its builder, its protocol (what it controls
//! step by step, and what it samples) and its progress measure.
//!
//! Adding a kind means its file, one line in the `registry!` call below and its section in
//! `docs/jobs.md`. Job files name the kind with `scene.kind`; the runner reaches an experiment
//! only through [`SceneSpec::experiment`] and the [`Protocol`] it builds.

pub mod biaxial;
pub mod lattice;
pub mod packing;
pub mod prepare;
pub mod relaxation;
pub mod shear_cell;
pub mod slow_shear;

use crate::quantity::{Quantity, Sample};
use crate::state_encoding::StateError;
use crate::table::Tables;
use polydem_engine::contact::{NormalModel, TangentialModel};
use polydem_engine::integrate::Integrator;
use polydem_engine::measure::{HealthError, Limits};
use polydem_engine::scene::{MaterialSpec, TimeStep};
use polydem_engine::{SceneError, World};
use serde::{Deserialize, Serialize};

/// The largest Δt/t_c* a kind's scenes hold with an integrator, and what it rests on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLimit {
    /// Δt/t_c*.
    pub fraction: f64,
    /// Where the figure comes from, for messages.
    pub basis: &'static str,
}

/// Largest side, in cells, of the lattice patch [`Experiment::width_ratio`] is measured on.
pub const FACE_PATCH: usize = 16;

/// What every experiment is built with besides its own config: the `[material]` and
/// `[numerics]` sections of the job file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Common {
    /// Contact and rod parameters.
    pub material: MaterialSpec,
    /// Δt, absolute or as a fraction of t_c.
    pub dt: TimeStep,
    /// Time integrator.
    pub integrator: Integrator,
    /// Tangential spring model.
    pub tangential: TangentialModel,
    /// Elastic normal force of polygon pairs.
    pub normal: NormalModel,
    /// Health-check thresholds of every stage a build steps through (a preparation inside a
    /// test is checked as a run is).
    pub health: Limits,
}

/// A `[scene]` value that fails a check: the key (relative to `[scene]`) and what is wrong,
/// naming the allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("scene.{key}: {message}")]
pub struct KeyError {
    /// The key inside `[scene]`, e.g. `lambda`.
    pub key: &'static str,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl KeyError {
    /// `value` is out of range; `allowed` says what is.
    pub fn range(key: &'static str, value: f64, allowed: &str) -> Self {
        Self {
            key,
            message: format!(
                "{} is out of range; allowed: {allowed}",
                crate::message::num(value)
            ),
        }
    }
}

/// Where a world is built: the store of prepared samples that tests starting from a prepared
/// sample share (none: prepare in memory every time).
#[derive(Debug, Clone, Default)]
pub struct BuildContext {
    /// The runner's store of prepared samples.
    pub samples: Option<std::sync::Arc<dyn SampleStore>>,
}

/// A store of prepared samples shared by the runs of one database, keyed by a hash of what a
/// preparation reads (Sec. 4.2's preparation is the slow part of every biaxial test, and the
/// same sample serves every test of a sweep). The runner implements it on files; the model only
/// asks for a sample or offers one.
pub trait SampleStore: std::fmt::Debug + Send + Sync {
    /// The sample kept under `key`, or the one `make` returns, kept under `key` with the
    /// human-readable `keys` beside it. The key is held locked meanwhile, so concurrent callers
    /// wait for the first instead of preparing the same sample twice.
    fn get_or_make(
        &self,
        key: &str,
        keys: &str,
        make: &mut dyn FnMut() -> Result<World, BuildError>,
    ) -> Result<World, BuildError>;

    /// Keep `world` under `key` unless a sample is kept there already (it is the same world,
    /// bitwise: a preparation is deterministic).
    fn offer(&self, key: &str, keys: &str, world: &World) -> Result<(), BuildError>;
}

/// Why an experiment's world could not be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The engine refused the scene.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A preparation did not relax within its step limit.
    #[error("the sample preparation did not end within scene.prepare.max_steps = {steps} steps (it was in phase {phase}: 0 gravity, 1 compression, 2 relaxation); raise max_steps, or relax_energy for a looser criterion")]
    NotRelaxed {
        /// The limit.
        steps: u64,
        /// The phase it was in.
        phase: u8,
    },
    /// The settings would make the integration unstable.
    #[error("{0}")]
    Unstable(String),
    /// A state stepped while building failed its health check.
    #[error("while preparing the sample: {0}")]
    Unhealthy(#[from] HealthError),
    /// The preparation store could not be read or written.
    #[error("the preparation store {}: {reason}", path.display())]
    Store {
        /// The prepared sample's folder.
        path: std::path::PathBuf,
        /// What failed.
        reason: String,
    },
}

/// An experiment kind, implemented by its `[scene]` config type.
pub trait Experiment {
    /// Check the config beyond its types (ranges, sizes). Called once per run when a job is
    /// expanded; everything after relies on it.
    fn check(&self) -> Result<(), KeyError>;

    /// Number of particles the scene will hold (for size limits and estimates).
    fn particles(&self) -> usize;

    /// Mean particle area ⟨A⟩ (m²), known from the config without building the scene; with the
    /// density and thickness it gives the mean mass that t_c is defined with (Eq. 2.15).
    fn mean_particle_area(&self) -> f64;

    /// Rate of the experiment's strain measure (1/s) when it is prescribed, so that a job may
    /// give its duration as a strain (`run.strain`); `None` when it is not.
    fn strain_rate(&self) -> Option<f64>;

    /// The initial world (for a test that starts from a prepared sample: the prepared sample,
    /// from `ctx`'s store or prepared now, set up for the test with its clock at 0).
    fn build(&self, common: &Common, ctx: &BuildContext) -> Result<World, BuildError>;

    /// Whether [`Experiment::build`] builds the scene directly, with no preparation to run
    /// first, so that it may be built just to time a few of its steps before a job starts.
    fn builds_quickly(&self) -> bool {
        true
    }

    /// After the run's final checkpoint, when its protocol reached its own end: e.g. a
    /// preparation hands its sample to the tests that start from it.
    fn finish(
        &self,
        _world: &World,
        _common: &Common,
        _ctx: &BuildContext,
    ) -> Result<(), BuildError> {
        Ok(())
    }

    /// A fresh protocol for this config (its state at step 0; a resumed run restores the saved
    /// state into it).
    fn protocol(&self) -> Box<dyn Protocol>;

    /// The `samples` columns its protocol fills.
    fn columns(&self) -> &'static [Quantity];

    /// The smallest dimension of its particles over their size (the engine's
    /// [`polydem_engine::scene::width_ratio`]), which scales t_c to the shape's contact time
    /// t_c* that the step limits are fractions of; lattice kinds measure it on a patch of at
    /// most [`FACE_PATCH`] × [`FACE_PATCH`] cells of their own lattice, so that it costs
    /// nothing at any size.
    fn width_ratio(&self, common: &Common) -> Result<f64, BuildError>;

    /// The largest Δt/t_c* its scenes hold with `integrator`: a dense packing's measured
    /// [`Integrator::packing_step_limit`], unless the kind is a single contact.
    fn step_limit(&self, integrator: Integrator) -> StepLimit {
        StepLimit {
            fraction: integrator.packing_step_limit(),
            basis: "a dense packing (measured, docs/accuracy.md)",
        }
    }

    /// The sampled columns whose run averages `polydem accuracy` compares by default: those
    /// that converge as Δt → 0 over a short horizon even when the packing is chaotic (stresses,
    /// boundary forces, Z, E_k; thesis Chapter 6), not instantaneous values of single contacts.
    fn accuracy_observables(&self) -> &'static [Quantity];

    /// Length of the driving boundary (m), so that a boundary force F gives the stress F/L;
    /// `None` when there is none.
    fn boundary_length(&self) -> Option<f64> {
        None
    }

    /// Progress in the experiment's own terms at `step` with time step `dt`, e.g. `γ = 1.2e-3`.
    fn progress(&self, step: u64, dt: f64) -> String;
}

/// What an experiment does while it runs: the controlled quantities as functions of the step
/// (walls, loads, phases), and the row it samples. Part of the checkpointed run state.
pub trait Protocol: Send {
    /// Before each step: set what the protocol controls for the step about to be taken.
    fn before_step(&mut self, _world: &mut World) {}

    /// After each step: look at the new state (phase changes, snapshots due at a strain).
    fn after_step(&mut self, _world: &World) {}

    /// Whether the experiment has reached its own end (e.g. a preparation that has relaxed):
    /// the run then stops before its step budget, with a final sample and checkpoint.
    fn finished(&self, _world: &World) -> bool {
        false
    }

    /// Snapshot rows (`profiles`, `distributions`) taken since the last call.
    fn drain_tables(&mut self) -> Tables {
        Tables::default()
    }

    /// The measured row at the world's current step (the columns of
    /// [`Experiment::columns`]).
    fn sample(&self, world: &World) -> Sample;

    /// The experiment's strain measure now, if it has one (γ = D_x/h of a shear cell).
    fn strain(&self, _world: &World) -> Option<f64> {
        None
    }

    /// Shear and normal force (F_s, F_n) on the driving boundary, if it has one.
    fn boundary_forces(&self, _world: &World) -> Option<(f64, f64)> {
        None
    }

    /// Kinetic energy of the free particles moving with the imposed mean velocity profile
    /// (the stationary level E_k⁰ of the avalanche detector, Sec. 5.3), if there is one.
    fn profile_kinetic_energy(&self, _world: &World) -> Option<f64> {
        None
    }

    /// The protocol's state, encoded (empty when everything follows from the config and the
    /// step, as for a prescribed shear).
    fn save(&self) -> Result<Vec<u8>, StateError>;

    /// Take back a state written by [`Protocol::save`].
    fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError>;
}

/// Declares the `[scene]` registration table: one line per kind, `Variant(Type) = "kind"`.
macro_rules! registry {
    ($($variant:ident($ty:ty) = $kind:literal),+ $(,)?) => {
        /// `[scene]`: the registration table of experiment kinds, tagged by `kind`.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "kind")]
        pub enum SceneSpec {
            $(
                #[doc = concat!("`kind = \"", $kind, "\"`")]
                #[serde(rename = $kind)]
                $variant($ty),
            )+
        }

        impl SceneSpec {
            /// The experiment this config describes.
            pub fn experiment(&self) -> &dyn Experiment {
                match self {
                    $(SceneSpec::$variant(e) => e,)+
                }
            }

            /// The `kind` names, for messages.
            pub const KINDS: &'static [&'static str] = &[$($kind),+];
        }
    };
}

registry! {
    SlowShear(slow_shear::SlowShear) = "slow_shear",
    Prepare(prepare::PrepareConfig) = "prepare",
    Biaxial(biaxial::Biaxial) = "biaxial",
    ShearCell(shear_cell::ShearCell) = "shear_cell",
    Relaxation(relaxation::Relaxation) = "relaxation",
}
