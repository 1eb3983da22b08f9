//! `polydem analyze …`: statistics of the avalanche catalogue (thesis Chapter 5), per run and
//! pooled over a selection of runs, printed and recorded in `fits`.
//!
//! The selection (`--where`) is the user's SQL over the columns of the `catalogue` view. It is
//! evaluated on a read-only connection, like `polydem query`, so no selection can change the
//! database; only the fit results are then written, by the store.

use super::output::Out;
use crate::analysis::{failure, omori, power_law};
use crate::cli::{Analysis, AnalyzeArgs, QueryFormat, SelectArgs};
use crate::store::{QuerySink, Store};
use anyhow::Context;
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// One event as the analyses read it.
#[derive(Debug, Clone, Copy)]
struct Event {
    time: f64,
    energy: f64,
    strain: f64,
}

/// Events by run, in time order.
#[derive(Default)]
struct Events {
    by_run: BTreeMap<i64, Vec<Event>>,
    bad: Option<String>,
}

impl QuerySink for Events {
    fn columns(&mut self, _columns: &[String]) -> bool {
        true
    }

    fn row(&mut self, row: Vec<Value>) -> bool {
        match (
            row[0].as_i64(),
            row[1].as_f64(),
            row[2].as_f64(),
            row[3].as_f64(),
        ) {
            (Some(run), Some(time), Some(energy), Some(strain)) => {
                self.by_run.entry(run).or_default().push(Event {
                    time,
                    energy,
                    strain,
                });
                true
            }
            _ => {
                self.bad = Some(format!("unexpected catalogue row {row:?}"));
                false
            }
        }
    }
}

/// `polydem analyze`.
pub fn run(args: &AnalyzeArgs) -> anyhow::Result<()> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let select = args.analysis.select();
    rt.block_on(async {
        let store = Store::open(&select.db)
            .await
            .with_context(|| format!("opening the database {}", select.db.display()))?;
        let events = load(&store, select).await?;
        let results = match &args.analysis {
            Analysis::GutenbergRichter(a) => gutenberg_richter(&events, a.bins_per_decade),
            Analysis::Omori(a) => omori_fits(&events, a.time_scale),
            Analysis::FailureProbability(a) => {
                failure_probability(&store, &events, a.dgamma, a.bins).await?
            }
        };
        let name = args.analysis.name();
        let selection = select.r#where.clone().unwrap_or_default();
        for (run, result) in &results {
            store.record_fit(name, &selection, *run, result).await?;
        }
        store.close().await;
        print(&results, select.format)
    })
}

/// The selected events, read where nothing can write.
async fn load(store: &Store, select: &SelectArgs) -> anyhow::Result<Events> {
    let condition = select.r#where.as_deref().unwrap_or("1");
    let sql = format!(
        "SELECT run_id, start_time, released_energy, start_strain FROM catalogue \
         WHERE ({condition}) \
         ORDER BY run_id, start_step"
    );
    let mut events = Events::default();
    store.query_each(&sql, &mut events).await.map_err(|e| {
        anyhow::anyhow!(
            "--where {condition:?}: {e} (a selection is an SQL condition over the columns of \
             the catalogue view, e.g. \"lambda = 2.3 AND orientation = 'H'\")"
        )
    })?;
    if let Some(bad) = events.bad {
        anyhow::bail!("{bad}");
    }
    if events.by_run.is_empty() {
        anyhow::bail!("no avalanches match the selection (is [avalanches] set in the job?)");
    }
    Ok(events)
}

/// Per-run fits, then the pooled one (`None` run): key → JSON result.
type Results = Vec<(Option<i64>, Value)>;

fn per_run_and_pooled(events: &Events, fit: impl Fn(&[&[Event]]) -> Value) -> Results {
    let mut out: Results = events
        .by_run
        .iter()
        .map(|(run, e)| (Some(*run), fit(&[e.as_slice()])))
        .collect();
    if events.by_run.len() > 1 {
        let all: Vec<&[Event]> = events.by_run.values().map(Vec::as_slice).collect();
        out.push((None, fit(&all)));
    }
    out
}

fn gutenberg_richter(events: &Events, bins_per_decade: usize) -> Results {
    per_run_and_pooled(events, |runs| {
        let energies: Vec<f64> = runs
            .iter()
            .flat_map(|r| r.iter().map(|e| e.energy))
            .collect();
        let mut v = json!({ "events": energies.len() });
        match power_law::fit(&energies) {
            Ok(f) => {
                v["alpha"] = json!(f.alpha);
                v["alpha_se"] = json!(f.alpha_se);
                v["xmin"] = json!(f.xmin);
                v["n_tail"] = json!(f.n_tail);
                v["ks"] = json!(f.ks);
            }
            Err(e) => v["error"] = json!(e.to_string()),
        }
        let bins = power_law::log_binned(&energies, bins_per_decade);
        if let Some(line) = power_law::thesis_exponent(&bins) {
            v["c"] = json!(line.c);
            v["c_se"] = json!(line.c_se);
        }
        v["bins"] = bins
            .iter()
            .map(|b| json!([b.centre, b.count]))
            .collect::<Value>();
        v
    })
}

