//! `polydem analyze …`: statistics of the avalanche catalogue (thesis Chapter 5) and of packings
//! under large deformation (Chapter 3), per run and pooled over a selection of runs, printed and
//! recorded in `fits`.
//!
//! The selection (`--where`) is the user's SQL over the columns of the `catalogue` view (the
//! avalanche analyses), of the `packing_runs` view (critical state, Mohr–Coulomb) or of the
//! `relaxation_runs` view (the two-particle time-step study of Chapter 6). It is
//! evaluated on a read-only connection, like `polydem query`, so no selection can change the
//! database; only the fit results are then written, by the store.

mod aftershocks;
mod catalogue;
mod energies;
mod packing;
mod peak_envelope;
pub(crate) mod relaxation;
mod relaxation_fits;
mod steady_state;
mod tables;
#[cfg(test)]
mod tests;
mod weakening;

use super::output::Out;
use crate::analysis::critical_state::{self, PackingError, Steadiness, SteadyRule, StressRatio};
use crate::analysis::mohr_coulomb;
use crate::analysis::{failure, omori, power_law};
use crate::cli::{Analysis, AnalyzeArgs, QueryFormat};
use crate::report::chapter3::data::{load as load_packing, PackingRun};
use crate::report::chapter3::models::{self, Outcome, SteadyPoint};
use crate::store::Store;
use anyhow::Context;
use serde_json::{json, Value};
use std::collections::BTreeMap;

use aftershocks::*;
use catalogue::*;
use energies::*;
pub(crate) use packing::check_rule;
use packing::*;
use peak_envelope::*;
use steady_state::*;
use tables::*;
use weakening::*;

/// `polydem analyze`.
pub fn run(args: &AnalyzeArgs) -> anyhow::Result<()> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let analysis = &args.analysis;
    let db = analysis.db();
    let rule = match analysis {
        Analysis::CriticalState(a) => a.steady.rule(),
        _ => SteadyRule::default(),
    };
    check_rule(&rule)?;
    if let Analysis::Relaxation(a) = analysis {
        relaxation::check_args(&a.fit)?;
    }
    rt.block_on(async {
        // A mistyped path must not become a new, empty database (the analyses write their fits).
        let store = super::cancel::open_existing(db).await?;
        let (sections, chart) = analyse(&store, analysis, &rule).await?;
        if let Some(path) = analysis.plot() {
            let chart = chart.with_context(|| {
                format!(
                    "--plot: analyze {} has no chart yet; gutenberg-richter, omori, critical-state and relaxation have",
                    analysis.name()
                )
            })?;
            let width = 900 * chart.len() as u32;
            crate::plot::write_chart(&chart, (width, 600), path)?;
        }
        let name = analysis.name();
        let selection = analysis.condition().unwrap_or_default();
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

/// The analysis's sections, and its charts where it has them.
async fn analyse(
    store: &Store,
    analysis: &Analysis,
    rule: &SteadyRule,
) -> anyhow::Result<(Vec<Section>, Option<Vec<crate::plot::Chart>>)> {
    let condition = analysis.condition();
    let mut chart = None;
    let sections = match analysis {
        Analysis::GutenbergRichter(a) => {
            let events = load(store, condition).await?;
            chart = Some(vec![gutenberg_richter_chart(&events, a.bins_per_decade)]);
            catalogue_section(
                gutenberg_richter(&events, a.bins_per_decade),
                &events.unfinished,
            )
        }
        Analysis::Omori(a) => {
            let events = load(store, condition).await?;
            chart = Some(vec![omori_chart(&events, a.time_scale)]);
            catalogue_section(omori_fits(&events, a.time_scale), &events.unfinished)
        }
        Analysis::FailureProbability(a) => {
            let events = load(store, condition).await?;
            catalogue_section(
                failure_probability(store, &events, a.dgamma, a.bins).await?,
                &events.unfinished,
            )
        }
        Analysis::CriticalState(_) => {
            let runs = load_packing(store, condition).await?;
            let (sections, csl, ratio) = critical_state_fits(&runs, rule);
            if analysis.plot().is_some() {
                chart = Some(crate::report::chapter3::figures::critical_state_chart(
                    &runs,
                    &csl,
                    ratio.as_ref().ok(),
                )?);
            }
            sections
        }
        Analysis::MohrCoulomb(_) => {
            let runs = load_packing(store, condition).await?;
            mohr_coulomb_fits(&runs)
        }
        Analysis::Relaxation(a) => {
            let window = crate::analysis::relaxation::FitWindow {
                from: a.fit.from,
                to: a.fit.to,
            };
            let runs = crate::report::chapter6::data::load(store, condition).await?;
            chart = Some(vec![crate::report::chapter6::figures::relaxation_chart(
                &runs, window,
            )]);
            relaxation_fits::sections(&runs, window, a.fit.tolerance)
        }
    };
    Ok((sections, chart))
}

/// One of the two fits the dashboard draws of a selection of the catalogue.
#[derive(Debug, Clone, Copy)]
pub(crate) enum CatalogueFit {
    /// The Gutenberg–Richter law of the released energies, as `analyze gutenberg-richter`.
    GutenbergRichter,
    /// The Omori law of the waiting times, as `analyze omori`.
    Omori,
}

/// How many events of the `catalogue` view satisfy `condition` (all if `None`); an error
/// names a condition the view refuses.
pub(crate) async fn catalogue_events(
    store: &Store,
    condition: Option<&str>,
) -> anyhow::Result<usize> {
    let events = load(store, condition).await?;
    Ok(events.by_run.values().map(Vec::len).sum())
}

/// The chart of `fit` with its fitted law over the events of the `catalogue` view that
/// satisfy `condition`, as `analyze gutenberg-richter` and `analyze omori` draw it at their
/// default 5 bins per decade and time scale of 1 s: the dashboard's fits of a selection.
/// `None` when the selection holds no event.
pub(crate) async fn catalogue_chart(
    store: &Store,
    condition: Option<&str>,
    fit: CatalogueFit,
) -> anyhow::Result<Option<crate::plot::Chart>> {
    let events = load(store, condition).await?;
    if events.by_run.values().all(Vec::is_empty) {
        return Ok(None);
    }
    Ok(Some(match fit {
        CatalogueFit::GutenbergRichter => gutenberg_richter_chart(&events, 5),
        CatalogueFit::Omori => omori_chart(&events, 1.0),
    }))
}
