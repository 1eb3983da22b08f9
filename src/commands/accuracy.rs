//! `polydem accuracy JOB.toml`: one run of the job at a ladder of Δt for each integrator ×
//! tangential model ([`crate::accuracy`]), printed as speed against error, recorded in
//! `accuracy_reports`/`accuracy_rows`, optionally written as CSV. Every option is checked
//! before anything runs or is written.

use crate::accuracy::{self, Horizon, Observable, Plan, Report};
use crate::cli::{AccuracyArgs, IntegratorName, Tangential};
use crate::experiment::BuildContext;
use crate::store::{AccuracyRecord, AccuracyRowRecord, Store};
use anyhow::Context;
use polydem_engine::contact::TangentialModel;
use polydem_engine::integrate::Integrator;
use std::fmt::Write as _;
use std::path::Path;

/// The plan the options describe (unchecked).
fn plan(args: &AccuracyArgs) -> Plan {
    let mut plan = Plan::new();
    if !args.dt_over_tc.is_empty() {
        plan.ladder = args.dt_over_tc.clone();
    }
    if let Some(r) = args.reference {
        plan.ladder.push(r);
    }
    if !args.integrators.is_empty() {
        plan.integrators = args
            .integrators
            .iter()
            .map(|i| match i {
                IntegratorName::Gear5 => Integrator::Gear5,
                IntegratorName::VelocityVerlet => Integrator::VelocityVerlet,
            })
            .collect();
    }
    if !args.models.is_empty() {
        plan.models = args
            .models
            .iter()
            .map(|m| match m {
                Tangential::Cundall => TangentialModel::Cundall,
                Tangential::Geometric => TangentialModel::Geometric,
            })
            .collect();
    }
    plan.horizon = match (args.steps, args.time, args.strain, args.horizon_tc) {
        (Some(n), ..) => Horizon::Steps(n),
        (_, Some(t), ..) => Horizon::Time(t),
        (_, _, Some(s), _) => Horizon::Strain(s),
        (.., Some(k)) => Horizon::ContactTimes(k),
        _ => plan.horizon,
    };
    plan.samples = args.samples;
    plan.trajectory_tc = args.trajectory_tc;
    plan.tol = args.tol;
    plan.floor = args.floor;
    plan.step_check = args.step_check;
    plan
}

/// `polydem accuracy`.
pub fn run(args: &AccuracyArgs) -> anyhow::Result<()> {
    let mut plan = plan(args).checked()?;
    if let Some(r) = args.reference {
        if plan.ladder.last() != Some(&r) {
            anyhow::bail!(
                "--reference {r}: it must be below every Δt/t_c of the ladder (smallest {})",
                plan.ladder.iter().copied().fold(f64::INFINITY, f64::min)
            );
        }
    }
    let job = crate::job::load(&args.job)?;
    let (index, run) = accuracy::select_run(&job, args.run, &args.select)
        .with_context(|| format!("{}: choosing the run", args.job.display()))?;
    plan.observables = args
        .observables
        .iter()
        .map(|name| Observable::parse(name, &run.spec))
        .collect::<Result<_, _>>()
        .with_context(|| format!("{}: {}", args.job.display(), describe_run(index, run)))?;
    let settings = plan.integrators.len() * plan.models.len() * plan.ladder.len();
    eprintln!(
        "{}: {}, {} settings ({} integrators × {} models × {} Δt), {}",
        args.job.display(),
        describe_run(index, run),
        settings,
        plan.integrators.len(),
        plan.models.len(),
        plan.ladder.len(),
        run.timestep()
    );
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let store = rt
        .block_on(Store::open(&args.db))
        .with_context(|| format!("opening the database {}", args.db.display()))?;
    let ctx = BuildContext {
        samples: Some(std::sync::Arc::new(
            crate::prepared::PreparedSamples::of_database(&args.db),
        )),
    };
    let report = accuracy::measure(run, &plan, &ctx, |row| {
        eprintln!(
            "  {:<26} dt/tc = {:<8.4} {:>9} steps {:>8.2} s{}",
            row.name(),
            row.dt_over_tc,
            row.steps,
            row.wall_seconds,
            row.blew_up
                .map(|s| format!("  blew up before step {s}"))
                .unwrap_or_default()
        );
    })
    .with_context(|| format!("{}: {}", args.job.display(), describe_run(index, run)))?;

    let mut out = super::output::Out::default();
    out.write(&table(&report));
    out.write(&verdict(&report));

    let (record, rows) = records(args, &job.name, index, run, &report);
    let id = rt
        .block_on(store.record_accuracy(&record, &rows))
        .with_context(|| format!("recording the report in {}", args.db.display()))?;
    rt.block_on(store.close());
    out.write(&format!(
        "recorded as accuracy report {id} in {} ({} rows)\n",
        args.db.display(),
        rows.len()
    ));
    if let Some(path) = &args.csv {
        write_csv(path, &rows)?;
        out.write(&format!("rows written to {}\n", path.display()));
    }
    out.finish()
}

