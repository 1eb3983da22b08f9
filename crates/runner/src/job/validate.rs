//! Physical and logical checks of one run's parameters, and what follows from them: the time
//! step and the number of steps. Each section is checked once, here or by the code that owns it
//! (the experiment's [`check`](polydem_model::experiment::Experiment::check), the engine's
//! [`Material::new`](polydem_engine::Material::new)); no world is built.

use super::locate;
use super::schema::{MaterialSection, NumericsSection, RunSection, RunSpec};
use polydem_engine::contact::MaterialError;
use polydem_engine::integrate::{Integrator, DENSE_DAMPING_FACTOR};
use polydem_engine::measure::Limits;
use std::collections::BTreeMap;

/// One run of a job: its swept values, its complete parameters and derived numbers.
#[derive(Debug, Clone)]
pub struct ExpandedRun {
    /// Swept parameter paths and their values for this run.
    pub key: BTreeMap<String, toml::Value>,
    /// Complete parameters.
    pub spec: RunSpec,
    /// Steps to run.
    pub total_steps: u64,
    /// The time step Δt (s).
    pub dt: f64,
    /// Contact time t_c of two mean particles (s, Eq. 2.15).
    pub contact_time: f64,
    /// The largest Δt the run's integrator holds in its kind of scene (s): the measured
    /// packing limit, or t_c/5 for a single contact, in the shape's contact time.
    pub step_limit: f64,
}

/// Above this fraction of the step limit `polydem run` warns: the limit was measured on a few
/// scenes, and a run close to it has little margin for one that differs.
pub const STEP_WARNING: f64 = 0.7;

impl ExpandedRun {
    /// Δt against t_c and against the integrator's limit, for the messages printed when a job
    /// starts; with a warning when Δt is above [`STEP_WARNING`] of the limit.
    pub fn timestep(&self) -> String {
        let name = super::schema::integrator_name(self.spec.numerics.integrator);
        let near = if self.dt > STEP_WARNING * self.step_limit {
            format!(
                "; WARNING: {:.0} % of the limit, close to where a packing runs on with wrong energies (docs/accuracy.md); a smaller Δt or integrator = \"velocity_verlet\" leaves a margin",
                100.0 * self.dt / self.step_limit
            )
        } else {
            String::new()
        };
        format!(
            "dt = {:.4e} s = {:.4} t_c (t_c = {:.4e} s for two mean particles; {name}'s limit here is {:.4e} s = {:.4} t_c{near}; with the Cundall spring relaxation times are off by about k_t dt/(2 m_r nu_t), see docs/chapter6.md)",
            self.dt,
            self.dt / self.contact_time,
            self.contact_time,
            self.step_limit,
            self.step_limit / self.contact_time,
        )
    }
}

type Failure = (usize, String);

pub use polydem_model::message::num;

/// Largest run, in steps (far beyond any practical run; keeps counts exact in SQLite's i64).
const MAX_STEPS: u64 = 1_000_000_000_000_000;
/// Longest wall-clock checkpoint interval: a year.
const MAX_CHECKPOINT_MINUTES: f64 = 525_600.0;

struct Checker<'a> {
    text: &'a str,
    swept: &'a BTreeMap<String, toml::Value>,
}

