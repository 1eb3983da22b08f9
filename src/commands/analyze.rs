//! `polydem analyze …`: statistics of the avalanche catalogue (thesis Chapter 5) and of packings
//! under large deformation (Chapter 3), per run and pooled over a selection of runs, printed and
//! recorded in `fits`.
//!
//! The selection (`--where`) is the user's SQL over the columns of the `catalogue` view (the
//! avalanche analyses), of the `packing_runs` view (critical state, Mohr–Coulomb) or of the
//! `relaxation_runs` view (the two-particle time-step study of Chapter 6). It is
//! evaluated on a read-only connection, like `polydem query`, so no selection can change the
//! database; only the fit results are then written, by the store.

mod relaxation;

use super::output::Out;
use crate::analysis::critical_state::{self, FabricMeasure, Steadiness, SteadyRule, Tested};
use crate::analysis::mohr_coulomb::{self, Circle};
use crate::analysis::{failure, omori, power_law};
use crate::cli::{Analysis, AnalyzeArgs, QueryFormat};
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
    let analysis = &args.analysis;
    let db = analysis.db();
    let rule = match analysis {
        Analysis::CriticalState(a) => SteadyRule {
            min_span: a.window,
            tolerance: a.tolerance,
            ..SteadyRule::default()
        },
        _ => SteadyRule::default(),
    };
    check_rule(&rule)?;
    if let Analysis::Relaxation(a) = analysis {
        relaxation::check_args(a)?;
    }
    rt.block_on(async {
        let store = Store::open(db)
            .await
            .with_context(|| format!("opening the database {}", db.display()))?;
        let condition = analysis.condition();
        let mut chart = None;
        let sections = match analysis {
            Analysis::GutenbergRichter(a) => {
                let events = load(&store, condition).await?;
                chart = Some(vec![gutenberg_richter_chart(&events, a.bins_per_decade)]);
                catalogue_section(gutenberg_richter(&events, a.bins_per_decade))
            }
            Analysis::Omori(a) => {
                let events = load(&store, condition).await?;
                chart = Some(vec![omori_chart(&events, a.time_scale)]);
                catalogue_section(omori_fits(&events, a.time_scale))
            }
            Analysis::FailureProbability(a) => {
                let events = load(&store, condition).await?;
                catalogue_section(failure_probability(&store, &events, a.dgamma, a.bins).await?)
            }
            Analysis::CriticalState(_) => {
                let runs = load_packing(&store, condition).await?;
                let sections = critical_state_fits(&runs, &rule);
                if analysis.plot().is_some() {
                    chart = Some(critical_state_chart(&runs, &sections)?);
                }
                sections
            }
            Analysis::MohrCoulomb(_) => {
                let runs = load_packing(&store, condition).await?;
                mohr_coulomb_fits(&runs)
            }
            Analysis::Relaxation(a) => {
                let window = crate::analysis::relaxation::FitWindow {
                    from: a.from,
                    to: a.to,
                };
                let runs = relaxation::load(&store, condition).await?;
                chart = Some(vec![relaxation::chart(&runs, window)]);
                relaxation::sections(&runs, window, a.tolerance)
            }
        };
        if let Some(path) = analysis.plot() {
            let chart = chart.with_context(|| {
                format!(
                    "--plot: analyze {} has no chart yet; gutenberg-richter, omori, critical-state and relaxation have",
                    analysis.name()
                )
            })?;
            let width = 900 * chart.len() as u32;
            super::plot::write_chart(&chart, (width, 600), path)?;
        }
        let name = analysis.name();
        let selection = condition.unwrap_or_default();
        for section in &sections {
            for fit in &section.fits {
                store
                    .record_fit(name, selection, fit.run, &fit.result)
                    .await?;
            }
        }
        store.close().await;
        print(&sections, analysis.format())
    })
}

/// The selected events, read where nothing can write.
async fn load(store: &Store, condition: Option<&str>) -> anyhow::Result<Events> {
    let condition = condition.unwrap_or("1");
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
        let gr = power_law::gutenberg_richter(&energies, bins_per_decade, GOF_SAMPLES, 1);
        let mut v = json!({ "events": gr.n, "decades": gr.decades });
        match &gr.fit {
            Some(f) => {
                v["alpha"] = json!(f.alpha);
                v["alpha_se"] = json!(f.alpha_se);
                v["xmin"] = json!(f.xmin);
                v["n_tail"] = json!(f.n_tail);
                v["ks"] = json!(f.ks);
            }
            None => {
                if let Err(e) = power_law::fit(&energies) {
                    v["error"] = json!(e.to_string());
                }
            }
        }
        if let Some(p) = gr.gof_p {
            v["gof_p"] = json!(p);
        }
        if let Some(l) = &gr.lognormal {
            v["lognormal_ratio"] = json!(l.ratio);
            v["lognormal_p"] = json!(l.p);
        }
        if let Some(line) = &gr.c_all {
            v["c"] = json!(line.c);
            v["c_se"] = json!(line.c_se);
        }
        if let Some(line) = &gr.c_tail {
            v["c_tail"] = json!(line.c);
            v["c_tail_se"] = json!(line.c_se);
        }
        v["bins"] = gr
            .bins
            .iter()
            .map(|b| json!([b.centre, b.count]))
            .collect::<Value>();
        v
    })
}

/// Bootstrap samples of the power law's goodness of fit (Clauset et al. 2009: 200 give its
/// p-value to about ±0.03).
const GOF_SAMPLES: usize = 200;

/// The (bin centre, density) points of the non-empty logarithmic bins.
fn densities(bins: &[power_law::Bin]) -> Vec<(f64, f64)> {
    bins.iter()
        .filter(|b| b.count > 0)
        .map(|b| (b.centre, b.density))
        .collect()
}

