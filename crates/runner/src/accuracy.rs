//! Choosing Δt by measurement (thesis Chapter 6): one run of a job, shortened to a horizon, is
//! run at a ladder of time steps for each integrator × tangential model, and observables that
//! converge as Δt → 0 are compared with reference runs at the smallest Δt.
//!
//! With the Cundall spring (Eq. 2.5) the tangential history has an O(Δt) error per unit time
//! whatever the integrator, so results keep depending on Δt until Δt is a small fraction of the
//! contact time t_c (Sec. 6.2); the geometric increment (Sec. 6.3) has the integrator's order.
//! Which Δt is good enough depends on the scene and the observable, so it is measured here.
//!
//! A dense packing is chaotic: two runs that differ by rounding part ways after some contact
//! times, so single trajectories converge only over a short horizon (`trajectory`: the RMS
//! difference of the particle positions at an early time, in grain sizes). Averages over the run
//! of the experiment's sampled columns (stresses, boundary forces, Z, E_k) and event counts
//! converge over longer horizons. Every setting covers the same simulated time, sampled at the
//! same instants, so the comparison is of the same quantity.
//!
//! Runs are in memory and sequential on one thread: results are deterministic and the wall time
//! of each setting is its single-threaded cost.

use crate::job::schema::RunSpec;
pub use crate::job::schema::{integrator_name, model_name};
use crate::job::{ExpandedRun, Job};
use polydem_engine::contact::TangentialModel;
use polydem_engine::integrate::Integrator;
use polydem_engine::math::Vec2;
use polydem_engine::measure::step_error;
use polydem_model::experiment::BuildContext;
use polydem_model::quantity::Quantity;
use polydem_model::run_state::RunState;
use std::collections::BTreeMap;
use std::time::Instant;

/// The default ladder of Δt/t_c: from the largest step the job files accept (t_c/5) down to
/// 0.002, by factors of 2–2.5; the smallest is the reference.
pub const DEFAULT_LADDER: [f64; 7] = [0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002];
/// Default horizon in contact times: long enough for run averages of the stresses to settle,
/// short enough that the whole ladder takes minutes for a few hundred grains.
pub const DEFAULT_HORIZON_TC: f64 = 200.0;
/// Default time of the trajectory comparison, in contact times: before the chaotic divergence
/// of a dense packing has grown to a grain size.
pub const DEFAULT_TRAJECTORY_TC: f64 = 20.0;
/// Largest Δt/t_c on the ladder: the limit of the job files.
pub const MAX_DT_OVER_TC: f64 = 0.2;
/// Samples of each setting over the horizon (at the same instants for every Δt).
pub const DEFAULT_SAMPLES: u64 = 50;

/// The observable named `trajectory`.
pub const TRAJECTORY: &str = "trajectory";
/// The observable named `events`.
pub const EVENTS: &str = "events";

/// Something the accuracy measurement refuses or fails at.
#[derive(Debug, thiserror::Error)]
pub enum AccuracyError {
    /// A bad option value: which option, the value, what is allowed.
    #[error("{option} {value}: {message}")]
    Option {
        /// The option, e.g. `--dt-over-tc`.
        option: &'static str,
        /// The value given.
        value: String,
        /// What is wrong and what to use instead.
        message: String,
    },
    /// The world of a setting could not be built.
    #[error("{setting}: building the scene: {message}")]
    Build {
        /// The setting, e.g. `gear5+cundall dt/tc=0.01`.
        setting: String,
        /// The builder's error.
        message: String,
    },
}

fn option(option: &'static str, value: impl ToString, message: impl Into<String>) -> AccuracyError {
    AccuracyError::Option {
        option,
        value: value.to_string(),
        message: message.into(),
    }
}

/// How long each setting runs (the same simulated time for all).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Horizon {
    /// Steps at the job's own Δt.
    Steps(u64),
    /// Simulated seconds.
    Time(f64),
    /// The experiment's strain (needs a prescribed strain rate).
    Strain(f64),
    /// Contact times t_c.
    ContactTimes(f64),
}

/// What is compared between a setting and its reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Observable {
    /// The time average over the horizon of a sampled column (relative error).
    Mean(Quantity),
    /// RMS difference of the free particles' positions at the trajectory time, in grain sizes
    /// √⟨A⟩ (absolute: already normalised).
    Trajectory,
    /// Number of avalanches the job's detector reports (relative, at least one event).
    Events,
}

