//! `polydem analyze relaxation`: the two-particle test of Sec. 6.2–6.3 read from the
//! `relaxation_runs` view and the `envelope` table, fitted per run, and summarised per model as
//! the admissible time step T_t (Eq. 6.3) and its geometric/Cundall ratio.

use super::{Fit, Section};
use crate::analysis::relaxation;
use crate::cli::RelaxationArgs;
use crate::store::Store;
use anyhow::Context;
use polydem_engine::measure::envelope::DecayFit;
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// One relaxation run as the analysis reads it.
pub(super) struct RelaxationRun {
    id: i64,
    /// The view's descriptive columns, as printed.
    about: serde_json::Map<String, Value>,
    /// The model: every parameter but the time step.
    group: String,
    tangential: String,
    dt_over_tc: f64,
    contact_time: f64,
    /// The Δt → 0 limit of t_R (s), where known in closed form.
    limit: Option<f64>,
    peaks: Vec<polydem_engine::measure::envelope::Peak>,
}

/// A short name of a model (every parameter but Δt and the spring), e.g.
/// `disc thesis rot=0 gear5 kn=1e5 mu=500`.
fn model_label(about: &serde_json::Map<String, Value>) -> String {
    let text = |k: &str| match about.get(k) {
        Some(Value::String(s)) => s.clone(),
        Some(Value::Number(n)) => n
            .as_f64()
            .map_or_else(|| n.to_string(), crate::message::num),
        Some(Value::Bool(b)) => u8::from(*b).to_string(),
        _ => String::new(),
    };
    let shape = match about.get("sides") {
        Some(Value::Number(n)) => format!("{}{n}", text("shape")),
        _ => text("shape"),
    };
    format!(
        "{shape} {} rot={} {} kn={} mu={}",
        text("loading"),
        text("rotation"),
        text("integrator"),
        text("kn"),
        text("mu")
    )
}

/// Columns of `relaxation_runs` read, in order.
const RELAXATION_COLUMNS: [&str; 11] = [
    "run_id",
    "shape",
    "sides",
    "loading",
    "rotation",
    "tangential",
    "integrator",
    "kn",
    "mu",
    "dt",
    "status",
];

pub(super) fn check_args(a: &RelaxationArgs) -> anyhow::Result<()> {
    if !(a.from >= 0.0 && a.to > a.from && a.to.is_finite()) {
        anyhow::bail!(
            "--from {} --to {}: the fitted range must satisfy 0 <= from < to (e-folds of decay)",
            a.from,
            a.to
        );
    }
    if !(a.tolerance > 0.0 && a.tolerance < 1.0) {
        anyhow::bail!(
            "--tolerance {}: allowed 0 < tolerance < 1 (relative)",
            a.tolerance
        );
    }
    Ok(())
}

/// The selected runs with their envelopes, read where nothing can write; t_c and the Δt → 0
/// limit of each come from its stored parameters.
pub(super) async fn load(
    store: &Store,
    condition: Option<&str>,
) -> anyhow::Result<Vec<RelaxationRun>> {
    let condition = condition.unwrap_or("1");
    let rows = store
        .selected_relaxation_runs(Some(condition))
        .await
        .map_err(|e| {
            anyhow::anyhow!(
                "--where {condition:?}: {e} (a selection is an SQL condition over the columns of \
                 the relaxation_runs view: run_id, job_id, job, shape, sides, loading, rotation, \
                 tangential, integrator, kn, mu, dt_over_tc, dt, status; e.g. \"rotation = 0\")"
            )
        })?;
    if rows.is_empty() {
        anyhow::bail!("no relaxation runs match the selection --where {condition:?}");
    }
    let mut runs = Vec::new();
    for r in rows {
        runs.push(relaxation_run(store, &r).await?);
    }
    attach_envelopes(store, &mut runs).await?;
    Ok(runs)
}

