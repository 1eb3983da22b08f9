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

/// Events by run, in time order.
#[derive(Default)]
pub(super) struct Events {
    pub(super) by_run: BTreeMap<i64, Vec<Event>>,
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
    Ok(events)
}

/// Per-run fits, then the pooled one (`None` run): key → JSON result.
pub(super) type Results = Vec<(Option<i64>, Value)>;

pub(super) fn per_run_and_pooled(events: &Events, fit: impl Fn(&[&[Event]]) -> Value) -> Results {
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

/// The (bin centre, density) points of the non-empty logarithmic bins.
pub(super) fn densities(bins: &[power_law::Bin]) -> Vec<(f64, f64)> {
    bins.iter()
        .filter(|b| b.count > 0)
        .map(|b| (b.centre, b.density))
        .collect()
}