impl Observable {
    /// The name used on the command line and in `accuracy_rows.observable`.
    pub fn name(self) -> &'static str {
        match self {
            Observable::Mean(q) => q.column(),
            Observable::Trajectory => TRAJECTORY,
            Observable::Events => EVENTS,
        }
    }

    /// Parse a name for a run of `spec`: a sampled column of its experiment, `trajectory`, or
    /// `events` when the job has an avalanche detector.
    pub fn parse(name: &str, spec: &RunSpec) -> Result<Self, AccuracyError> {
        let experiment = spec.scene.experiment();
        let allowed = || allowed_names(spec).join(", ");
        if name == TRAJECTORY {
            return Ok(Observable::Trajectory);
        }
        if name == EVENTS {
            return if spec.avalanches.is_some() {
                Ok(Observable::Events)
            } else {
                Err(option(
                    "--observable",
                    name,
                    format!("the job has no [avalanches] section, so there are no events to count; allowed: {}", allowed()),
                ))
            };
        }
        match Quantity::ALL.iter().find(|q| q.column() == name) {
            Some(q) if experiment.columns().contains(q) => Ok(Observable::Mean(*q)),
            Some(_) => Err(option(
                "--observable",
                name,
                format!(
                    "this experiment does not sample {name}; allowed: {}",
                    allowed()
                ),
            )),
            None => Err(option(
                "--observable",
                name,
                format!("unknown observable; allowed: {}", allowed()),
            )),
        }
    }

    /// The default set for a run of `spec`: the trajectory, the experiment's converging
    /// columns, and the event count when the job detects avalanches.
    pub fn defaults(spec: &RunSpec) -> Vec<Self> {
        let mut out = vec![Observable::Trajectory];
        out.extend(
            spec.scene
                .experiment()
                .accuracy_observables()
                .iter()
                .map(|&q| Observable::Mean(q)),
        );
        if spec.avalanches.is_some() {
            out.push(Observable::Events);
        }
        out
    }
}

fn allowed_names(spec: &RunSpec) -> Vec<&'static str> {
    let mut names = vec![TRAJECTORY];
    if spec.avalanches.is_some() {
        names.push(EVENTS);
    }
    names.extend(spec.scene.experiment().columns().iter().map(|q| q.column()));
    names
}

/// What to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Integrators to run.
    pub integrators: Vec<Integrator>,
    /// Tangential models to run.
    pub models: Vec<TangentialModel>,
    /// Δt/t_c values; the smallest is the reference.
    pub ladder: Vec<f64>,
    /// How long every setting runs.
    pub horizon: Horizon,
    /// Observables (empty: [`Observable::defaults`]).
    pub observables: Vec<Observable>,
    /// Samples over the horizon.
    pub samples: u64,
    /// Time of the trajectory comparison in contact times (capped at the horizon).
    pub trajectory_tc: f64,
    /// Relative errors divide by at least `floor` × the reference's largest |x(t)|.
    pub floor: f64,
    /// Largest acceptable error.
    pub tol: f64,
    /// The window (steps) of a Δt check after every sample, outside the clock; `None` for none.
    pub step_check: Option<u64>,
}

impl Plan {
    /// The default plan: both integrators and models, the default ladder and horizon.
    pub fn new() -> Self {
        Self {
            integrators: vec![Integrator::Gear5, Integrator::VelocityVerlet],
            models: vec![TangentialModel::Cundall, TangentialModel::Geometric],
            ladder: DEFAULT_LADDER.to_vec(),
            horizon: Horizon::ContactTimes(DEFAULT_HORIZON_TC),
            observables: Vec::new(),
            samples: DEFAULT_SAMPLES,
            trajectory_tc: DEFAULT_TRAJECTORY_TC,
            step_check: None,
            floor: 1e-2,
            tol: 1e-2,
        }
    }