/// One selected row of `relaxation_runs`: its parameters, t_c and limit from the stored spec.
async fn relaxation_run(
    store: &Store,
    r: &serde_json::Map<String, Value>,
) -> anyhow::Result<RelaxationRun> {
    let id = r
        .get("run_id")
        .and_then(Value::as_i64)
        .ok_or_else(|| anyhow::anyhow!("unexpected relaxation_runs row {r:?}"))?;
    let spec = store.run(id).await?.spec()?;
    let crate::experiment::SceneSpec::Relaxation(scene) = &spec.scene else {
        anyhow::bail!("run {id} is not a relaxation run");
    };
    let contact_time = spec
        .contact_time()
        .with_context(|| format!("run {id}: its contact time"))?;
    let cfg = scene.engine_config(&spec.common());
    let world = cfg
        .build()
        .with_context(|| format!("run {id}: rebuilding its two particles"))?;
    let limit = cfg.relaxation_limit(&world);
    let mut about = serde_json::Map::new();
    for name in RELAXATION_COLUMNS.iter().skip(1) {
        if *name != "dt" && *name != "status" {
            let v = r.get(*name).cloned().unwrap_or(Value::Null);
            about.insert(name.to_string(), v);
        }
    }
    if about.get("shape").and_then(Value::as_str) != Some("polygon") {
        about.insert("sides".into(), Value::Null);
    }
    let group = model_label(&about);
    let tangential = about
        .get("tangential")
        .and_then(Value::as_str)
        .unwrap_or("?")
        .to_string();
    about.insert(
        "status".into(),
        r.get("status").cloned().unwrap_or(Value::Null),
    );
    Ok(RelaxationRun {
        id,
        about,
        group,
        tangential,
        dt_over_tc: world.dt() / contact_time,
        contact_time,
        limit,
        peaks: Vec::new(),
    })
}

/// The E_k envelope peaks of each run, read in one query.
async fn attach_envelopes(store: &Store, runs: &mut [RelaxationRun]) -> anyhow::Result<()> {
    let ids: Vec<i64> = runs.iter().map(|r| r.id).collect();
    let mut by_run: BTreeMap<i64, Vec<polydem_engine::measure::envelope::Peak>> = BTreeMap::new();
    for p in store
        .envelopes(&ids)
        .await
        .context("reading the envelopes of the selected runs")?
    {
        by_run
            .entry(p.run_id)
            .or_default()
            .push(polydem_engine::measure::envelope::Peak {
                index: p.step,
                time: p.time,
                value: p.kinetic_energy,
            });
    }
    for r in runs {
        r.peaks = by_run.remove(&r.id).unwrap_or_default();
    }
    Ok(())
}

const RELAXATION_RUN_KEYS: [&str; 19] = [
    "shape",
    "sides",
    "loading",
    "rotation",
    "tangential",
    "integrator",
    "kn",
    "mu",
    "dt_over_tc",
    "t_r",
    "t_r_se",
    "limit",
    "error_vs_limit",
    "error_vs_reference",
    "points",
    "from_tc",
    "to_tc",
    "status",
    "error",
];

const RELAXATION_MODEL_KEYS: [&str; 15] = [
    "shape",
    "sides",
    "loading",
    "rotation",
    "tangential",
    "integrator",
    "kn",
    "mu",
    "runs",
    "smallest_dt_over_tc",
    "t_r_smallest_dt",
    "limit",
    "smallest_dt_vs_limit",
    "reference",
    "admissible_dt_over_tc",
];

const RELAXATION_RATIO_KEYS: [&str; 11] = [
    "shape",
    "sides",
    "loading",
    "rotation",
    "integrator",
    "kn",
    "mu",
    "cundall_admissible",
    "geometric_admissible",
    "ratio",
    "ratio_is_lower_bound",
];

/// A model: its group (the parameters but Δt and the spring) and its tangential spring.
type ModelKey = (String, String);

/// Per model: the reference t_R, the admissible step (if any) and the largest step run.
type Converged = BTreeMap<ModelKey, (f64, Option<f64>, f64)>;

/// Per run t_R (in t_c) and its errors; per model the admissible step; per model pair the
/// geometric/Cundall ratio of admissible steps.
pub(super) fn sections(
    runs: &[RelaxationRun],
    window: relaxation::FitWindow,
    tolerance: f64,
) -> Vec<Section> {
    let fits: Vec<Option<DecayFit>> = runs
        .iter()
        .map(|r| relaxation::relaxation_time(&r.peaks, r.contact_time, window))
        .collect();
    // Models: same parameters but Δt, in a fixed order.
    let mut models: BTreeMap<ModelKey, Vec<usize>> = BTreeMap::new();
    for (k, r) in runs.iter().enumerate() {
        models
            .entry((r.group.clone(), r.tangential.clone()))
            .or_default()
            .push(k);
    }
    let (model_fits, converged) = model_fits(runs, &fits, &models, tolerance);
    vec![
        Section {
            title: Some("relaxation time t_R (in t_c) of each run"),
            keys: &RELAXATION_RUN_KEYS,
            fits: run_fits(runs, &fits, &converged, window),
        },
        Section {
            title: Some("admissible time step per model: t_R within the tolerance of the reference (the closed-form limit, else t_R at the smallest step) from there down"),
            keys: &RELAXATION_MODEL_KEYS,
            fits: model_fits,
        },
        Section {
            title: Some("admissible step, geometric over Cundall"),
            keys: &RELAXATION_RATIO_KEYS,
            fits: ratio_fits(runs, &models, &converged),
        },
    ]
}

