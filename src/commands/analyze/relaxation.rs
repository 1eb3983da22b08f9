//! `polydem analyze relaxation`: the two-particle test of Sec. 6.2–6.3 read from the
//! `relaxation_runs` view and the `envelope` table, fitted per run, and summarised per model as
//! the admissible time step T_t (Eq. 6.3) and its geometric/Cundall ratio.

use crate::analysis::relaxation;
use crate::cli::RelaxationArgs;
use crate::store::Store;
use anyhow::Context;
use serde_json::Value;
use std::collections::BTreeMap;

/// One relaxation run as the analysis reads it.
pub(super) struct RelaxationRun {
    /// Its run id.
    pub(super) id: i64,
    /// The view's descriptive columns, as printed.
    pub(super) about: serde_json::Map<String, Value>,
    /// The model: every parameter but the time step.
    pub(super) group: String,
    /// Its tangential spring (`cundall` or `geometric`).
    pub(super) tangential: String,
    /// Δt / t_c.
    pub(super) dt_over_tc: f64,
    /// t_c (s).
    pub(super) contact_time: f64,
    /// The Δt → 0 limit of t_R (s), where known in closed form.
    pub(super) limit: Option<f64>,
    /// The maxima of its kinetic energy.
    pub(super) peaks: Vec<polydem_engine::measure::envelope::Peak>,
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