fn describe_run(index: usize, run: &crate::job::ExpandedRun) -> String {
    if run.key.is_empty() {
        format!("run {index}")
    } else {
        format!("run {index} ({})", crate::job::sweep::describe(&run.key))
    }
}

/// A number in a table cell: 3 significant digits.
fn cell(e: Option<f64>) -> String {
    match e {
        Some(0.0) => "0".into(),
        Some(e) => format!("{e:.2e}"),
        None => "—".into(),
    }
}

/// The speed-vs-error table: one line per setting, fastest first within each Δt ladder.
pub fn table(report: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "horizon {:.4e} s = {:.1} t_c (t_c = {:.4e} s), {} particles, {} samples; trajectory at {:.1} t_c in grain sizes √⟨A⟩",
        report.horizon,
        report.horizon / report.contact_time,
        report.contact_time,
        report.particles,
        report.samples,
        report.trajectory_time / report.contact_time
    );
    let reference = &report.rows[report.reference];
    let _ = writeln!(
        s,
        "errors against the global reference {}@{:.4} (*); max_self against the smallest Δt of the same integrator+model; single-threaded wall time",
        reference.name(),
        reference.dt_over_tc
    );
    let mut head = format!(
        "{:<2}{:<26} {:>8} {:>8} {:>10} {:>9} {:>8} {:>10}",
        "", "setting", "dt/tc", "dt/tc*", "dt (s)", "steps", "wall s", "psteps/s"
    );
    let widths: Vec<usize> = report
        .observables
        .iter()
        .map(|o| o.name().len().max(8))
        .collect();
    for (o, w) in report.observables.iter().zip(&widths) {
        let _ = write!(head, " {:>w$}", o.name(), w = *w);
    }
    let _ = write!(head, " {:>8} {:>8}", "max", "max_self");
    let checked = report.rows.iter().any(|r| r.step_check.is_some());
    if checked {
        let _ = write!(head, " {:>8}", "dt_check");
    }
    let _ = writeln!(s, "{head}");
    for (k, r) in report.rows.iter().enumerate() {
        let mark = if k == report.reference {
            "*"
        } else if Some(k) == report.chosen {
            ">"
        } else if r.above_limit {
            "!"
        } else {
            ""
        };
        let _ = write!(
            s,
            "{:<2}{:<26} {:>8.4} {:>8.4} {:>10.3e} {:>9} {:>8.2} {:>10.3e}",
            mark,
            r.name(),
            r.dt_over_tc,
            r.dt_over_shape_tc,
            r.dt,
            r.steps,
            r.wall_seconds,
            r.particle_steps_per_s
        );
        for (e, w) in r.error.iter().zip(&widths) {
            let _ = write!(s, " {:>w$}", cell(*e), w = *w);
        }
        let _ = write!(
            s,
            " {:>8} {:>8}",
            cell(r.max_error()),
            cell(r.max_error_self())
        );
        if checked {
            let _ = write!(
                s,
                " {:>8}",
                r.step_check.map_or("—".into(), |x| format!("{x:.4}"))
            );
        }
        if let Some(step) = r.blew_up {
            let _ = write!(s, "  blew up before step {step}");
        }
        let _ = writeln!(s);
    }
    if report.rows.iter().any(|r| r.above_limit) {
        let _ = writeln!(
            s,
            "! above the integrator's step limit in t_c* (t_c scaled by the particles' smallest dimension), which polydem run refuses (docs/jobs.md): shown, never chosen"
        );
    }
    s
}