/// (Δt/t_c, t_R/t_c) of the members of a model whose envelope gave a fit.
fn points(runs: &[RelaxationRun], fits: &[Option<DecayFit>], members: &[usize]) -> Vec<(f64, f64)> {
    members
        .iter()
        .filter_map(|&k| Some((runs[k].dt_over_tc, fits[k]?.relaxation_time)))
        .collect()
}

/// Per group, whether the closed-form limit is its reference. The limit assumes a contact that
/// never slides: it is the reference of a group (both springs) only when some spring's t_R at
/// its smallest step reaches it; a group whose contact slid (μ small against the load) is
/// judged against its smallest step.
fn limit_holds<'a>(
    runs: &[RelaxationRun],
    fits: &[Option<DecayFit>],
    models: &'a BTreeMap<ModelKey, Vec<usize>>,
    tolerance: f64,
) -> BTreeMap<&'a String, bool> {
    let mut holds: BTreeMap<&String, bool> = BTreeMap::new();
    for ((group, _), members) in models {
        let pts = points(runs, fits, members);
        let first = &runs[members[0]];
        let reached = first.limit.is_some_and(|l| {
            pts.iter()
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .is_some_and(|&(_, t_r)| (t_r / (l / first.contact_time) - 1.0).abs() <= tolerance)
        });
        *holds.entry(group).or_default() |= reached;
    }
    holds
}

/// One row per model (its smallest step's t_R, the reference and the admissible step), and what
/// converged.
fn model_fits(
    runs: &[RelaxationRun],
    fits: &[Option<DecayFit>],
    models: &BTreeMap<ModelKey, Vec<usize>>,
    tolerance: f64,
) -> (Vec<Fit>, Converged) {
    let limit_holds = limit_holds(runs, fits, models, tolerance);
    let mut converged = Converged::new();
    let mut out = Vec::new();
    for (key, members) in models {
        let pts = points(runs, fits, members);
        let first = &runs[members[0]];
        let mut v = Value::Object(first.about.clone());
        v.as_object_mut().map(|o| o.remove("status"));
        v["runs"] = json!(members.len());
        let limit = first.limit.map(|l| l / first.contact_time);
        v["limit"] = json!(limit);
        if let Some(smallest) = pts.iter().map(|p| p.0).min_by(f64::total_cmp) {
            v["smallest_dt_over_tc"] = json!(smallest);
        }
        if let Some(&(_, t_r)) = pts.iter().min_by(|a, b| a.0.total_cmp(&b.0)) {
            v["t_r_smallest_dt"] = json!(t_r);
            if let Some(l) = limit {
                v["smallest_dt_vs_limit"] = json!(t_r / l - 1.0);
            }
        }
        let holds = limit_holds.get(&key.0).copied().unwrap_or(false);
        let limit = limit.filter(|_| holds);
        if let Some((reference, largest)) = relaxation::admissible_step(&pts, tolerance, limit) {
            v["reference"] = json!(if limit.is_some() {
                "limit"
            } else {
                "smallest_dt"
            });
            v["admissible_dt_over_tc"] = json!(largest);
            let max_dt = pts.iter().map(|p| p.0).fold(0.0, f64::max);
            converged.insert(key.clone(), (reference, largest, max_dt));
        }
        out.push(Fit {
            run: None,
            label: format!("{} {}", key.1, key.0),
            result: v,
        });
    }
    (out, converged)
}

/// One row per run: its t_R with the fit's span, and its error against the limit and against
/// its model's reference.
fn run_fits(
    runs: &[RelaxationRun],
    fits: &[Option<DecayFit>],
    converged: &Converged,
    window: relaxation::FitWindow,
) -> Vec<Fit> {
    runs.iter()
        .zip(fits)
        .map(|(r, fit)| {
            let mut v = Value::Object(r.about.clone());
            v["dt_over_tc"] = json!(r.dt_over_tc);
            let limit = r.limit.map(|l| l / r.contact_time);
            v["limit"] = json!(limit);
            match fit {
                Some(f) => {
                    v["t_r"] = json!(f.relaxation_time);
                    v["t_r_se"] = json!(f.relaxation_time_se);
                    v["points"] = json!(f.points);
                    v["from_tc"] = json!(f.span.0);
                    v["to_tc"] = json!(f.span.1);
                    if let Some(l) = limit {
                        v["error_vs_limit"] = json!(f.relaxation_time / l - 1.0);
                    }
                    if let Some((c, _, _)) = converged.get(&(r.group.clone(), r.tangential.clone()))
                    {
                        v["error_vs_reference"] = json!(f.relaxation_time / c - 1.0);
                    }
                }
                None => {
                    v["error"] = json!(format!(
                        "no decay between {} and {} e-folds in {} envelope peaks",
                        window.from,
                        window.to,
                        r.peaks.len()
                    ));
                }
            }
            Fit {
                run: Some(r.id),
                label: format!("run {}", r.id),
                result: v,
            }
        })
        .collect()
}