impl Checker<'_> {
    fn line(&self, path: &str) -> usize {
        if self.swept.contains_key(path) {
            locate::sweep_line(self.text, path)
        } else {
            locate::key_line(self.text, path)
        }
    }

    fn fail(&self, path: &str, message: String) -> Failure {
        let place = if self.swept.contains_key(path) {
            format!(" (swept: {})", super::sweep::describe(self.swept))
        } else {
            String::new()
        };
        (self.line(path), format!("{path}: {message}{place}"))
    }

    /// A failure of a value derived from several keys (Δt against t_c): tagged with the run's
    /// swept values whenever it has any, since one of them may be the cause.
    fn fail_derived(&self, path: &str, message: String) -> Failure {
        let place = if self.swept.is_empty() || self.swept.contains_key(path) {
            String::new()
        } else {
            format!(" (swept: {})", super::sweep::describe(self.swept))
        };
        let (line, m) = self.fail(path, message);
        (line, format!("{m}{place}"))
    }

    fn range(&self, path: &str, value: f64, ok: bool, allowed: &str) -> Result<(), Failure> {
        if ok && value.is_finite() {
            Ok(())
        } else {
            Err(self.fail(
                path,
                format!("{} is out of range; allowed: {allowed}", num(value)),
            ))
        }
    }

    fn one_of(&self, section: &str, keys: &[(&str, bool)], what: &str) -> Result<(), Failure> {
        let given: Vec<&str> = keys.iter().filter(|(_, g)| *g).map(|(k, _)| *k).collect();
        if given.len() == 1 {
            return Ok(());
        }
        let names: Vec<String> = keys.iter().map(|(k, _)| format!("{section}.{k}")).collect();
        let line = given.first().map_or_else(
            || locate::key_line(self.text, section),
            |k| self.line(&format!("{section}.{k}")),
        );
        Err((
            line,
            if given.is_empty() {
                format!("[{section}] needs {what}: one of {}", names.join(", "))
            } else {
                format!(
                    "[{section}] takes only one of {} (got {})",
                    names.join(", "),
                    given.join(" and ")
                )
            },
        ))
    }
}

/// Check a run and derive its time step and step count.
pub fn expand(
    spec: RunSpec,
    key: BTreeMap<String, toml::Value>,
    text: &str,
) -> Result<ExpandedRun, Failure> {
    let c = Checker { text, swept: &key };
    let experiment = spec.scene.experiment();
    experiment
        .check()
        .map_err(|e| c.fail(&format!("scene.{}", e.key), e.message))?;
    check_material_keys(&c, &spec.material)?;
    check_numerics(&c, &spec.numerics)?;
    check_run(&c, &spec.run)?;
    if let Some(a) = &spec.avalanches {
        check_avalanches(&c, a)?;
    }
    if spec.job.max_attempts == 0 {
        return Err(c.fail(
            "job.max_attempts",
            "0 is out of range; allowed: max_attempts >= 1".into(),
        ));
    }
    let common = spec.common();
    let tc = spec.contact_time().map_err(|e| material_failure(&c, e))?;
    let dt = common.dt.seconds(tc);
    let step_limit = check_step(&c, &spec, dt, tc)?;
    check_damping(&c, &spec, dt)?;
    let total_steps = total_steps(&c, &spec.run, dt, tc, experiment.strain_rate())?;
    if let (Some(a), Some(rate)) = (&spec.avalanches, experiment.strain_rate()) {
        // A run may end while the detector calibrates (its state is checkpointed and a longer
        // run continues it), but not before the detector has seen a single sample.
        let end = total_steps as f64 * dt * rate;
        if a.discard_strain >= end {
            return Err(c.fail(
                "avalanches.discard_strain",
                format!(
                    "{} is at or past the run's end at strain {}: the detector would see nothing; lower it or lengthen the run",
                    num(a.discard_strain),
                    num(end)
                ),
            ));
        }
    }
    Ok(ExpandedRun {
        key,
        spec,
        total_steps,
        dt,
        contact_time: tc,
        step_limit,
    })
}