/// Which setting to use, or what to try when none meets the tolerance.
pub fn verdict(report: &Report) -> String {
    match report.chosen {
        Some(k) => {
            let r = &report.rows[k];
            format!(
                "fastest within tol {:e}: {} at dt/tc = {:.4} (dt = {:.4e} s, {:.3e} particle-steps/s, max error {}) — in a job file: integrator = \"{}\", tangential = \"{}\", dt_over_tc = {:.4} (>)\n",
                report.tol,
                r.name(),
                r.dt_over_tc,
                r.dt,
                r.particle_steps_per_s,
                cell(r.max_error()),
                accuracy::integrator_name(r.integrator),
                accuracy::model_name(r.model),
                r.dt_over_tc
            )
        }
        None => {
            let best = report
                .rows
                .iter()
                .enumerate()
                .filter(|(k, r)| *k != report.reference && r.max_error().is_some())
                .min_by(|(_, a), (_, b)| {
                    a.max_error()
                        .unwrap_or(f64::INFINITY)
                        .total_cmp(&b.max_error().unwrap_or(f64::INFINITY))
                });
            let smallest = report.rows[report.reference].dt_over_tc;
            let mut s = format!("no setting meets tol {:e}", report.tol);
            if let Some((_, r)) = best {
                let _ = write!(
                    s,
                    "; the closest is {} at dt/tc = {:.4} (max error {})",
                    r.name(),
                    r.dt_over_tc,
                    cell(r.max_error())
                );
            }
            let _ = writeln!(
                s,
                ". Try smaller steps (--dt-over-tc …,{:.4} with --reference {:.4}), drop an observable that does not converge over this horizon (a trajectory diverges chaotically: lower --trajectory-tc; run averages need a longer horizon), or a larger --tol",
                smallest,
                smallest / 2.0
            );
            s
        }
    }
}

/// The observable name of a setting's Δt check in `accuracy_rows` and the CSV: its value is
/// the ratio E_k(Δt)/E_k(Δt/2) farthest from 1.
const STEP_CHECK_ROW: &str = "dt_check";

fn records(
    args: &AccuracyArgs,
    job_name: &str,
    index: usize,
    run: &crate::job::ExpandedRun,
    report: &Report,
) -> (AccuracyRecord, Vec<AccuracyRowRecord>) {
    let reference = &report.rows[report.reference];
    let record = AccuracyRecord {
        job_path: args.job.display().to_string(),
        job_name: job_name.to_string(),
        run_index: index,
        swept: accuracy::swept_json(run),
        horizon: report.horizon,
        contact_time: report.contact_time,
        particles: report.particles,
        tol: report.tol,
        floor: report.floor,
        reference: format!("{}@{}", reference.name(), reference.dt_over_tc),
        chosen: report.chosen.map(|k| {
            let r = &report.rows[k];
            (
                accuracy::integrator_name(r.integrator).to_string(),
                accuracy::model_name(r.model).to_string(),
                r.dt_over_tc,
            )
        }),
    };
    let row = |r: &accuracy::Row, observable: &str, (value, error, error_self)| AccuracyRowRecord {
        integrator: accuracy::integrator_name(r.integrator).to_string(),
        model: accuracy::model_name(r.model).to_string(),
        dt_over_tc: r.dt_over_tc,
        dt: r.dt,
        steps: r.steps,
        wall_seconds: r.wall_seconds,
        particle_steps_per_s: r.particle_steps_per_s,
        observable: observable.to_string(),
        value,
        error,
        error_self,
    };
    let rows = report
        .rows
        .iter()
        .flat_map(|r| {
            let check = r
                .step_check
                .map(|ratio| row(r, STEP_CHECK_ROW, (Some(ratio), None, None)));
            report
                .observables
                .iter()
                .enumerate()
                .map(move |(k, o)| row(r, o.name(), (r.values[k], r.error[k], r.error_self[k])))
                .chain(check)
        })
        .collect();
    (record, rows)
}

/// Write the rows as CSV under a temporary name, renamed when complete.
fn write_csv(path: &Path, rows: &[AccuracyRowRecord]) -> anyhow::Result<()> {
    let opt = |v: Option<f64>| v.map(|x| format!("{x:e}")).unwrap_or_default();
    let mut text = String::from(
        "integrator,model,dt_over_tc,dt,steps,wall_seconds,particle_steps_per_s,observable,value,error,error_self\n",
    );
    for r in rows {
        let _ = writeln!(
            text,
            "{},{},{:e},{:e},{},{:e},{:e},{},{},{},{}",
            r.integrator,
            r.model,
            r.dt_over_tc,
            r.dt,
            r.steps,
            r.wall_seconds,
            r.particle_steps_per_s,
            r.observable,
            opt(r.value),
            opt(r.error),
            opt(r.error_self)
        );
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "accuracy.csv".into());
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, path))
        .with_context(|| format!("--csv {}: writing the rows", path.display()))
}