    /// Check every value; the ladder comes back sorted from the largest Δt down.
    pub fn checked(mut self) -> Result<Self, AccuracyError> {
        if self.ladder.is_empty() {
            return Err(option(
                "--dt-over-tc",
                "(empty)",
                "give at least one Δt/t_c, e.g. 0.1,0.01,0.001",
            ));
        }
        for &f in &self.ladder {
            if !(f.is_finite() && f > 0.0 && f <= MAX_DT_OVER_TC) {
                return Err(option(
                    "--dt-over-tc",
                    f,
                    format!("each Δt/t_c must be in (0, {MAX_DT_OVER_TC}] (the thesis advises Δt < t_c/5)"),
                ));
            }
        }
        self.ladder.sort_by(|a, b| b.total_cmp(a));
        if let Some(w) = self.ladder.windows(2).find(|w| w[0] == w[1]) {
            return Err(option(
                "--dt-over-tc",
                w[0],
                "listed twice; list each Δt/t_c once",
            ));
        }
        let positive = |name: &'static str, v: f64, what: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(option(
                    name,
                    v,
                    format!("must be a positive number ({what})"),
                ))
            }
        };
        if self.step_check == Some(0) {
            return Err(option(
                "--step-check",
                0,
                "must be at least 1 (steps of the Δt check's window, e.g. 200)",
            ));
        }
        match self.horizon {
            Horizon::Steps(0) => return Err(option("--steps", 0, "must be at least 1")),
            Horizon::Steps(_) => {}
            Horizon::Time(t) => positive("--time", t, "simulated seconds")?,
            Horizon::Strain(s) => positive("--strain", s, "the experiment's strain")?,
            Horizon::ContactTimes(t) => positive("--horizon-tc", t, "contact times")?,
        }
        if self.samples == 0 {
            return Err(option("--samples", 0, "must be at least 1"));
        }
        positive("--trajectory-tc", self.trajectory_tc, "contact times")?;
        positive("--tol", self.tol, "a relative error, e.g. 0.01")?;
        if !(self.floor.is_finite() && self.floor >= 0.0) {
            return Err(option("--floor", self.floor, "must be >= 0, e.g. 0.01"));
        }
        if self.integrators.is_empty() || self.models.is_empty() {
            return Err(option(
                "--integrator/--model",
                "(none)",
                "choose at least one of each",
            ));
        }
        self.integrators.dedup();
        self.models.dedup();
        Ok(self)
    }
}

impl Default for Plan {
    fn default() -> Self {
        Self::new()
    }
}

/// Pick one run of a job's sweep: by 1-based index, or the first whose swept values match every
/// `KEY=VALUE` (KEY the full path, e.g. `scene.lambda`, or its last part, `lambda`).
pub fn select_run<'a>(
    job: &'a Job,
    index: Option<usize>,
    select: &[String],
) -> Result<(usize, &'a ExpandedRun), AccuracyError> {
    if let Some(k) = index {
        if select.is_empty() {
            return match k.checked_sub(1).and_then(|i| job.runs.get(i)) {
                Some(run) => Ok((k, run)),
                None => Err(option(
                    "--run",
                    k,
                    format!("the job has runs 1 to {}", job.runs.len()),
                )),
            };
        }
        return Err(option(
            "--run",
            k,
            "give either --run or --select, not both",
        ));
    }
    let mut wanted = Vec::new();
    for s in select {
        let Some((key, value)) = s.split_once('=') else {
            return Err(option("--select", s, "write KEY=VALUE, e.g. lambda=2.3"));
        };
        let (key, value) = (key.trim(), value.trim());
        let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        let known = job
            .swept
            .iter()
            .any(|p| p == key || p.rsplit('.').next() == Some(key));
        if !known {
            return Err(option(
                "--select",
                s,
                format!(
                    "{key} is not swept by the job; swept keys: {}",
                    job.swept.join(", ")
                ),
            ));
        }
        wanted.push((key.to_string(), parsed));
    }
    let matches = |run: &ExpandedRun| {
        wanted.iter().all(|(key, value)| {
            run.key.iter().any(|(p, v)| {
                (p == key || p.rsplit('.').next() == Some(key.as_str())) && same_value(v, value)
            })
        })
    };
    match job.runs.iter().enumerate().find(|(_, r)| matches(r)) {
        Some((i, run)) => Ok((i + 1, run)),
        None => Err(option(
            "--select",
            select.join(" "),
            "no run of the sweep has these values",
        )),
    }
}

fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    let num = |v: &toml::Value| match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    match (num(a), num(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// One setting's measured row.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Integrator.
    pub integrator: Integrator,
    /// Tangential model.
    pub model: TangentialModel,
    /// Δt/t_c as run (the ladder's value adjusted so that the horizon is a whole number of steps
    /// of every sampling interval).
    pub dt_over_tc: f64,
    /// Δt (s).
    pub dt: f64,
    /// Δt over the shape's contact time t_c* (t_c scaled by the particles' smallest
    /// dimension), the unit of the integrators' step limits.
    pub dt_over_shape_tc: f64,
    /// Whether Δt is above the integrator's step limit in this kind of scene, which `polydem
    /// run` refuses: such a setting is shown, never chosen.
    pub above_limit: bool,
    /// Steps to the horizon.
    pub steps: u64,
    /// Wall time of the steps and samples (build excluded), one thread (s).
    pub wall_seconds: f64,
    /// Particles × steps / wall time.
    pub particle_steps_per_s: f64,
    /// The step at which the run stopped being finite, if it blew up.
    pub blew_up: Option<u64>,
    /// With [`Plan::step_check`]: of the Δt checks after each sample, the ratio E_k(Δt) /
    /// E_k(Δt/2) farthest from 1 ([`step_error`]), what a run's health check would have judged.
    pub step_check: Option<f64>,
    /// Per observable: the run average (mean observables) or event count; `None` for the
    /// trajectory or a run that blew up.
    pub values: Vec<Option<f64>>,
    /// Per observable: the error against the global reference.
    pub error: Vec<Option<f64>>,
    /// Per observable: the error against the smallest Δt of the same integrator × model.
    pub error_self: Vec<Option<f64>>,
}

impl Row {
    /// The setting's name, e.g. `gear5+geometric`.
    pub fn name(&self) -> String {
        format!(
            "{}+{}",
            integrator_name(self.integrator),
            model_name(self.model)
        )
    }

    /// The largest error against the global reference (`None` when one is missing: a blow-up).
    pub fn max_error(&self) -> Option<f64> {
        max_of(&self.error)
    }

    /// The largest error against the setting's own reference.
    pub fn max_error_self(&self) -> Option<f64> {
        max_of(&self.error_self)
    }
}

fn max_of(errors: &[Option<f64>]) -> Option<f64> {
    errors.iter().try_fold(0.0f64, |m, e| e.map(|e| m.max(e)))
}

/// The measured report.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The observables, in column order of the rows' vectors.
    pub observables: Vec<Observable>,
    /// One row per setting: integrators, then models, then Δt from the largest down.
    pub rows: Vec<Row>,
    /// The simulated time every setting covers (s).
    pub horizon: f64,
    /// Time of the trajectory comparison (s).
    pub trajectory_time: f64,
    /// t_c of two mean particles (s, Eq. 2.15).
    pub contact_time: f64,
    /// Particles in the scene.
    pub particles: usize,
    /// Samples over the horizon.
    pub samples: u64,
    /// Index of the global reference row: gear5+geometric at the smallest Δt when it is run,
    /// otherwise the first integrator × model at the smallest Δt.
    pub reference: usize,
    /// Index of the fastest row (wall time) other than the global reference whose largest error
    /// is within `tol`.
    pub chosen: Option<usize>,
    /// The tolerance.
    pub tol: f64,
    /// The floor of relative errors.
    pub floor: f64,
}

/// Per observable: an error, or `None` where a run blew up.
type Errors = Vec<Option<f64>>;

/// What one setting produced.
struct Measured {
    row: Row,
    /// Per mean observable: run average and largest |x(t)|.
    means: Vec<(f64, f64)>,
    positions: Vec<Vec2>,
    events: usize,
}