/// The log-binned density of released energies per run (and pooled), markers on log–log axes,
/// with the maximum-likelihood power law p(E) ∝ E^−α above x_min as a dashed line (Fig. 5.7).
fn gutenberg_richter_chart(events: &Events, bins_per_decade: usize) -> crate::plot::Chart {
    let mut groups: Vec<(String, Vec<f64>)> = events
        .by_run
        .iter()
        .map(|(run, e)| (format!("run {run}"), e.iter().map(|e| e.energy).collect()))
        .collect();
    if groups.len() > 1 {
        let all = groups.iter().flat_map(|g| g.1.iter().copied()).collect();
        groups.push(("pooled".into(), all));
    }
    let mut series = Vec::new();
    for (group, (label, energies)) in groups.into_iter().enumerate() {
        let bins = power_law::log_binned(&energies, bins_per_decade);
        let n = energies.len() as f64;
        series.push(
            crate::plot::Series::markers(
                format!("{label} ({} events)", energies.len()),
                densities(&bins),
            )
            .coloured(crate::plot::Colour::Palette(group)),
        );
        if let Ok(f) = power_law::fit(&energies) {
            // Normalised on the tail: p(E) = (n_tail / n) (α − 1)/x_min (E/x_min)^−α.
            let emax = energies.iter().copied().fold(f.xmin, f64::max);
            let p = |e: f64| {
                f.n_tail as f64 / n * (f.alpha - 1.0) / f.xmin * (e / f.xmin).powf(-f.alpha)
            };
            series.push(
                crate::plot::Series::dashed(
                    format!("{label}: α = {:.2} ± {:.2}", f.alpha, f.alpha_se),
                    vec![(f.xmin, p(f.xmin)), (emax, p(emax))],
                )
                .coloured(crate::plot::Colour::Palette(group)),
            );
        }
    }
    crate::plot::Chart {
        title: "Gutenberg–Richter distribution of avalanche energies".into(),
        x_label: "released energy E_r (J)".into(),
        y_label: "probability density (1/J)".into(),
        log_x: true,
        log_y: true,
        equal_axes: false,
        legend: crate::plot::Legend::UpperRight,
        series,
    }
}