/// Refuse a Δt above the integrator's limit for this kind of scene, in units of the shape's
/// contact time t_c* (t_c scaled by the particles' smallest dimension, which elongated
/// particles make shorter): a dense packing's measured [`Integrator::packing_step_limit`], or
/// t_c/5 for a single contact. Above it a run does not always blow up: it can end with
/// energies orders of magnitude off (Gear at 0.12 t_c on the Chapter 5 cell: mean E_k 1300
/// times the converged value). Returns the limit (s).
fn check_step(c: &Checker, spec: &RunSpec, dt: f64, tc: f64) -> Result<f64, Failure> {
    let experiment = spec.scene.experiment();
    let ratio = experiment
        .width_ratio(&spec.common())
        .map_err(|e| c.fail("scene.kind", e.to_string()))?;
    let shape_tc = tc * ratio;
    let integrator = spec.numerics.integrator;
    let limit = experiment.step_limit(integrator);
    let seconds = |i: Integrator| experiment.step_limit(i).fraction * shape_tc;
    if dt <= seconds(integrator) {
        return Ok(seconds(integrator));
    }
    let name = super::schema::integrator_name(integrator);
    let other = match integrator {
        Integrator::Gear5 if seconds(Integrator::VelocityVerlet) > seconds(integrator) => format!(
            ", or integrator = \"velocity_verlet\" (its limit is {} t_c* = {:.4e} s)",
            num(experiment.step_limit(Integrator::VelocityVerlet).fraction),
            seconds(Integrator::VelocityVerlet)
        ),
        _ => String::new(),
    };
    Err(c.fail_derived(
        dt_key(spec),
        format!(
            "Δt = {dt:.4e} s is {} t_c = {} t_c*, above {name}'s limit {} t_c* = {:.4e} s for {} (t_c = {tc:.4e} s for two mean particles; t_c* = {shape_tc:.4e} s, t_c scaled by the particles' smallest dimension, {:.3} of their size); use dt <= {:.4e} or dt_over_tc <= {}{other}",
            num(dt / tc),
            num(dt / shape_tc),
            num(limit.fraction),
            seconds(integrator),
            limit.basis,
            ratio,
            seconds(integrator),
            num(seconds(integrator) / tc),
        ),
    ))
}

/// The key that sets the time step: `numerics.dt` or `numerics.dt_over_tc`.
fn dt_key(spec: &RunSpec) -> &'static str {
    if spec.numerics.dt.is_some() {
        "numerics.dt"
    } else {
        "numerics.dt_over_tc"
    }
}

/// Refuse a damping the integrator cannot hold at this Δt: in a dense packing the contact
/// damping's fastest mode relaxes at about `DENSE_DAMPING_FACTOR` times ν, and above
/// `Integrator::damping_limit` in ν Δt the explicit stepper pumps energy in (Gear at ν_n Δt =
/// 0.035 ran the Chapter 5 cell 4000 times too hot and blew it up).
fn check_damping(c: &Checker, spec: &RunSpec, dt: f64) -> Result<(), Failure> {
    let (m, _) = spec.material().map_err(|e| material_failure(c, e))?;
    let integrator = spec.numerics.integrator;
    let name = super::schema::integrator_name(integrator);
    let contact = m.nu_n.max(m.nu_t);
    let rate = DENSE_DAMPING_FACTOR * contact + m.nu_b;
    let limit = integrator.damping_limit();
    if rate * dt <= limit {
        return Ok(());
    }
    let source = if spec.material.eps_n.is_some() {
        "material.eps_n/eps_t"
    } else {
        "material.nu_n/nu_t"
    };
    let other = match integrator {
        Integrator::Gear5 => format!(
            ", or integrator = \"velocity_verlet\" (its limit is {:.1} times Gear's)",
            Integrator::VelocityVerlet.damping_limit() / limit
        ),
        Integrator::VelocityVerlet => String::new(),
    };
    Err(c.fail_derived(
        dt_key(spec),
        format!(
            "Δt = {dt:.4e} s is too long for the damping with integrator = \"{name}\": a dense packing's fastest damped mode relaxes at about {DENSE_DAMPING_FACTOR} ν{} (ν = {contact:.4e} 1/s, the contact damping from {source}), and that rate times Δt, {:.4}, is above {:.4}, where {name}'s damping pumps energy in instead of taking it out; use dt <= {:.4e} s{other}, or less damping",
            if m.nu_b > 0.0 { " + ν_b" } else { "" },
            rate * dt,
            limit,
            limit / rate,
        ),
    ))
}

/// The material error of the engine at its job-file key.
fn material_failure(c: &Checker, e: MaterialError) -> Failure {
    let MaterialError::OutOfRange {
        name,
        value,
        allowed,
    } = e;
    let key = match name {
        "nu_b" => "background_damping",
        "mean mass" => "density",
        other => other,
    };
    c.fail(
        &format!("material.{key}"),
        format!("{} is out of range; allowed: {allowed}", num(value)),
    )
}