fn omori_fits(events: &Events, time_scale: f64) -> Results {
    per_run_and_pooled(events, |runs| {
        // Sequences never span two runs: each run's events are split on their own, and the
        // pooled fit uses all runs' waiting times.
        let mut waits = Vec::new();
        let mut sequences = 0;
        for r in runs {
            let pairs: Vec<(f64, f64)> = r.iter().map(|e| (e.time, e.energy)).collect();
            sequences += omori::sequences(&pairs).len();
            if let Ok(w) = omori::waiting_times(&pairs, time_scale) {
                waits.extend(w);
            }
        }
        let mut v =
            json!({ "sequences": sequences, "aftershocks": waits.len(), "time_scale": time_scale });
        // The distribution n(t) of the waiting times (the thesis's Fig. 5.9), on logarithmic
        // bins: [t, density, count] per bin; zero waiting times cannot be binned.
        v["distribution"] = power_law::log_binned(&waits, 5)
            .iter()
            .map(|b| json!([b.centre, b.density, b.count]))
            .collect::<Value>();
        match omori::fit_waiting_times(&waits, None) {
            Ok(f) => {
                v["p"] = json!(f.p);
                v["p_se"] = json!(f.p_se);
                v["c"] = json!(f.c);
            }
            Err(e) => v["error"] = json!(e.to_string()),
        }
        v
    })
}

/// One run's boundary series on equal strain increments: γ_k, τ_k = F_s/L, (F_s/F_n)_k.
struct Series {
    strain: Vec<f64>,
    stress: Vec<f64>,
    ratio: Vec<f64>,
}

/// Resample a run's samples (after its avalanche detector's transient) on increments `dgamma`
/// by linear interpolation.
async fn series(store: &Store, run_id: i64, dgamma: f64) -> anyhow::Result<Series> {
    use crate::quantity::Quantity;
    let spec = store.run(run_id).await?.spec()?;
    let experiment = spec.scene.experiment();
    let length = experiment
        .boundary_length()
        .ok_or_else(|| anyhow::anyhow!("run {run_id}: its experiment has no driving boundary"))?;
    let from = spec.avalanches.as_ref().map_or(0.0, |a| a.discard_strain);
    let points: Vec<(f64, f64, f64)> = store
        .samples(run_id)
        .await?
        .iter()
        .filter_map(|s| {
            Some((
                s.get(Quantity::Strain)?,
                s.get(Quantity::ShearForce)?,
                s.get(Quantity::NormalForce)?,
            ))
        })
        .filter(|p| p.0 >= from)
        .collect();
    let mut out = Series {
        strain: Vec::new(),
        stress: Vec::new(),
        ratio: Vec::new(),
    };
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return Ok(out);
    };
    let mut k = 0;
    let mut g = first.0;
    while g <= last.0 {
        while k + 1 < points.len() && points[k + 1].0 < g {
            k += 1;
        }
        let (a, b) = (points[k], points[(k + 1).min(points.len() - 1)]);
        let w = if b.0 > a.0 {
            (g - a.0) / (b.0 - a.0)
        } else {
            0.0
        };
        let fs = a.1 + w * (b.1 - a.1);
        let fn_ = a.2 + w * (b.2 - a.2);
        out.strain.push(g);
        out.stress.push(fs / length);
        out.ratio.push(if fn_ != 0.0 { fs / fn_ } else { 0.0 });
        g = first.0 + out.strain.len() as f64 * dgamma;
    }
    Ok(out)
}