/// The distribution n(t) of aftershock waiting times per run (and pooled) on log–log axes, the
/// fitted exponent p of n(t) = c/(1+t)^p (Fig. 5.9) in each legend entry.
fn omori_chart(events: &Events, time_scale: f64) -> crate::plot::Chart {
    let mut groups: Vec<(String, Vec<f64>)> = Vec::new();
    for (run, e) in &events.by_run {
        let pairs: Vec<(f64, f64)> = e.iter().map(|e| (e.time, e.energy)).collect();
        groups.push((
            format!("run {run}"),
            omori::waiting_times(&pairs, time_scale).unwrap_or_default(),
        ));
    }
    if groups.len() > 1 {
        let all = groups.iter().flat_map(|g| g.1.iter().copied()).collect();
        groups.push(("pooled".into(), all));
    }
    let mut series = Vec::new();
    for (label, waits) in groups {
        let bins = power_law::log_binned(&waits, 5);
        series.push(crate::plot::Series::markers(
            format!("{label} ({} aftershocks)", waits.len()),
            densities(&bins),
        ));
        // The fit's p goes in the legend; its curve is not drawn, because c belongs to the
        // fit's own normalisation, not to this density.
        if let (Ok(f), Some(last)) = (omori::fit_waiting_times(&waits, None), series.last_mut()) {
            last.label = format!("{} p = {:.2} ± {:.2}", last.label, f.p, f.p_se);
        }
    }
    crate::plot::Chart {
        title: "Omori law: aftershock waiting times".into(),
        x_label: format!("waiting time t / {time_scale} s"),
        y_label: "n(t)".into(),
        log_x: true,
        log_y: true,
        equal_axes: false,
        legend: crate::plot::Legend::UpperRight,
        series,
    }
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
    let strain: Vec<f64> = points.iter().map(|p| p.0).collect();
    let fs: Vec<f64> = points.iter().map(|p| p.1).collect();
    let fn_: Vec<f64> = points.iter().map(|p| p.2).collect();
    let (strain, on_grid) = failure::resample(&strain, &[&fs, &fn_], dgamma);
    let (fs, fn_) = (&on_grid[0], &on_grid[1]);
    Ok(Series {
        stress: fs.iter().map(|f| f / length).collect(),
        ratio: fs
            .iter()
            .zip(fn_)
            .map(|(s, n)| if *n != 0.0 { s / n } else { 0.0 })
            .collect(),
        strain,
    })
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
const KEY_ORDER: [&str; 27] = [
    "events",
    "decades",
    "n_tail",
    "xmin",
    "alpha",
    "alpha_se",
    "ks",
    "gof_p",
    "lognormal_ratio",
    "lognormal_p",
    "c",
    "c_se",
    "c_tail",
    "c_tail_se",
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

/// Results of one kind, printed as one table: their fields in `keys` order (those any result
/// has), a row per fit labelled `label`.
struct Section {
    /// Printed above the table (table format only), if any.
    title: Option<&'static str>,
    /// Printed fields, in order.
    keys: &'static [&'static str],
    /// The fits.
    fits: Vec<Fit>,
}

/// One fit: its run (`None` for a fit over several runs), its row label and its result.
struct Fit {
    run: Option<i64>,
    label: String,
    result: Value,
}

/// The avalanche analyses' results as one untitled section: "run N" rows, then "pooled".
fn catalogue_section(results: Results) -> Vec<Section> {
    vec![Section {
        title: None,
        keys: &KEY_ORDER,
        fits: results
            .into_iter()
            .map(|(run, result)| Fit {
                run,
                label: run.map_or_else(|| "pooled".to_string(), |r| format!("run {r}")),
                result,
            })
            .collect(),
    }]
}

/// The scalar fields of each result, as tables (one per section, separated by a blank line),
/// CSV (one table over the fields of every section) or JSON (an array of the results, each
/// with its `run` and, for the packing analyses, its `label`).
fn print(sections: &[Section], format: QueryFormat) -> anyhow::Result<()> {
    let mut out = Out::default();
    let labelled = sections.iter().any(|s| s.title.is_some());
    match format {
        QueryFormat::Json => {
            let list: Vec<Value> = sections
                .iter()
                .flat_map(|s| &s.fits)
                .map(|f| {
                    let mut v = f.result.clone();
                    v["run"] = f.run.map_or(Value::Null, |r| json!(r));
                    if labelled {
                        v["label"] = json!(f.label);
                    }
                    v
                })
                .collect();
            out.write(&format!("{}\n", serde_json::to_string_pretty(&list)?));
        }
        QueryFormat::Csv => {
            let mut keys: Vec<&str> = Vec::new();
            for s in sections {
                for k in s.keys {
                    if !keys.contains(k) && s.fits.iter().any(|f| has(&f.result, k)) {
                        keys.push(k);
                    }
                }
            }
            let fits: Vec<&Fit> = sections.iter().flat_map(|s| &s.fits).collect();
            for line in rows(&keys, &fits, true) {
                out.write(&line);
            }
        }
        QueryFormat::Table => {
            for (i, s) in sections.iter().enumerate() {
                let keys: Vec<&str> = s
                    .keys
                    .iter()
                    .copied()
                    .filter(|k| s.fits.iter().any(|f| has(&f.result, k)))
                    .collect();
                if i > 0 {
                    out.write("\n");
                }
                if let Some(title) = s.title {
                    out.write(&format!("{title}\n"));
                }
                let fits: Vec<&Fit> = s.fits.iter().collect();
                for line in rows(&keys, &fits, false) {
                    out.write(&line);
                }
            }
        }
    }
    out.finish()
}

/// Whether a result has a (non-null) value for `key`.
fn has(result: &Value, key: &str) -> bool {
    result.get(key).is_some_and(|v| !v.is_null())
}

/// Header and rows of a table of `keys` (aligned, or comma-separated for CSV).
fn rows(keys: &[&str], fits: &[&Fit], csv: bool) -> Vec<String> {
    let cell = |v: &Value, k: &str| match v.get(k) {
        Some(Value::Number(n)) if n.is_f64() => {
            format!("{:.4e}", n.as_f64().unwrap_or(0.0))
        }
        Some(Value::Number(n)) => n.to_string(),
        Some(Value::String(s)) => s.clone(),
        Some(Value::Bool(b)) => b.to_string(),
        _ => String::new(),
    };
    let mut table = vec![std::iter::once("selection".to_string())
        .chain(keys.iter().map(|k| k.to_string()))
        .collect::<Vec<_>>()];
    for f in fits {
        table.push(
            std::iter::once(f.label.clone())
                .chain(keys.iter().map(|k| cell(&f.result, k)))
                .collect(),
        );
    }
    let widths: Vec<usize> = (0..table[0].len())
        .map(|i| {
            table
                .iter()
                .map(|r| r[i].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    table
        .iter()
        .map(|r| {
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
            format!("{}\n", line.join(if csv { "," } else { "  " }))
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Packings: critical state (Sec. 3.3.1) and Mohr–Coulomb (Sec. 3.3.3).

/// The protocol phase of the test itself (`Quantity::Phase`: 0 gravity, 1 compression,
/// 2 relaxation, 3 the test). Samples of the other phases (the preparation) are not analysed;
/// samples without a phase (an experiment with one phase) are.
const TEST_PHASE: i64 = 3;

/// The `samples` columns the packing analyses read, in the order of [`Row`].
const PACKING_COLUMNS: &str = "run_id, strain, void_ratio, mean_stress, deviatoric_stress, \
                               sin_phi, coordination, fabric_xx, fabric_yy, fabric_xy, sigma_1, \
                               sigma_2";

/// One sample of the test phase, as the packing analyses read it (NULL → `None`).
#[derive(Debug, Clone, Copy, Default)]
struct Row {
    strain: Option<f64>,
    e: Option<f64>,
    p: Option<f64>,
    q: Option<f64>,
    sin_phi: Option<f64>,
    z: Option<f64>,
    fxx: Option<f64>,
    fyy: Option<f64>,
    fxy: Option<f64>,
    sigma_1: Option<f64>,
    sigma_2: Option<f64>,
}

impl Row {
    /// sin φ as sampled, else q/(2p′) = (σ₁ − σ₂)/(σ₁ + σ₂).
    fn sin_phi(&self) -> Option<f64> {
        self.sin_phi.or(match (self.p, self.q) {
            (Some(p), Some(q)) if p > 0.0 => Some(q / (2.0 * p)),
            _ => None,
        })
    }
}

/// A selected run with its parameters from `packing_runs` and its test-phase samples.
#[derive(Debug, Clone)]
struct PackingRun {
    id: i64,
    kind: Option<String>,
    p0: Option<f64>,
    p0_source: Option<String>,
    mu: Option<f64>,
    protocol: Option<String>,
    status: Option<String>,
    rows: Vec<Row>,
}

impl PackingRun {
    /// The parameters every result of the run carries.
    fn describe(&self) -> Value {
        json!({
            "kind": self.kind,
            "p0": self.p0,
            "p0_source": self.p0_source,
            "mu": self.mu,
            "protocol": self.protocol,
            "status": self.status,
        })
    }

    /// The thesis's deviatoric fabric for the run's kind: F₁₁ − F₂₂ of a biaxial test, the
    /// difference of the principal values otherwise.
    fn fabric_measure(&self) -> FabricMeasure {
        match self.kind.as_deref() {
            Some("biaxial") => FabricMeasure::Axial,
            _ => FabricMeasure::Principal,
        }
    }
}

/// Test-phase samples by run.
#[derive(Default)]
struct Samples {
    by_run: BTreeMap<i64, Vec<Row>>,
    bad: Option<String>,
}

impl QuerySink for Samples {
    fn columns(&mut self, _columns: &[String]) -> bool {
        true
    }

    fn row(&mut self, row: Vec<Value>) -> bool {
        let Some(run) = row.first().and_then(Value::as_i64) else {
            self.bad = Some(format!("unexpected samples row {row:?}"));
            return false;
        };
        let f = |i: usize| row.get(i).and_then(Value::as_f64);
        self.by_run.entry(run).or_default().push(Row {
            strain: f(1),
            e: f(2),
            p: f(3),
            q: f(4),
            sin_phi: f(5),
            z: f(6),
            fxx: f(7),
            fyy: f(8),
            fxy: f(9),
            sigma_1: f(10),
            sigma_2: f(11),
        });
        true
    }
}

/// The selected runs with their test-phase samples, read where nothing can write.
async fn load_packing(store: &Store, condition: Option<&str>) -> anyhow::Result<Vec<PackingRun>> {
    let condition = condition.unwrap_or("1");
    let sql = format!(
        "SELECT run_id, kind, p0, p0_source, mu, protocol, status FROM packing_runs \
         WHERE ({condition}) ORDER BY run_id"
    );
    let (_, rows) = store.query(&sql).await.map_err(|e| {
        anyhow::anyhow!(
            "--where {condition:?}: {e} (a selection is an SQL condition over the columns of \
             the packing_runs view: run_id, job_id, job, kind, p0, p0_source, mu, lambda, axis, \
             random_rotation, protocol, seed, status; e.g. \"mu = 0.5 AND protocol = 'dense'\")"
        )
    })?;
    let text = |v: &Value| v.as_str().map(str::to_string);
    let mut runs: Vec<PackingRun> = rows
        .iter()
        .map(|r| {
            Ok(PackingRun {
                id: r
                    .first()
                    .and_then(Value::as_i64)
                    .ok_or_else(|| anyhow::anyhow!("unexpected packing_runs row {r:?}"))?,
                kind: text(&r[1]),
                p0: r[2].as_f64(),
                p0_source: text(&r[3]),
                mu: r[4].as_f64(),
                protocol: text(&r[5]),
                status: text(&r[6]),
                rows: Vec::new(),
            })
        })
        .collect::<anyhow::Result<_>>()?;
    if runs.is_empty() {
        anyhow::bail!("no runs match the selection --where {condition:?}");
    }
    // The ids come from the database (integers), so they are safe to splice.
    let ids: Vec<String> = runs.iter().map(|r| r.id.to_string()).collect();
    let sql = format!(
        "SELECT {PACKING_COLUMNS} FROM samples WHERE run_id IN ({}) \
         AND (phase IS NULL OR phase = {TEST_PHASE}) ORDER BY run_id, step",
        ids.join(", ")
    );
    let mut samples = Samples::default();
    store
        .query_each(&sql, &mut samples)
        .await
        .context("reading the samples of the selected runs")?;
    if let Some(bad) = samples.bad {
        anyhow::bail!("{bad}");
    }
    for r in &mut runs {
        r.rows = samples.by_run.remove(&r.id).unwrap_or_default();
    }
    Ok(runs)
}

/// Refuse a bad `--tolerance` or `--window` before reading anything.
fn check_rule(rule: &SteadyRule) -> anyhow::Result<()> {
    if !(rule.min_span.is_finite() && rule.min_span > 0.0) {
        anyhow::bail!(
            "--window {}: the window is a strain span > 0 (e.g. 0.05)",
            rule.min_span
        );
    }
    if !(rule.tolerance.is_finite() && rule.tolerance >= 0.0) {
        anyhow::bail!(
            "--tolerance {}: the tolerance is a number of fluctuations >= 0 (e.g. 2)",
            rule.tolerance
        );
    }
    Ok(())
}

/// Mean and standard deviation of `values` as `name` and `name_sd` in `v`.
fn put_stat(v: &mut Value, name: &str, values: &[f64]) {
    if let Some((mean, sd)) = critical_state::mean_sd(values) {
        v[name] = json!(mean);
        v[format!("{name}_sd")] = json!(sd);
    }
}

/// A drift report as JSON.
fn drift_json(d: &critical_state::Drift) -> Value {
    json!({
        "series": d.name,
        "drift": d.drift,
        "offset": d.offset,
        "fluctuation": d.fluctuation,
        "allowed": d.allowed,
        "window_start": d.window_start,
    })
}

/// One run's steady state, for the fits across runs.
struct SteadyPoint {
    run: i64,
    p0: Option<f64>,
    p: Option<f64>,
    q: Option<f64>,
    e: Option<f64>,
}

const CRITICAL_RUN_KEYS: [&str; 21] = [
    "p0",
    "mu",
    "steady",
    "start_strain",
    "samples",
    "e_cs",
    "e_cs_sd",
    "p_cs",
    "p_cs_sd",
    "q_cs",
    "q_cs_sd",
    "sin_phi_cs",
    "sin_phi_cs_sd",
    "z_cs",
    "z_cs_sd",
    "f_cs",
    "f_cs_sd",
    "reason",
    "error",
    "kind",
    "protocol",
];

const CRITICAL_POOLED_KEYS: [&str; 16] = [
    "runs",
    "steady_runs",
    "p_ref",
    "e_ref",
    "e_ref_se",
    "n",
    "n_se",
    "csl_points",
    "rms_ln_e",
    "m",
    "m_se",
    "phi_cs",
    "phi_cs_se",
    "m_points",
    "csl_error",
    "m_error",
];

/// One run's steady state (see `analysis::critical_state`): the result and, if steady, its point.
fn critical_state_run(run: &PackingRun, rule: &SteadyRule) -> (Value, Option<SteadyPoint>) {
    let mut v = run.describe();
    v["tolerance"] = json!(rule.tolerance);
    v["window"] = json!(rule.min_span);
    // The tested series: sin φ always, e when the run samples it.
    let with_e = run.rows.iter().any(|r| r.e.is_some());
    let mut rows: Vec<(f64, f64, Row)> = run
        .rows
        .iter()
        .filter_map(|r| {
            let ok = !with_e || r.e.is_some();
            Some((r.strain?, r.sin_phi()?, *r)).filter(|_| ok)
        })
        .collect();
    v["samples_used"] = json!(rows.len());
    if rows.is_empty() {
        v["steady"] = json!("no samples");
        v["reason"] = json!("no test-phase samples with strain and sin_phi (or p' and q)");
        return (v, None);
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let strain: Vec<f64> = rows.iter().map(|r| r.0).collect();
    let sin_phi: Vec<f64> = rows.iter().map(|r| r.1).collect();
    let e: Vec<f64> = rows.iter().filter_map(|r| r.2.e).collect();
    let mut tested = vec![Tested {
        name: "sin_phi",
        values: &sin_phi,
        absolute: critical_state::ABSOLUTE_DRIFT,
    }];
    if with_e {
        tested.insert(
            0,
            Tested {
                name: "void_ratio",
                values: &e,
                absolute: critical_state::ABSOLUTE_DRIFT,
            },
        );
    }
    let steady = match critical_state::detect_steady(&strain, &tested, rule) {
        Ok(s) => s,
        Err(err) => {
            v["steady"] = json!("error");
            v["error"] = json!(err.to_string());
            return (v, None);
        }
    };
    match steady {
        Steadiness::TooShort { span, samples } => {
            v["steady"] = json!("too short");
            v["span"] = json!(span);
            v["reason"] = json!(format!(
                "the test spans {span:.4} of strain in {samples} samples; a steady state needs \
                 at least --window {} and {} samples",
                rule.min_span, rule.min_samples
            ));
            (v, None)
        }
        Steadiness::Drifting {
            start_strain,
            span,
            drifts,
        } => {
            v["steady"] = json!("no");
            let failing: Vec<String> = drifts
                .iter()
                .filter(|d| !d.steady())
                .map(|d| {
                    format!(
                        "{} drifts by {:.3e} (allowed {:.3e})",
                        d.name, d.drift, d.allowed
                    )
                })
                .collect();
            v["reason"] = json!(format!(
                "still drifting in the final window (strain {start_strain:.4} + {span:.4}): {}",
                failing.join(", ")
            ));
            v["final_window_start"] = json!(start_strain);
            v["final_window_span"] = json!(span);
            v["drifts"] = drifts.iter().map(drift_json).collect();
            (v, None)
        }
        Steadiness::Steady(st) => {
            let tail: Vec<&Row> = rows[st.start..].iter().map(|r| &r.2).collect();
            let col = |f: fn(&Row) -> Option<f64>| -> Vec<f64> {
                tail.iter().filter_map(|r| f(r)).collect()
            };
            v["steady"] = json!("yes");
            v["start_strain"] = json!(st.start_strain);
            v["span"] = json!(st.span);
            v["samples"] = json!(st.samples);
            v["worst"] = st.worst.iter().map(drift_json).collect();
            let (e, p, q) = (col(|r| r.e), col(|r| r.p), col(|r| r.q));
            put_stat(&mut v, "e_cs", &e);
            put_stat(&mut v, "p_cs", &p);
            put_stat(&mut v, "q_cs", &q);
            put_stat(&mut v, "sin_phi_cs", &sin_phi[st.start..]);
            put_stat(&mut v, "z_cs", &col(|r| r.z));
            let measure = run.fabric_measure();
            let fabric: Vec<f64> = tail
                .iter()
                .filter_map(|r| measure.value(r.fxx?, r.fyy?, r.fxy))
                .collect();
            if !fabric.is_empty() {
                put_stat(&mut v, "f_cs", &fabric);
                v["f_definition"] = json!(measure.definition());
            }
            // Both components' difference too, whatever the kind.
            let axial: Vec<f64> = tail.iter().filter_map(|r| Some(r.fyy? - r.fxx?)).collect();
            put_stat(&mut v, "f_yy_minus_xx_cs", &axial);
            let mean = |x: &[f64]| critical_state::mean_sd(x).map(|m| m.0);
            let point = SteadyPoint {
                run: run.id,
                p0: run.p0,
                p: mean(&p),
                q: mean(&q),
                e: mean(&e),
            };
            (v, Some(point))
        }
    }
}

/// `analyze critical-state`: every run's steady state, then the critical state line (Eq. 3.6)
/// and M (Eq. 3.7) over the steady runs.
fn critical_state_fits(runs: &[PackingRun], rule: &SteadyRule) -> Vec<Section> {
    let mut per_run = Vec::new();
    let mut points = Vec::new();
    for run in runs {
        let (result, point) = critical_state_run(run, rule);
        per_run.push(Fit {
            run: Some(run.id),
            label: format!("run {}", run.id),
            result,
        });
        points.extend(point);
    }
    let mut v = json!({
        "runs": runs.len(),
        "steady_runs": points.len(),
        "tolerance": rule.tolerance,
        "window": rule.min_span,
    });
    // p′_ref: the mean p′_cs of the steady runs of the lowest p₀ (Sec. 3.3.1); without any p₀,
    // the lowest p′_cs.
    let csl: Vec<&SteadyPoint> = points
        .iter()
        .filter(|s| s.p.is_some_and(|p| p > 0.0) && s.e.is_some_and(|e| e > 0.0))
        .collect();
    let p0: Vec<f64> = csl.iter().map(|s| s.p0.unwrap_or(f64::NAN)).collect();
    let groups = critical_state::group_pressures(&p0);
    let reference: Vec<&SteadyPoint> = if groups.iter().any(Option::is_some) {
        csl.iter()
            .zip(&groups)
            .filter(|(_, g)| **g == Some(0))
            .map(|(s, _)| *s)
            .collect()
    } else {
        csl.iter()
            .min_by(|a, b| a.p.unwrap_or(0.0).total_cmp(&b.p.unwrap_or(0.0)))
            .into_iter()
            .copied()
            .collect()
    };
    let p_ref =
        critical_state::mean_sd(&reference.iter().filter_map(|s| s.p).collect::<Vec<f64>>())
            .map(|m| m.0);
    let p_cs: Vec<f64> = csl.iter().filter_map(|s| s.p).collect();
    let e_cs: Vec<f64> = csl.iter().filter_map(|s| s.e).collect();
    v["points"] = csl
        .iter()
        .map(|s| json!({ "run": s.run, "p0": s.p0, "p_cs": s.p, "q_cs": s.q, "e_cs": s.e }))
        .collect();
    match p_ref {
        Some(p_ref) => {
            v["p_ref"] = json!(p_ref);
            v["p_ref_runs"] = reference.iter().map(|s| s.run).collect();
            match critical_state::fit_csl(&p_cs, &e_cs, p_ref) {
                Ok(f) => {
                    v["e_ref"] = json!(f.e_ref);
                    v["e_ref_se"] = json!(f.e_ref_se);
                    v["n"] = json!(f.n);
                    v["n_se"] = json!(f.n_se);
                    v["csl_points"] = json!(f.points);
                    v["rms_ln_e"] = json!(f.rms_ln_e);
                    v["rms_e"] = json!(f.rms_e);
                }
                Err(e) => v["csl_error"] = json!(e.to_string()),
            }
        }
        None => {
            v["csl_error"] = json!("no steady run with a void ratio and a mean stress");
        }
    }
    let stress: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|s| Some((s.p.filter(|p| *p > 0.0)?, s.q?)))
        .collect();
    let (p, q): (Vec<f64>, Vec<f64>) = stress.into_iter().unzip();
    match critical_state::fit_stress_ratio(&p, &q) {
        Ok(f) => {
            v["m"] = json!(f.m);
            v["m_se"] = json!(f.m_se);
            v["phi_cs"] = json!(f.phi_cs_deg);
            v["phi_cs_se"] = json!(f.phi_cs_se_deg);
            v["m_points"] = json!(f.points);
            v["rms_q"] = json!(f.rms_q);
        }
        Err(e) => v["m_error"] = json!(e.to_string()),
    }
    vec![
        Section {
            title: Some("steady state of each run"),
            keys: &CRITICAL_RUN_KEYS,
            fits: per_run,
        },
        Section {
            title: Some("critical state line (Eq. 3.6) and M = q/p' = 2 sin phi_cs (Eq. 3.7)"),
            keys: &CRITICAL_POOLED_KEYS,
            fits: vec![Fit {
                run: None,
                label: "pooled".into(),
                result: v,
            }],
        },
    ]
}

/// The critical state line in its two projections (Fig. 3.11–3.12): the steady void ratio e_cs
/// against p′_cs with the fitted e = e_ref exp(−n p′/p′_ref) (Eq. 3.6), and q_cs against p′_cs
/// with the line q = M p′ (Eq. 3.7); markers by preparation protocol and friction, stresses in
/// kN/m.
fn critical_state_chart(
    runs: &[PackingRun],
    sections: &[Section],
) -> anyhow::Result<Vec<crate::plot::Chart>> {
    use crate::plot::{Chart, Colour, Legend, Series};
    let pooled = sections
        .last()
        .and_then(|s| s.fits.first())
        .map(|f| &f.result)
        .context("the critical-state analysis gave no pooled result")?;
    let kilo = 1e-3;
    type Points = Vec<(f64, f64)>;
    let mut groups: BTreeMap<String, (Points, Points)> = BTreeMap::new();
    for point in pooled["points"].as_array().into_iter().flatten() {
        let run = point["run"].as_i64();
        let Some(run) = runs.iter().find(|r| Some(r.id) == run) else {
            continue;
        };
        let mut label = run.protocol.clone().unwrap_or_else(|| "steady runs".into());
        if let Some(mu) = run.mu {
            label = format!("{label}, μ = {mu}");
        }
        let (Some(p), Some(e)) = (point["p_cs"].as_f64(), point["e_cs"].as_f64()) else {
            continue;
        };
        let group = groups.entry(label).or_default();
        group.0.push((p * kilo, e));
        if let Some(q) = point["q_cs"].as_f64() {
            group.1.push((p * kilo, q * kilo));
        }
    }
    if groups.is_empty() {
        anyhow::bail!(
            "--plot: no run reached a steady state with a void ratio and a mean stress, so there \
             is no critical state line to draw (see the table's steady column)"
        );
    }
    let p_max = groups
        .values()
        .flat_map(|g| g.0.iter().map(|p| p.0))
        .fold(0.0, f64::max);
    let p_min = groups
        .values()
        .flat_map(|g| g.0.iter().map(|p| p.0))
        .fold(f64::INFINITY, f64::min);
    let marker = |(k, (label, points)): (usize, (&String, &Points))| {
        Series::markers(format!("{label} ({} runs)", points.len()), points.clone())
            .coloured(Colour::Palette(k))
    };
    let mut voids: Vec<Series> = groups
        .iter()
        .map(|(l, g)| (l, &g.0))
        .enumerate()
        .map(marker)
        .collect();
    let fit = |key: &str| pooled[key].as_f64();
    if let (Some(e_ref), Some(n), Some(p_ref)) = (fit("e_ref"), fit("n"), fit("p_ref")) {
        let line = (0..=40)
            .map(|k| {
                let p = p_min + (p_max - p_min) * k as f64 / 40.0;
                (p, e_ref * (-n * p / (p_ref * kilo)).exp())
            })
            .collect();
        voids.push(
            Series::dashed(
                format!(
                    "e = {e_ref:.3} exp(−{n:.3} p′/p′_ref), p′_ref = {:.0} kN/m",
                    p_ref * kilo
                ),
                line,
            )
            .coloured(Colour::Black),
        );
    }
    let mut stresses: Vec<Series> = groups
        .iter()
        .map(|(l, g)| (l, &g.1))
        .enumerate()
        .map(marker)
        .filter(|s| !s.points.is_empty())
        .collect();
    if let Some(m) = fit("m") {
        stresses.push(
            Series::dashed(
                format!(
                    "q = {m:.3} p′ (φ_cs = {:.1}°)",
                    fit("phi_cs").unwrap_or(f64::NAN)
                ),
                vec![(0.0, 0.0), (p_max, m * p_max)],
            )
            .coloured(Colour::Black),
        );
    }
    let mut charts = vec![Chart {
        title: "critical state line: void ratio".into(),
        x_label: "mean stress p′_cs (kN/m)".into(),
        y_label: "void ratio e_cs".into(),
        log_x: false,
        log_y: false,
        equal_axes: false,
        legend: Legend::UpperRight,
        series: voids,
    }];
    if !stresses.is_empty() {
        charts.push(Chart {
            title: "critical state line: stresses".into(),
            x_label: "mean stress p′_cs (kN/m)".into(),
            y_label: "deviatoric stress q_cs (kN/m)".into(),
            log_x: false,
            log_y: false,
            equal_axes: false,
            legend: Legend::UpperLeft,
            series: stresses,
        });
    }
    Ok(charts)
}

const PEAK_KEYS: [&str; 11] = [
    "p0",
    "mu",
    "peak_strain",
    "sin_phi_peak",
    "sigma_1",
    "sigma_2",
    "phi_mobilised",
    "stresses",
    "error",
    "kind",
    "protocol",
];

const GROUP_KEYS: [&str; 11] = [
    "mu",
    "phi_micro",
    "circles",
    "pressures",
    "phi_peak",
    "phi_peak_se",
    "cohesion",
    "cohesion_se",
    "cohesion_assumed_zero",
    "rms",
    "error",
];

const LAW_KEYS: [&str; 13] = [
    "groups",
    "a",
    "a_se",
    "b",
    "b_se",
    "d",
    "d_se",
    "rms",
    "b_at_bound",
    "thesis_a",
    "thesis_b",
    "thesis_d",
    "thesis_rms",
];

/// One run's peak state: its result and, when there is one, (μ, p₀ or σ₂, circle).
fn peak_run(run: &PackingRun) -> (Value, Option<(f64, f64, Circle)>) {
    let mut v = run.describe();
    if let Some(mu) = run.mu {
        v["phi_micro"] = json!(mohr_coulomb::micro_friction_angle_deg(mu));
    }
    let rows: Vec<(f64, &Row)> = run
        .rows
        .iter()
        .filter_map(|r| Some((r.sin_phi()?, r)))
        .collect();
    let sin_phi: Vec<f64> = rows.iter().map(|r| r.0).collect();
    let Some(i) = mohr_coulomb::peak_index(&sin_phi) else {
        v["error"] = json!("no test-phase samples with sin_phi (or p' and q)");
        return (v, None);
    };
    let (peak, row) = rows[i];
    v["peak_strain"] = json!(row.strain);
    v["sin_phi_peak"] = json!(peak);
    let circle = match (row.sigma_1, row.sigma_2, row.p, row.q) {
        (Some(s1), Some(s2), _, _) => {
            v["stresses"] = json!("sigma_1, sigma_2");
            Circle::from_principal(s1, s2)
        }
        (_, _, Some(p), Some(q)) => {
            v["stresses"] = json!("p' +- q/2");
            Circle::from_invariants(p, q)
        }
        _ => {
            v["error"] = json!("the peak sample has neither sigma_1/sigma_2 nor p' and q");
            return (v, None);
        }
    };
    let (s1, s2) = circle.principal();
    v["sigma_1"] = json!(s1);
    v["sigma_2"] = json!(s2);
    v["s"] = json!(circle.s);
    v["t"] = json!(circle.t);
    if circle.s > 0.0 && circle.t <= circle.s {
        v["phi_mobilised"] = json!(circle.sin_phi().asin().to_degrees());
    }
    let Some(mu) = run.mu else {
        v["error"] = json!("no mu in the run's parameters ($.material.mu): not grouped");
        return (v, None);
    };
    // The confining pressure: p₀, or σ₂ at the peak when the run has none.
    let confining = run.p0.unwrap_or(s2);
    (v, Some((mu, confining, circle)))
}

/// `analyze mohr-coulomb`: every run's peak state, the envelope of each μ (Sec. 3.3.3) and the
/// friction law of Fig. 3.15 across μ.
fn mohr_coulomb_fits(runs: &[PackingRun]) -> Vec<Section> {
    let mut per_run = Vec::new();
    let mut peaks: Vec<(i64, f64, f64, Circle)> = Vec::new();
    for run in runs {
        let (result, peak) = peak_run(run);
        per_run.push(Fit {
            run: Some(run.id),
            label: format!("run {}", run.id),
            result,
        });
        if let Some((mu, p0, c)) = peak {
            peaks.push((run.id, mu, p0, c));
        }
    }
    // Groups by μ (exact: μ is a parameter), in increasing μ.
    let mut mus: Vec<f64> = peaks.iter().map(|p| p.1).collect();
    mus.sort_by(f64::total_cmp);
    mus.dedup();
    let mut groups = Vec::new();
    let mut law_points: Vec<(f64, f64)> = Vec::new();
    for mu in mus {
        let members: Vec<&(i64, f64, f64, Circle)> = peaks.iter().filter(|p| p.1 == mu).collect();
        let circles: Vec<Circle> = members.iter().map(|p| p.3).collect();
        let p0: Vec<f64> = members.iter().map(|p| p.2).collect();
        let pressures = critical_state::group_pressures(&p0)
            .into_iter()
            .flatten()
            .max()
            .map_or(0, |g| g + 1);
        let phi_micro = mohr_coulomb::micro_friction_angle_deg(mu);
        let mut v = json!({
            "mu": mu,
            "phi_micro": phi_micro,
            "runs": members.iter().map(|p| p.0).collect::<Vec<_>>(),
            "pressures": pressures,
        });
        let fit = if pressures >= 2 {
            mohr_coulomb::envelope(&circles)
        } else {
            v["note"] = json!(
                "one confining pressure: phi_peak = asin(sin phi_peak) with the cohesion c = 0 \
                 assumed"
            );
            mohr_coulomb::envelope_without_cohesion(&circles)
        };
        match fit {
            Ok(f) => {
                v["phi_peak"] = json!(f.phi_deg);
                v["phi_peak_se"] = json!(f.phi_se_deg);
                v["cohesion"] = json!(f.cohesion);
                v["cohesion_se"] = json!(f.cohesion_se);
                v["cohesion_assumed_zero"] = json!(f.cohesion_assumed_zero);
                v["circles"] = json!(f.circles);
                v["rms"] = json!(f.rms);
                if mu > 0.0 {
                    law_points.push((phi_micro, f.phi_deg));
                }
            }
            Err(e) => v["error"] = json!(e.to_string()),
        }
        groups.push(Fit {
            run: None,
            label: format!("mu {mu}"),
            result: v,
        });
    }
    let (phi_micro, phi_peak): (Vec<f64>, Vec<f64>) = law_points.iter().copied().unzip();
    let thesis = &mohr_coulomb::THESIS_LAW;
    let mut v = json!({
        "groups": law_points.len(),
        "thesis": "phi_peak = 5.5 phi_micro^0.53 + 6 (Fig. 3.15)",
        "thesis_a": thesis.a,
        "thesis_b": thesis.b,
        "thesis_d": thesis.d,
        "points": law_points
            .iter()
            .map(|(m, p)| json!([m, p, thesis.phi_peak(*m)]))
            .collect::<Vec<_>>(),
    });
    if !law_points.is_empty() {
        let ss: f64 = law_points
            .iter()
            .map(|(m, p)| (p - thesis.phi_peak(*m)).powi(2))
            .sum();
        v["thesis_rms"] = json!((ss / law_points.len() as f64).sqrt());
    }
    match mohr_coulomb::fit_friction_law(&phi_micro, &phi_peak) {
        Ok(f) => {
            v["a"] = json!(f.a);
            v["b"] = json!(f.b);
            v["d"] = json!(f.d);
            if let Some((a, b, d)) = f.se {
                v["a_se"] = json!(a);
                v["b_se"] = json!(b);
                v["d_se"] = json!(d);
            }
            v["rms"] = json!(f.rms);
            v["b_at_bound"] = json!(f.b_at_bound);
        }
        Err(e) => v["error"] = json!(format!("phi_peak(phi_micro) not fitted: {e}")),
    }
    vec![
        Section {
            title: Some("peak state of each run"),
            keys: &PEAK_KEYS,
            fits: per_run,
        },
        Section {
            title: Some("Mohr-Coulomb envelope per friction mu: t = s sin phi + c cos phi"),
            keys: &GROUP_KEYS,
            fits: groups,
        },
        Section {
            title: Some("phi_peak = a phi_micro^b + d over the groups with mu > 0 (Fig. 3.15)"),
            keys: &LAW_KEYS,
            fits: vec![Fit {
                run: None,
                label: "friction law".into(),
                result: v,
            }],
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// Two runs of power-law energies (α = 2.5 above 1e-5 J) at unit intervals.
    fn power_law_events() -> Events {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut events = Events::default();
        for run in [3, 5] {
            let list = (0..400)
                .map(|k| Event {
                    time: k as f64,
                    energy: 1e-5 * (1.0 - rng.random::<f64>()).powf(-1.0 / 1.5),
                    strain: 0.0,
                })
                .collect();
            events.by_run.insert(run, list);
        }
        events
    }

    #[test]
    fn the_gutenberg_richter_chart_has_each_run_and_the_pool_with_its_fit_in_its_colour() {
        let chart = gutenberg_richter_chart(&power_law_events(), 5);
        assert!(chart.log_x && chart.log_y);
        let data: Vec<&crate::plot::Series> = chart.series.iter().filter(|s| s.markers).collect();
        let fits: Vec<&crate::plot::Series> = chart.series.iter().filter(|s| s.dashed).collect();
        assert_eq!(data.len(), 3, "run 3, run 5, pooled");
        assert_eq!(fits.len(), 3);
        assert!(data[0].label.starts_with("run 3 (400 events)"));
        assert!(data[2].label.starts_with("pooled (800 events)"));
        for (d, f) in data.iter().zip(&fits) {
            assert_eq!(d.colour, f.colour, "{} and {}", d.label, f.label);
            // The fitted line is p(E) ∝ E^−α with α near 2.5, and it passes through the data.
            let (a, b) = (f.points[0], f.points[1]);
            let slope = (b.1 / a.1).ln() / (b.0 / a.0).ln();
            assert!((slope + 2.5).abs() < 0.25, "{}: slope {slope}", f.label);
            let near = d
                .points
                .iter()
                .min_by(|p, q| (p.0 / a.0).ln().abs().total_cmp(&(q.0 / a.0).ln().abs()))
                .expect("bins");
            let fit_there = a.1 * (near.0 / a.0).powf(slope);
            assert!(
                (near.1 / fit_there).ln().abs() < 0.5,
                "{}: density {} against the fit's {fit_there}",
                d.label,
                near.1
            );
        }
        let colours: std::collections::BTreeSet<_> =
            data.iter().map(|d| format!("{:?}", d.colour)).collect();
        assert_eq!(colours.len(), 3, "each run its own colour");
    }

    #[test]
    fn the_omori_chart_has_one_density_per_run_and_the_pool() {
        let chart = omori_chart(&power_law_events(), 1.0);
        assert_eq!(chart.series.len(), 3);
        assert!(chart
            .series
            .iter()
            .all(|s| s.markers && !s.points.is_empty()));
        assert!(chart.series[0].label.starts_with("run 3"));
        assert!(chart.series[2].label.starts_with("pooled"));
        // Every density is positive: drawable on the log axes.
        assert!(chart
            .series
            .iter()
            .flat_map(|s| &s.points)
            .all(|p| p.0 > 0.0 && p.1 > 0.0));
    }

    #[test]
    fn the_critical_state_chart_draws_the_fitted_line_through_the_steady_points_in_kn_per_m() {
        let run = |id, protocol: &str| PackingRun {
            id,
            kind: Some("biaxial".into()),
            p0: None,
            p0_source: None,
            mu: Some(0.5),
            protocol: Some(protocol.into()),
            status: None,
            rows: Vec::new(),
        };
        let runs = [run(1, "dense"), run(2, "loose"), run(3, "loose")];
        let (e_ref, n, p_ref, m) = (0.35, 0.02, 20e3, 0.86);
        let e = |p: f64| e_ref * (-n * p / p_ref).exp();
        let pooled = json!({
            "points": [
                { "run": 1, "p_cs": 20e3, "q_cs": 17.2e3, "e_cs": e(20e3) },
                { "run": 2, "p_cs": 100e3, "q_cs": 86e3, "e_cs": e(100e3) },
                { "run": 3, "p_cs": 400e3, "q_cs": 344e3, "e_cs": e(400e3) },
            ],
            "e_ref": e_ref, "n": n, "p_ref": p_ref, "m": m, "phi_cs": 25.5,
        });
        let sections = [Section {
            title: None,
            keys: &[],
            fits: vec![Fit {
                run: None,
                label: "pooled".into(),
                result: pooled,
            }],
        }];
        let charts = critical_state_chart(&runs, &sections).expect("charts");
        assert_eq!(charts.len(), 2, "e–p′ and q–p′");
        let [voids, stresses] = [&charts[0], &charts[1]];
        let markers: Vec<_> = voids.series.iter().filter(|s| s.markers).collect();
        assert_eq!(markers.len(), 2, "dense and loose");
        assert!(markers[0].label.starts_with("dense, μ = 0.5 (1 runs)"));
        assert_eq!(markers[1].points.len(), 2);
        let line = voids
            .series
            .iter()
            .find(|s| s.dashed)
            .expect("the fitted line");
        assert_eq!(line.colour, crate::plot::Colour::Black);
        for &(p, e_line) in &line.points {
            assert!((e_line - e(p * 1e3)).abs() < 1e-12, "in kN/m: {p}");
        }
        for s in &markers {
            for &(p, e_point) in &s.points {
                assert!((e_point - e(p * 1e3)).abs() < 1e-12);
            }
        }
        let line = stresses.series.iter().find(|s| s.dashed).expect("q = M p′");
        assert_eq!(line.points, vec![(0.0, 0.0), (400.0, m * 400.0)]);
        assert!(line.label.contains("25.5°"), "{}", line.label);

        let empty = [Section {
            title: None,
            keys: &[],
            fits: vec![Fit {
                run: None,
                label: "pooled".into(),
                result: json!({ "points": [] }),
            }],
        }];
        let err = critical_state_chart(&runs, &empty).expect_err("nothing to draw");
        assert!(
            err.to_string().contains("no run reached a steady state"),
            "{err}"
        );
    }

    #[test]
    fn command_line_defaults_are_the_library_defaults() {
        let cli = crate::cli::Cli::try_parse_from(["polydem", "analyze", "critical-state"])
            .expect("parses");
        let crate::cli::Command::Analyze(args) = cli.command else {
            panic!("not analyze")
        };
        let Analysis::CriticalState(a) = args.analysis else {
            panic!("not critical-state")
        };
        assert_eq!(a.tolerance, critical_state::DEFAULT_TOLERANCE);
        assert_eq!(a.window, critical_state::DEFAULT_MIN_SPAN);
        assert!(a.select.r#where.is_none());
    }

    #[test]
    fn a_run_of_one_pressure_has_phi_from_c_zero() {
        let row = |strain: f64, p: f64, q: f64| Row {
            strain: Some(strain),
            p: Some(p),
            q: Some(q),
            ..Row::default()
        };
        let run = PackingRun {
            id: 1,
            kind: Some("biaxial".into()),
            p0: Some(100e3),
            p0_source: Some("parameter".into()),
            mu: Some(0.5),
            protocol: None,
            status: None,
            rows: vec![
                row(0.0, 100e3, 0.0),
                row(0.05, 150e3, 100e3),
                row(0.1, 140e3, 70e3),
            ],
        };
        let sections = mohr_coulomb_fits(&[run]);
        let peak = &sections[0].fits[0].result;
        assert_eq!(peak["peak_strain"], json!(0.05));
        assert_eq!(peak["sigma_1"], json!(200e3));
        assert_eq!(peak["sigma_2"], json!(100e3));
        let group = &sections[1].fits[0].result;
        let phi = group["phi_peak"].as_f64().expect("phi");
        assert!((phi - (1.0f64 / 3.0).asin().to_degrees()).abs() < 1e-9);
        assert_eq!(group["cohesion_assumed_zero"], json!(true));
        assert!(group["note"].is_string());
        assert!(sections[2].fits[0].result["error"].is_string());
    }
}
