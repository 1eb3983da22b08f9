//! What `polydem report chapter6` and `polydem analyze relaxation` read of the two-particle
//! relaxation test (Secs. 6.2–6.3): the runs of the `relaxation_runs` view with their
//! parameters, t_c and Δt → 0 limit from the stored spec, their E_k envelope peaks and the
//! engine time each took.

use crate::store::Store;
use anyhow::Context;
use serde_json::Value;
use std::collections::BTreeMap;

/// One relaxation run as the analysis reads it.
pub struct RelaxationRun {
    /// Its run id.
    pub id: i64,
    /// The view's descriptive columns, as printed.
    pub about: serde_json::Map<String, Value>,
    /// The model: every parameter but the time step.
    pub group: String,
    /// Its tangential spring (`cundall` or `geometric`).
    pub tangential: String,
    /// Δt / t_c.
    pub dt_over_tc: f64,
    /// t_c (s).
    pub contact_time: f64,
    /// The Δt → 0 limit of t_R (s), where known in closed form.
    pub limit: Option<f64>,
    /// The maxima of its kinetic energy.
    pub peaks: Vec<polydem_engine::measure::envelope::Peak>,
    /// The engine's seconds per step over its recorded attempts, where recorded.
    pub engine_seconds_per_step: Option<f64>,
    /// Wall seconds of its attempts' step loops and the engine's seconds within them, where
    /// recorded.
    pub wall_seconds: Option<(f64, f64)>,
    /// The relative shortening of t_R per unit Δt/t_c that the Cundall spring's increment
    /// predicts, k_t t_c/(2 m_r ν_t) with m_r = m_j (i is fixed; Sec. 6.2): the damping k_t Δt/2
    /// it adds to m_r ν_t. `None` without tangential damping.
    pub cundall_slope: Option<f64>,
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

/// The selected runs with their envelopes, read where nothing can write; t_c and the Δt → 0
/// limit of each come from its stored parameters.
pub async fn load(store: &Store, condition: Option<&str>) -> anyhow::Result<Vec<RelaxationRun>> {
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
    let ids: Vec<i64> = runs.iter().map(|r| r.id).collect();
    let times = store
        .engine_time(&ids)
        .await
        .context("reading the time use of the selected runs")?;
    for t in times {
        if let Some(r) = runs.iter_mut().find(|r| r.id == t.run_id) {
            r.engine_seconds_per_step = Some(t.seconds / t.steps as f64);
            r.wall_seconds = Some((t.wall_seconds, t.seconds));
        }
    }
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
    let material = world.material();
    let cundall_slope = (material.nu_t > 0.0)
        .then(|| material.kt * contact_time / (2.0 * world.bodies().mass(1) * material.nu_t));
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
        engine_seconds_per_step: None,
        wall_seconds: None,
        cundall_slope,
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