/// P(A_E | Δτ/Δγ) and P(A_E | F_s/F_n) by Bayes (Eq. 5.4) on increments `dgamma`, per run and
/// pooled (the increments of all runs together), with the fitted log decay q (Sec. 5.6).
async fn failure_probability(
    store: &Store,
    events: &Events,
    dgamma: f64,
    bins: usize,
) -> anyhow::Result<Results> {
    let mut per_run = Vec::new();
    let (mut all_k, mut all_r, mut all_n) = (Vec::new(), Vec::new(), Vec::new());
    for (run, ev) in &events.by_run {
        let s = series(store, *run, dgamma).await?;
        let starts: Vec<f64> = ev.iter().map(|e| e.strain).collect();
        let parts = (|| {
            let k = failure::stiffness(&s.strain, &s.stress)?;
            let a = failure::attribute_events(&s.strain, &starts)?;
            Ok::<_, power_law::FitError>((k, a.per_increment, s.ratio[1..].to_vec()))
        })();
        match parts {
            Ok((k, n, r)) => {
                per_run.push((Some(*run), conditional_result(&k, &r, &n, bins)));
                all_k.extend(k);
                all_r.extend(r);
                all_n.extend(n);
            }
            Err(e) => per_run.push((Some(*run), json!({ "error": e.to_string() }))),
        }
    }
    if events.by_run.len() > 1 {
        per_run.push((None, conditional_result(&all_k, &all_r, &all_n, bins)));
    }
    Ok(per_run)
}

fn conditional_result(stiffness: &[f64], ratio: &[f64], counts: &[usize], bins: usize) -> Value {
    let mut v = json!({ "increments": counts.len(), "events": counts.iter().sum::<usize>() });
    for (name, x) in [("stiffness", stiffness), ("force_ratio", ratio)] {
        match failure::conditional(x, counts, &failure::Binning::Linear(bins)) {
            Ok(cp) => {
                v["p_event"] = json!(cp.p_event);
                if let Ok(fit) = failure::log_decay(&cp, 5) {
                    v[format!("q_{name}")] = json!(fit.q);
                    v[format!("q_{name}_se")] = json!(fit.q_se);
                }
                v[format!("bins_{name}")] = cp
                    .bins
                    .iter()
                    .map(|b| json!([b.centre, b.p_event_given, b.n_increments, b.n_events]))
                    .collect::<Value>();
            }
            Err(e) => v[format!("error_{name}")] = json!(e.to_string()),
        }
    }
    v
}

/// The printed fields, in order (those a result has).
const KEY_ORDER: [&str; 21] = [
    "events",
    "n_tail",
    "xmin",
    "alpha",
    "alpha_se",
    "ks",
    "c",
    "c_se",
    "sequences",
    "aftershocks",
    "p",
    "p_se",
    "time_scale",
    "increments",
    "p_event",
    "q_stiffness",
    "q_stiffness_se",
    "q_force_ratio",
    "q_force_ratio_se",
    "error",
    "run",
];

/// The scalar fields of each result, as a table, CSV or JSON.
fn print(results: &Results, format: QueryFormat) -> anyhow::Result<()> {
    let mut out = Out::default();
    let label =
        |run: &Option<i64>| run.map_or_else(|| "pooled".to_string(), |r| format!("run {r}"));
    match format {
        QueryFormat::Json => {
            let list: Vec<Value> = results
                .iter()
                .map(|(run, v)| {
                    let mut v = v.clone();
                    v["run"] = run.map_or(Value::Null, |r| json!(r));
                    v
                })
                .collect();
            out.write(&format!("{}\n", serde_json::to_string_pretty(&list)?));
        }
        QueryFormat::Csv | QueryFormat::Table => {
            let keys: Vec<&str> = KEY_ORDER
                .iter()
                .copied()
                .filter(|k| results.iter().any(|(_, v)| v.get(*k).is_some()))
                .collect();
            let cell = |v: &Value, k: &str| match v.get(k) {
                Some(Value::Number(n)) if n.is_f64() => {
                    format!("{:.4e}", n.as_f64().unwrap_or(0.0))
                }
                Some(Value::Number(n)) => n.to_string(),
                Some(Value::String(s)) => s.clone(),
                _ => String::new(),
            };
            let mut rows = vec![std::iter::once("selection".to_string())
                .chain(keys.iter().map(|k| k.to_string()))
                .collect::<Vec<_>>()];
            for (run, v) in results {
                rows.push(
                    std::iter::once(label(run))
                        .chain(keys.iter().map(|k| cell(v, k)))
                        .collect(),
                );
            }
            let csv = matches!(format, QueryFormat::Csv);
            let widths: Vec<usize> = (0..rows[0].len())
                .map(|i| rows.iter().map(|r| r[i].chars().count()).max().unwrap_or(0))
                .collect();
            for r in &rows {
                let line: Vec<String> = r
                    .iter()
                    .zip(&widths)
                    .enumerate()
                    .map(|(i, (c, &w))| match (csv, i) {
                        (true, _) => c.clone(),
                        (false, 0) => format!("{c:<w$}"),
                        (false, _) => format!("{c:>w$}"),
                    })
                    .collect();
                out.write(&format!("{}\n", line.join(if csv { "," } else { "  " })));
            }
        }
    }
    out.finish()
}