/// Per group with both springs converged: the geometric spring's admissible step over the
/// Cundall spring's.
fn ratio_fits(
    runs: &[RelaxationRun],
    models: &BTreeMap<ModelKey, Vec<usize>>,
    converged: &Converged,
) -> Vec<Fit> {
    let mut ratios = Vec::new();
    let groups: Vec<&String> = {
        let mut g: Vec<&String> = models.keys().map(|k| &k.0).collect();
        g.dedup();
        g
    };
    for g in groups {
        let get = |t: &str| converged.get(&(g.clone(), t.to_string()));
        if let (Some(&(_, Some(c), _)), Some(&(_, Some(g_step), g_max))) =
            (get("cundall"), get("geometric"))
        {
            let members = &models[&(g.clone(), "cundall".to_string())];
            let mut v = Value::Object(runs[members[0]].about.clone());
            if let Some(o) = v.as_object_mut() {
                o.remove("status");
                o.remove("tangential");
            }
            v["cundall_admissible"] = json!(c);
            v["geometric_admissible"] = json!(g_step);
            v["ratio"] = json!(g_step / c);
            // The geometric spring converged at the largest step run: the ratio is at least this.
            v["ratio_is_lower_bound"] = json!(g_step >= g_max);
            ratios.push(Fit {
                run: None,
                label: g.clone(),
                result: v,
            });
        }
    }
    ratios
}

/// t_R/t_c against Δt/t_c, one line per model and spring (the thesis's Fig. 6.3), with the
/// Δt → 0 limits as dashed lines where known.
pub(super) fn chart(runs: &[RelaxationRun], window: relaxation::FitWindow) -> crate::plot::Chart {
    let mut models: BTreeMap<(String, String), Vec<(f64, f64)>> = BTreeMap::new();
    let mut limits: BTreeMap<String, (f64, f64, f64)> = BTreeMap::new();
    for r in runs {
        if let Some(fit) = relaxation::relaxation_time(&r.peaks, r.contact_time, window) {
            models
                .entry((r.group.clone(), r.tangential.clone()))
                .or_default()
                .push((r.dt_over_tc, fit.relaxation_time));
        }
        if let Some(l) = r.limit {
            let e = limits.entry(r.group.clone()).or_insert((
                l / r.contact_time,
                r.dt_over_tc,
                r.dt_over_tc,
            ));
            e.1 = e.1.min(r.dt_over_tc);
            e.2 = e.2.max(r.dt_over_tc);
        }
    }
    let mut series: Vec<crate::plot::Series> = models
        .into_iter()
        .map(|((group, tangential), mut points)| {
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            crate::plot::Series::line(format!("{tangential}: {group}"), points)
        })
        .collect();
    // Models that share a limit (e.g. differing only in k_n, which scales out) share its line.
    let mut lines: Vec<(f64, f64, f64, usize)> = Vec::new();
    for (limit, lo, hi) in limits.into_values() {
        match lines.iter_mut().find(|l| (l.0 / limit - 1.0).abs() < 1e-9) {
            Some(l) => {
                l.1 = l.1.min(lo);
                l.2 = l.2.max(hi);
                l.3 += 1;
            }
            None => lines.push((limit, lo, hi, 1)),
        }
    }
    for (limit, lo, hi, models) in lines {
        series.push(crate::plot::Series::dashed(
            format!("limit Δt → 0: t_R = {limit:.2} t_c ({models} models)"),
            vec![(lo, limit), (hi, limit)],
        ));
    }
    crate::plot::Chart {
        title: "relaxation time against time step".into(),
        x_label: "Δt / t_c".into(),
        y_label: "t_R / t_c".into(),
        log_x: true,
        log_y: false,
        equal_axes: false,
        legend: crate::plot::Legend::LowerLeft,
        series,
    }
}