/// Which damping keys go together (the ranges are the engine's, checked by `Material::new`).
fn check_material_keys(c: &Checker, m: &MaterialSection) -> Result<(), Failure> {
    c.range(
        "material.density",
        m.density,
        m.density > 0.0,
        "density > 0 kg/m³",
    )?;
    c.range(
        "material.thickness",
        m.thickness,
        m.thickness > 0.0,
        "thickness > 0 m",
    )?;
    c.one_of(
        "material",
        &[("eps_n", m.eps_n.is_some()), ("nu_n", m.nu_n.is_some())],
        "a normal damping",
    )?;
    if m.eps_t.is_some() && m.nu_t_over_nu_n.is_some() {
        return Err(c.fail(
            "material.nu_t_over_nu_n",
            "give either eps_t or nu_t_over_nu_n, not both".into(),
        ));
    }
    if m.nu_n.is_some() && (m.eps_t.is_some() || m.nu_t_over_nu_n.is_some()) {
        return Err(c.fail(
            "material.nu_n",
            "with nu_n give the tangential damping as nu_t (1/s)".into(),
        ));
    }
    if m.eps_n.is_some() && m.nu_t.is_some() {
        return Err(c.fail(
            "material.nu_t",
            "with eps_n give the tangential damping as eps_t or nu_t_over_nu_n".into(),
        ));
    }
    Ok(())
}

fn check_numerics(c: &Checker, n: &NumericsSection) -> Result<(), Failure> {
    c.one_of(
        "numerics",
        &[
            ("dt", n.dt.is_some()),
            ("dt_over_tc", n.dt_over_tc.is_some()),
        ],
        "a time step",
    )?;
    if let Some(dt) = n.dt {
        c.range("numerics.dt", dt, dt > 0.0, "dt > 0 s")?;
    }
    if let Some(f) = n.dt_over_tc {
        c.range(
            "numerics.dt_over_tc",
            f,
            f > 0.0 && f <= 0.2,
            "0 < dt_over_tc <= 0.2 (t_c/5)",
        )?;
    }
    if let Some(f) = n.max_overlap_fraction {
        c.range(
            "numerics.max_overlap_fraction",
            f,
            f > 0.0 && f <= 1.0,
            "0 < max_overlap_fraction <= 1 (overlap area over the smaller particle's area)",
        )?;
    }
    if let Some(g) = n.max_energy_growth {
        c.range(
            "numerics.max_energy_growth",
            g,
            g > 0.0,
            "max_energy_growth > 0 (relative growth of the energy of an undriven scene)",
        )?;
    }
    if let Some(m) = n.max_step_error {
        c.range(
            "numerics.max_step_error",
            m,
            m > 0.0,
            "max_step_error > 0 (departure from 1 of E_k at Δt over E_k at Δt/2)",
        )?;
    }
    if let Some(w) = n.step_check_window {
        let every = n
            .step_check_every
            .unwrap_or(Limits::DEFAULT_STEP_CHECK_EVERY);
        c.range(
            "numerics.step_check_window",
            w as f64,
            w >= 1 && (every == 0 || w < every),
            "1 <= step_check_window < step_check_every (steps of the Δt check's window)",
        )?;
    }
    Ok(())
}

