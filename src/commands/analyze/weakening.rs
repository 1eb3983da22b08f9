//! `analyze failure-probability`: P(A_E | Δτ/Δγ) and P(A_E | F_s/F_n) by Bayes (thesis
//! Sec. 5.6, Eq. 5.4) on equal strain increments.

use super::*;

/// One run's boundary series on equal strain increments: γ_k, τ_k = F_s/L, (F_s/F_n)_k.
pub(super) struct Series {
    pub(super) strain: Vec<f64>,
    pub(super) stress: Vec<f64>,
    pub(super) ratio: Vec<f64>,
}

/// Resample a run's samples (after its avalanche detector's transient) on increments `dgamma`
/// by linear interpolation.
pub(super) async fn series(store: &Store, run_id: i64, dgamma: f64) -> anyhow::Result<Series> {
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
pub(super) async fn failure_probability(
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

pub(super) fn conditional_result(
    stiffness: &[f64],
    ratio: &[f64],
    counts: &[usize],
    bins: usize,
) -> Value {
    let mut v = json!({ "increments": counts.len(), "events": counts.iter().sum::<usize>() });
    for (name, x) in [("stiffness", stiffness), ("force_ratio", ratio)] {
        match failure::conditional(x, counts, &failure::Binning::Linear(bins)) {
            Ok(cp) => {
                v["p_event"] = json!(cp.p_event);
                match failure::log_decay(&cp, 5) {
                    Ok(fit) => {
                        v[format!("q_{name}")] = json!(fit.q);
                        v[format!("q_{name}_se")] = json!(fit.q_se);
                    }
                    Err(e) => v[format!("q_{name}_error")] = json!(e.to_string()),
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