/// Run the plan on one run of a job. `ctx` is where tests that start from a prepared sample find
/// or keep it (the preparation is part of each setting, prepared at its own numerics). `progress`
/// is told each finished setting.
pub fn measure(
    run: &ExpandedRun,
    plan: &Plan,
    ctx: &BuildContext,
    mut progress: impl FnMut(&Row),
) -> Result<Report, AccuracyError> {
    let spec = &run.spec;
    let experiment = spec.scene.experiment();
    let tc = run.contact_time;
    let horizon = horizon(plan.horizon, run, experiment.strain_rate())?;
    let largest = plan.ladder.first().copied().unwrap_or(MAX_DT_OVER_TC);
    let coarse_steps = (horizon / (largest * tc)).round();
    if coarse_steps < 1.0 {
        return Err(option(
            "--dt-over-tc",
            largest,
            format!(
                "the horizon ({horizon:.4e} s = {:.3} t_c) is shorter than one step; lengthen it or use smaller steps",
                horizon / tc
            ),
        ));
    }
    let samples = plan.samples.min(coarse_steps as u64).max(1);
    let trajectory_time = (plan.trajectory_tc * tc).min(horizon);
    let trajectory_sample =
        ((trajectory_time / horizon * samples as f64).round() as u64).clamp(1, samples);
    let observables = if plan.observables.is_empty() {
        Observable::defaults(spec)
    } else {
        plan.observables.clone()
    };
    let means: Vec<Quantity> = observables
        .iter()
        .filter_map(|o| match o {
            Observable::Mean(q) => Some(*q),
            _ => None,
        })
        .collect();
    let grain = experiment.mean_particle_area().sqrt();

    let measured = run_ladder(
        spec,
        plan,
        ctx,
        (horizon, tc),
        (samples, trajectory_sample),
        &means,
        &mut progress,
    )?;
    let block = |integrator: Integrator, model: TangentialModel| {
        let i = plan.integrators.iter().position(|&x| x == integrator)?;
        let m = plan.models.iter().position(|&x| x == model)?;
        Some(i * plan.models.len() + m)
    };
    let rungs = plan.ladder.len();
    let reference =
        block(Integrator::Gear5, TangentialModel::Geometric).unwrap_or(0) * rungs + rungs - 1;
    let rows = rows_with_errors(measured, &observables, plan, (reference, rungs), grain);
    let chosen = rows
        .iter()
        .enumerate()
        .filter(|(k, r)| {
            *k != reference && !r.above_limit && r.max_error().is_some_and(|e| e <= plan.tol)
        })
        .min_by(|(_, a), (_, b)| a.wall_seconds.total_cmp(&b.wall_seconds))
        .map(|(k, _)| k);
    Ok(Report {
        observables,
        rows,
        horizon,
        trajectory_time: trajectory_sample as f64 * horizon / samples as f64,
        contact_time: tc,
        particles: experiment.particles(),
        samples,
        reference,
        chosen,
        tol: plan.tol,
        floor: plan.floor,
    })
}

/// The simulated time a plan covers: its steps of the run's Δt, its time, its contact times, or
/// its strain at the experiment's prescribed rate.
fn horizon(
    horizon: Horizon,
    run: &ExpandedRun,
    strain_rate: Option<f64>,
) -> Result<f64, AccuracyError> {
    Ok(match horizon {
        Horizon::Steps(n) => n as f64 * run.dt,
        Horizon::Time(t) => t,
        Horizon::ContactTimes(k) => k * run.contact_time,
        Horizon::Strain(s) => match strain_rate {
            Some(rate) if rate > 0.0 => s / rate,
            _ => {
                return Err(option(
                    "--strain",
                    s,
                    "this experiment has no prescribed strain rate; give --time or --steps",
                ))
            }
        },
    })
}

/// Every setting of the plan (integrator × spring model × Δt of the ladder, in that order) run
/// over the horizon `(horizon, t_c)` with `(samples, trajectory_sample)` samples.
fn run_ladder(
    spec: &RunSpec,
    plan: &Plan,
    ctx: &BuildContext,
    (horizon, tc): (f64, f64),
    (samples, trajectory_sample): (u64, u64),
    means: &[Quantity],
    progress: &mut impl FnMut(&Row),
) -> Result<Vec<Measured>, AccuracyError> {
    let mut measured = Vec::new();
    for &integrator in &plan.integrators {
        for &model in &plan.models {
            for &f in &plan.ladder {
                let per_sample = ((horizon / (f * tc) / samples as f64).round() as u64).max(1);
                let steps = per_sample * samples;
                let dt = horizon / steps as f64;
                let mut s = spec.clone();
                s.numerics.integrator = integrator;
                s.numerics.tangential = model;
                s.numerics.dt = Some(dt);
                s.numerics.dt_over_tc = None;
                let m = run_one(
                    &s,
                    ctx,
                    (per_sample, samples, trajectory_sample),
                    means,
                    (dt / tc, dt, steps),
                    plan.step_check,
                )?;
                progress(&m.row);
                measured.push(m);
            }
        }
    }
    Ok(measured)
}

