//! `polydem report …`: a chapter of the thesis computed from a database.

use crate::cli::{
    Chapter3Args, Chapter4Args, Chapter5Args, Chapter6Args, LevelArg, ReportArgs, ReportChapter,
};
use crate::report::chapter5::{self, stats::LevelRule};
use crate::report::{chapter3, chapter4, chapter6};
use anyhow::Context;

/// `polydem report`.
pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    match &args.chapter {
        ReportChapter::Chapter5(a) => chapter5_report(a),
        ReportChapter::Chapter6(a) => chapter6_report(a),
        ReportChapter::Chapter3(a) => chapter3_report(a),
        ReportChapter::Chapter4(a) => chapter4_report(a),
    }
}

/// The command line as the page shows it: the program named `polydem`, not the path it was
/// started from, so that a page committed with the project carries no machine's folders.
/// Arguments with spaces or quotes are single-quoted, as a shell would need them.
fn command_line() -> String {
    std::iter::once("polydem".to_string())
        .chain(std::env::args().skip(1).map(|a| {
            if a.chars()
                .any(|c| c.is_whitespace() || "'\"$`\\*?;&|<>()".contains(c))
            {
                format!("'{}'", a.replace('\'', "'\\''"))
            } else {
                a
            }
        }))
        .collect::<Vec<_>>()
        .join(" ")
}

/// What `read` makes of the database `db`, opened read-only on a runtime of its own.
fn read_store<T>(
    db: &std::path::Path,
    read: impl AsyncFnOnce(&crate::store::Store) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    runtime.block_on(async {
        let store = super::status::open(db).await?;
        let result = read(&store).await;
        store.close().await;
        result
    })
}

fn chapter3_report(args: &Chapter3Args) -> anyhow::Result<()> {
    let rule = args.steady.rule();
    super::analyze::check_rule(&rule)?;
    let condition = args.r#where.as_deref().unwrap_or("kind = 'biaxial'");
    let (runs, bands) = read_store(&args.db, async |store| {
        let runs = chapter3::data::load(store, Some(condition)).await?;
        let bands = chapter3::bands::load(store, &args.db, &runs).await?;
        Ok((runs, bands))
    })?;
    let mut report = chapter3::analyse(runs, rule);
    report.summary.bands = bands;
    let path = chapter3::write(&report, &args.out, &command_line())?;
    println!("{}", path.display());
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report.summary)?);
    }
    Ok(())
}

fn chapter4_report(args: &Chapter4Args) -> anyhow::Result<()> {
    if !(args.from.is_finite() && args.from >= 0.0) {
        anyhow::bail!(
            "--from {}: the steady window's first shear strain must be a number >= 0 (the \
             default, {}, suits cells sheared to γ = 5)",
            args.from,
            chapter4::STEADY_FROM
        );
    }
    let condition = args
        .r#where
        .as_deref()
        .unwrap_or("kind IN ('prepare', 'biaxial', 'shear_cell')");
    let runs = read_store(&args.db, async |store| {
        chapter4::data::load(store, &args.db, condition).await
    })?;
    let report = chapter4::analyse(runs, args.from);
    let path = chapter4::write(&report, &args.out, &command_line())?;
    println!("{}", path.display());
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report.summary)?);
    }
    Ok(())
}

fn chapter6_report(args: &Chapter6Args) -> anyhow::Result<()> {
    super::analyze::relaxation::check_args(&args.fit)?;
    let runs = read_store(&args.db, async |store| {
        chapter6::data::load(store, args.r#where.as_deref()).await
    })?;
    let window = crate::analysis::relaxation::FitWindow {
        from: args.fit.from,
        to: args.fit.to,
    };
    let report = chapter6::analyse(runs, window, args.fit.tolerance);
    let path = chapter6::write(&report, &args.out, &command_line())?;
    println!("{}", path.display());
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report.summary())?);
    }
    Ok(())
}

fn chapter5_report(args: &Chapter5Args) -> anyhow::Result<()> {
    let main = match args.level {
        LevelArg::Profile => LevelRule::Profile,
        LevelArg::Affine => LevelRule::Affine,
        LevelArg::Median => LevelRule::Median,
        LevelArg::Given => LevelRule::Given,
    };
    if let Some(t) = args.threshold {
        if !(t.is_finite() && t > 0.0) {
            anyhow::bail!(
                "--threshold {t}: give E_k⁰ as a positive number of joules, e.g. --threshold 1e-9"
            );
        }
    } else if main == LevelRule::Given {
        anyhow::bail!("--level given needs --threshold J (E_k⁰ in joules), e.g. --threshold 1e-9");
    }
    let runs = read_store(&args.db, async |store| {
        let ids = chapter5::data::run_ids(store, args.job.as_deref(), &args.runs).await?;
        let mut runs = Vec::with_capacity(ids.len());
        for id in ids {
            runs.push(chapter5::data::load(store, &args.db, id).await?);
        }
        anyhow::Ok(runs)
    })?;
    if runs.is_empty() {
        anyhow::bail!(
            "{}: no slow-shear run with [avalanches]{} (run jobs/chapter5.toml or jobs/chapter5-small.toml first)",
            args.db.display(),
            args.job
                .as_ref()
                .map_or(String::new(), |j| format!(" in job {j:?}"))
        );
    }
    let reports: Vec<_> = runs
        .into_iter()
        .map(|run| {
            let layers = args.layers.unwrap_or(run.ny.saturating_sub(2).max(1));
            chapter5::analyse(run, main, layers, args.threshold)
        })
        .collect();
    let path = chapter5::write(&reports, main, &args.out, &command_line())?;
    println!("{}", path.display());
    Ok(())
}
