//! `polydem plot QUANTITY --out FILE`: a sampled quantity of a selection of runs against strain,
//! step or time, one line per run labelled by its swept values; and the file writing that the
//! analyses' `--plot` shares.

use crate::cli::PlotArgs;
use crate::plot::{Chart, Series};
use crate::quantity::Quantity;
use anyhow::{bail, Context};
use std::path::Path;

/// Plot as the arguments say.
pub fn run(args: &PlotArgs) -> anyhow::Result<()> {
    let quantity = parse_quantity(&args.quantity)?;
    let size = parse_size(&args.size)?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let chart = runtime.block_on(async {
        let store = super::status::open(&args.db).await?;
        let result = async {
            let runs = if let Some(job) = &args.job {
                let runs = store.runs_of_job_named(job).await?;
                if runs.is_empty() {
                    bail!("no runs of a job named {job:?} (polydem jobs lists the jobs)");
                }
                runs
            } else if !args.runs.is_empty() {
                store.runs_by_id(&args.runs).await?
            } else {
                bail!("say which runs to plot: --job NAME or --runs 1,2,…");
            };
            let mut series = Vec::new();
            for r in &runs {
                let samples = store.samples(r.id).await?;
                let points: Vec<(f64, f64)> = samples
                    .iter()
                    .filter_map(|s| {
                        let x = match args.x {
                            crate::cli::PlotAxis::Step => Some(s.step as f64),
                            crate::cli::PlotAxis::Strain => s.get(Quantity::Strain),
                            crate::cli::PlotAxis::Time => s.get(Quantity::Time),
                        }?;
                        Some((x, s.get(quantity)?))
                    })
                    .collect();
                if points.is_empty() {
                    continue;
                }
                let swept = super::status::swept(&r.run_key);
                series.push(Series {
                    label: format!("run {} {}", r.id, if swept == "-" { "" } else { &swept }),
                    points,
                    markers: false,
                    dashed: false,
                });
            }
            if series.is_empty() {
                bail!(
                    "none of the selected runs has samples with both {} and {:?}",
                    quantity.column(),
                    args.x
                );
            }
            Ok(Chart {
                title: format!("{} against {}", quantity.column(), axis_label(args.x)),
                x_label: axis_label(args.x).to_string(),
                y_label: quantity.column().to_string(),
                log_x: false,
                log_y: args.log_y,
                series,
            })
        }
        .await;
        store.close().await;
        result
    })?;
    write_chart(&chart, size, &args.out)?;
    println!("{}", args.out.display());
    Ok(())
}

fn axis_label(x: crate::cli::PlotAxis) -> &'static str {
    match x {
        crate::cli::PlotAxis::Strain => "strain",
        crate::cli::PlotAxis::Step => "step",
        crate::cli::PlotAxis::Time => "time (s)",
    }
}

/// A `samples` column by name, or an error listing them.
fn parse_quantity(name: &str) -> anyhow::Result<Quantity> {
    Quantity::ALL
        .iter()
        .copied()
        .find(|q| q.column() == name)
        .with_context(|| {
            let names: Vec<&str> = Quantity::ALL.iter().map(|q| q.column()).collect();
            format!(
                "{name:?} is not a sampled quantity; the columns of samples are: {}",
                names.join(", ")
            )
        })
}

/// `WIDTHxHEIGHT` in pixels.
fn parse_size(text: &str) -> anyhow::Result<(u32, u32)> {
    let parsed = text
        .split_once('x')
        .and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)));
    match parsed {
        Some((w, h)) if (200..=10000).contains(&w) && (150..=10000).contains(&h) => Ok((w, h)),
        _ => bail!("--size {text:?}: write WIDTHxHEIGHT in pixels, e.g. 900x560 (200–10000 wide, 150–10000 high)"),
    }
}

/// Write `chart` to `path`: SVG for a `.svg` file, else PNG; the file is replaced only once the
/// image is complete.
pub(crate) fn write_chart(chart: &Chart, size: (u32, u32), path: &Path) -> anyhow::Result<()> {
    let svg = chart.to_svg(size)?;
    let svg_file = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    let bytes = if svg_file {
        svg.into_bytes()
    } else {
        crate::render::svg_to_png(&svg)?
    };
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, &bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
