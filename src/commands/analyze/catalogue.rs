//! The avalanche catalogue as the analyses read it: the selected events by run, and the
//! per-run and pooled results of a fit.

use super::*;

/// One event as the analyses read it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Event {
    pub(super) time: f64,
    pub(super) energy: f64,
    pub(super) strain: f64,
}

/// Events by run, in time order, and the runs among them that have not finished (their state
/// and how far they got), which the results mark.
#[derive(Default)]
pub(super) struct Events {
    pub(super) by_run: BTreeMap<i64, Vec<Event>>,
    pub(super) unfinished: BTreeMap<i64, String>,
}

/// The selected events, read where nothing can write.
pub(super) async fn load(store: &Store, condition: Option<&str>) -> anyhow::Result<Events> {
    let selected = store.selected_events(condition).await.map_err(|e| {
        anyhow::anyhow!(
            "--where {:?}: {e} (a selection is an SQL condition over the columns of \
             the catalogue view, e.g. \"lambda = 2.3 AND orientation = 'H'\")",
            condition.unwrap_or("1")
        )
    })?;
    let mut events = Events::default();
    for e in selected {
        events.by_run.entry(e.run_id).or_default().push(Event {
            time: e.start_time,
            energy: e.released_energy,
            strain: e.start_strain,
        });
    }
    if events.by_run.is_empty() {
        anyhow::bail!("no avalanches match the selection (is [avalanches] set in the job?)");
    }
    for &id in events.by_run.keys() {
        let run = store.run(id).await?;
        if run.status != crate::store::RunStatus::Done {
            let progress = 100.0 * run.step as f64 / run.total_steps.max(1) as f64;
            events
                .unfinished
                .insert(id, format!("{} at {progress:.0} %", run.status.as_str()));
        }
    }
    Ok(events)
}

/// Per-run fits, then the pooled one (`None` run): key → JSON result.
pub(super) type Results = Vec<(Option<i64>, Value)>;

/// A run's result carries `"unfinished": "interrupted at 41 %"` when the run has not finished,
/// and the pooled one `"unfinished_runs"`, the ids of those it includes: a partial run's
/// events cover only part of its strain.
pub(super) fn per_run_and_pooled(events: &Events, fit: impl Fn(&[&[Event]]) -> Value) -> Results {
    let mark = |mut v: Value, key: &str, mark: Value| {
        if let Some(o) = v.as_object_mut() {
            o.insert(key.to_string(), mark);
        }
        v
    };
    let mut out: Results = events
        .by_run
        .iter()
        .map(|(run, e)| {
            let v = fit(&[e.as_slice()]);
            match events.unfinished.get(run) {
                Some(state) => (Some(*run), mark(v, "unfinished", json!(state))),
                None => (Some(*run), v),
            }
        })
        .collect();
    if events.by_run.len() > 1 {
        let all: Vec<&[Event]> = events.by_run.values().map(Vec::as_slice).collect();
        let v = fit(&all);
        let pooled = if events.unfinished.is_empty() {
            v
        } else {
            let ids: Vec<i64> = events.unfinished.keys().copied().collect();
            mark(v, "unfinished_runs", json!(ids))
        };
        out.push((None, pooled));
    }
    out
}

/// The (bin centre, density) points of the non-empty logarithmic bins.
pub(super) fn densities(bins: &[power_law::Bin]) -> Vec<(f64, f64)> {
    bins.iter()
        .filter(|b| b.count > 0)
        .map(|b| (b.centre, b.density))
        .collect()
}