/// The rows of the report: each setting's observables and its errors against the global
/// reference (`reference`: Gear with the geometric spring at the smallest Δt) and against the
/// smallest Δt of its own block of `rungs` settings.
fn rows_with_errors(
    measured: Vec<Measured>,
    observables: &[Observable],
    plan: &Plan,
    (reference, rungs): (usize, usize),
    grain: f64,
) -> Vec<Row> {
    let own_reference = |k: usize| (k / rungs + 1) * rungs - 1;
    let errors: Vec<(Errors, Errors)> = (0..measured.len())
        .map(|k| {
            let global = compare(
                &measured[k],
                &measured[reference],
                observables,
                plan.floor,
                grain,
            );
            let own = compare(
                &measured[k],
                &measured[own_reference(k)],
                observables,
                plan.floor,
                grain,
            );
            (global, own)
        })
        .collect();
    let mut rows: Vec<Row> = Vec::with_capacity(measured.len());
    for (m, (global, own)) in measured.into_iter().zip(errors) {
        let mut row = m.row;
        let mut k = 0;
        row.values = observables
            .iter()
            .map(|o| match o {
                Observable::Mean(_) => {
                    k += 1;
                    row.blew_up.is_none().then(|| m.means[k - 1].0)
                }
                Observable::Events => row.blew_up.is_none().then_some(m.events as f64),
                Observable::Trajectory => None,
            })
            .collect();
        row.error = global;
        row.error_self = own;
        rows.push(row);
    }
    rows
}

/// Run one setting: `(per_sample, samples, trajectory_sample)` say when to sample;
/// `(dt_over_tc, dt, steps)` describe the setting. Long on purpose: its clock must enclose the
/// stepping and sampling and nothing else, and the sums, peaks and trajectory it keeps are
/// taken inside that loop.
fn run_one(
    spec: &RunSpec,
    ctx: &BuildContext,
    (per_sample, samples, trajectory_sample): (u64, u64, u64),
    means: &[Quantity],
    (dt_over_tc, dt, steps): (f64, f64, u64),
    step_check: Option<u64>,
) -> Result<Measured, AccuracyError> {
    let setting = format!(
        "{}+{} dt/tc={dt_over_tc:.4}",
        integrator_name(spec.numerics.integrator),
        model_name(spec.numerics.tangential)
    );
    let experiment = spec.scene.experiment();
    let observers = spec.observers().map_err(|message| AccuracyError::Build {
        setting: setting.clone(),
        message,
    })?;
    let mut state = RunState::start(experiment, &spec.common(), ctx, observers).map_err(|e| {
        AccuracyError::Build {
            setting,
            message: e.to_string(),
        }
    })?;
    let particles = state.world.bodies().len();
    let info = polydem_engine::scene::timestep_info(&state.world);
    let dt_over_shape_tc = info.dt / info.shape_contact_time;
    let above_limit =
        dt_over_shape_tc > experiment.step_limit(spec.numerics.integrator).fraction * (1.0 + 1e-9);
    let mut sums = vec![0.0; means.len()];
    let mut peaks = vec![0.0f64; means.len()];
    let mut previous: Vec<f64> = Vec::new();
    let mut take = |state: &mut RunState, previous: &mut Vec<f64>, first: bool| {
        let row = state.sample();
        let now: Vec<f64> = means
            .iter()
            .map(|&q| row.get(q).unwrap_or(f64::NAN))
            .collect();
        for (k, &x) in now.iter().enumerate() {
            peaks[k] = peaks[k].max(x.abs());
            if !first {
                sums[k] += 0.5 * (previous[k] + x);
            }
        }
        *previous = now;
    };
    take(&mut state, &mut previous, true);
    let mut positions = Vec::new();
    let mut events = 0;
    let mut blew_up = None;
    let mut worst = None;
    let mut checking = std::time::Duration::ZERO;
    let start = Instant::now();
    for k in 1..=samples {
        for _ in 0..per_sample {
            state.step();
            events += state
                .drain_tables()
                .observed
                .iter()
                .filter(|r| r.table == polydem_model::observer::avalanches::TABLE.name)
                .count();
        }
        if !state.world.is_finite() {
            blew_up = Some(state.world.step_count());
            break;
        }
        take(&mut state, &mut previous, false);
        if let Some(window) = step_check {
            let clock = Instant::now();
            let r = step_error(&state.world, window).ratio();
            if worst.is_none_or(|w: f64| r.ln().abs() > w.ln().abs()) {
                worst = Some(r);
            }
            checking += clock.elapsed();
        }
        if k == trajectory_sample {
            let b = state.world.bodies();
            positions = (0..b.len())
                .filter(|&i| !b.is_driven(i))
                .map(|i| b.position(i))
                .collect();
        }
    }
    let wall = start.elapsed().saturating_sub(checking).as_secs_f64();
    let done = state.world.step_count();
    let means = sums
        .iter()
        .zip(&peaks)
        .map(|(s, p)| (s / samples as f64, *p))
        .collect();
    Ok(Measured {
        row: Row {
            integrator: spec.numerics.integrator,
            model: spec.numerics.tangential,
            dt_over_tc,
            dt,
            dt_over_shape_tc,
            above_limit,
            steps,
            wall_seconds: wall,
            particle_steps_per_s: if wall > 0.0 {
                particles as f64 * done as f64 / wall
            } else {
                0.0
            },
            blew_up,
            step_check: worst,
            values: Vec::new(),
            error: Vec::new(),
            error_self: Vec::new(),
        },
        means,
        positions,
        events,
    })
}