fn check_run(c: &Checker, r: &RunSection) -> Result<(), Failure> {
    c.one_of(
        "run",
        &[
            ("steps", r.steps.is_some()),
            ("time", r.time.is_some()),
            ("time_over_tc", r.time_over_tc.is_some()),
            ("strain", r.strain.is_some()),
        ],
        "a duration",
    )?;
    c.one_of(
        "run",
        &[
            ("sample_every", r.sample_every.is_some()),
            ("sample_every_tc", r.sample_every_tc.is_some()),
        ],
        "a sample interval",
    )?;
    if r.sample_every == Some(0) {
        return Err(c.fail(
            "run.sample_every",
            "0 is out of range; allowed: sample_every >= 1 step".into(),
        ));
    }
    if let Some(f) = r.sample_every_tc {
        c.range(
            "run.sample_every_tc",
            f,
            f > 0.0 && f.is_finite(),
            "sample_every_tc > 0 (contact times)",
        )?;
    }
    if r.threads == Some(0) {
        return Err(c.fail(
            "run.threads",
            "0 is out of range; allowed: threads >= 1, or no key to let the scheduler share \
             the cores"
                .into(),
        ));
    }
    match (r.checkpoint_every, r.checkpoint_minutes) {
        (None, None) => {
            return Err((
                locate::key_line(c.text, "run"),
                "[run] needs run.checkpoint_every (steps) or run.checkpoint_minutes (wall clock)"
                    .into(),
            ))
        }
        (Some(0), _) => {
            return Err(c.fail(
                "run.checkpoint_every",
                "0 is out of range; allowed: >= 1 step".into(),
            ))
        }
        (_, Some(x)) if !(x > 0.0 && x <= MAX_CHECKPOINT_MINUTES) => {
            return Err(c.fail(
                "run.checkpoint_minutes",
                format!("{x} is out of range; allowed: 0 < checkpoint_minutes <= {MAX_CHECKPOINT_MINUTES} (a year)"),
            ))
        }
        _ => {}
    }
    if r.frames_every == Some(0) {
        return Err(c.fail(
            "run.frames_every",
            "0 is out of range; allowed: frames_every >= 1 step (leave it out to keep no frames)"
                .into(),
        ));
    }
    if let Err(e) = polydem_model::observer::build_all(&r.observers) {
        return Err(c.fail("run.observers", e));
    }
    Ok(())
}

fn check_avalanches(
    c: &Checker,
    a: &polydem_model::observer::avalanches::AvalancheConfig,
) -> Result<(), Failure> {
    if a.every == Some(0) {
        return Err(c.fail(
            "avalanches.every",
            "0 is out of range; allowed: every >= 1 step".into(),
        ));
    }
    if let Some(t) = a.threshold {
        c.range("avalanches.threshold", t, t > 0.0, "threshold > 0 J")?;
    }
    if let Some(f) = a.threshold_factor {
        c.range(
            "avalanches.threshold_factor",
            f,
            f > 0.0,
            "threshold_factor > 0",
        )?;
    }
    c.range(
        "avalanches.calibrate_strain",
        a.calibrate_strain,
        a.calibrate_strain > 0.0,
        "calibrate_strain > 0",
    )?;
    c.range(
        "avalanches.discard_strain",
        a.discard_strain,
        a.discard_strain >= 0.0,
        "discard_strain >= 0",
    )
}

/// Steps of the run's duration, given as steps, simulated time or strain.
fn total_steps(
    c: &Checker,
    r: &RunSection,
    dt: f64,
    tc: f64,
    strain_rate: Option<f64>,
) -> Result<u64, Failure> {
    let time = r.time.or(r.time_over_tc.map(|f| f * tc));
    let time_key = if r.time.is_some() {
        "run.time"
    } else {
        "run.time_over_tc"
    };
    let total_steps = match (r.steps, time, r.strain) {
        (Some(s), _, _) if s > 0 => s,
        (None, Some(t), _) if t > 0.0 && t.is_finite() => (t / dt).ceil() as u64,
        (None, None, Some(g))
            if g > 0.0 && g.is_finite() && strain_rate.is_some_and(|r| r > 0.0) =>
        {
            (g / strain_rate.unwrap_or(1.0) / dt).ceil() as u64
        }
        (Some(_), _, _) => {
            return Err(c.fail("run.steps", "0 is out of range; allowed: steps >= 1".into()))
        }
        (None, Some(_), _) => {
            let given = r.time.or(r.time_over_tc).unwrap_or(0.0);
            return Err(c.fail(
                time_key,
                format!("{} is out of range; allowed: > 0", num(given)),
            ));
        }
        (None, None, _) => {
            let why = if strain_rate.is_some() {
                "needs strain > 0 and scene.shear_rate > 0"
            } else {
                "this experiment has no prescribed strain rate: give run.steps or run.time"
            };
            return Err(c.fail("run.strain", why.into()));
        }
    };
    if total_steps > MAX_STEPS {
        let key = match (r.steps, time) {
            (Some(_), _) => "run.steps",
            (None, Some(_)) => time_key,
            _ => "run.strain",
        };
        return Err(c.fail(
            key,
            format!("the run would take {total_steps} steps; allowed: at most {MAX_STEPS}"),
        ));
    }
    Ok(total_steps)
}