/// The errors of `m` against `reference`, per observable; `None` when either blew up.
fn compare(
    m: &Measured,
    reference: &Measured,
    observables: &[Observable],
    floor: f64,
    grain: f64,
) -> Errors {
    let ok = m.row.blew_up.is_none() && reference.row.blew_up.is_none();
    let mut k = 0;
    observables
        .iter()
        .map(|o| {
            let e = match o {
                Observable::Mean(_) => {
                    k += 1;
                    let ((x, _), (r, peak)) = (m.means[k - 1], reference.means[k - 1]);
                    relative(x, r, floor * peak)
                }
                Observable::Events => relative(m.events as f64, reference.events as f64, 1.0),
                Observable::Trajectory => {
                    let n = m.positions.len().min(reference.positions.len());
                    let sum: f64 = m
                        .positions
                        .iter()
                        .zip(&reference.positions)
                        .map(|(a, b)| (a - b).norm_squared())
                        .sum();
                    (sum / n.max(1) as f64).sqrt() / grain
                }
            };
            (ok && e.is_finite()).then_some(e)
        })
        .collect()
}

/// |x − r| / max(|r|, floor); 0 when they are equal.
fn relative(x: f64, r: f64, floor: f64) -> f64 {
    let d = (x - r).abs();
    if d == 0.0 {
        0.0
    } else {
        d / r.abs().max(floor).max(f64::MIN_POSITIVE)
    }
}

/// The swept values of a run as JSON (for the report's record).
pub fn swept_json(run: &ExpandedRun) -> serde_json::Value {
    let map: BTreeMap<&String, serde_json::Value> = run
        .key
        .iter()
        .map(|(k, v)| {
            (
                k,
                serde_json::to_value(v).unwrap_or(serde_json::Value::Null),
            )
        })
        .collect();
    serde_json::json!(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_errors_use_the_floor_and_are_zero_for_equal_values() {
        assert_eq!(relative(2.0, 2.0, 0.0), 0.0);
        assert_eq!(relative(0.0, 0.0, 0.0), 0.0);
        assert!((relative(1.1, 1.0, 0.01) - 0.1).abs() < 1e-12);
        assert!((relative(1e-6, 0.0, 0.5) - 2e-6).abs() < 1e-18);
    }

    #[test]
    fn the_ladder_is_checked_and_sorted() {
        let mut plan = Plan::new();
        plan.ladder = vec![0.01, 0.1, 0.05];
        assert_eq!(
            plan.checked().map(|p| p.ladder).ok(),
            Some(vec![0.1, 0.05, 0.01])
        );
        for bad in [-0.1, 0.0, 0.3, f64::NAN] {
            let mut plan = Plan::new();
            plan.ladder = vec![0.1, bad];
            let e = plan
                .checked()
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(e.starts_with("--dt-over-tc"), "{e}");
        }
    }

    #[test]
    fn max_error_is_missing_when_a_setting_blew_up() {
        assert_eq!(max_of(&[Some(0.1), Some(0.3)]), Some(0.3));
        assert_eq!(max_of(&[Some(0.1), None]), None);
    }
}
