//! `polydem plot series|profile|distribution … --out FILE`: a sampled quantity against strain,
//! step or time, a layer profile against height, or a (polar) distribution, for a selection of
//! runs, one curve per run labelled by its swept values; and the file writing that the
//! analyses' `--plot` shares.

use crate::cli::{PlotArgs, PlotAxis, PlotRuns, PlotSeriesArgs, PlotSnapshotArgs, PlotWhat};
use crate::plot::{Chart, Series};
use crate::quantity::Quantity;
use crate::store::manage::SnapshotTable;
use crate::store::{RunRow, Store};
use anyhow::{bail, Context};
use serde_json::Value;

/// Plot as the arguments say.
pub fn run(args: &PlotArgs) -> anyhow::Result<()> {
    let select = match &args.what {
        PlotWhat::Series(a) => &a.select,
        PlotWhat::Profile(a) | PlotWhat::Distribution(a) => &a.select,
    };
    let size = parse_size(&select.size)?;
    if let PlotWhat::Series(a) = &args.what {
        Ordinate::parse(&a.quantity)?;
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let chart = runtime.block_on(async {
        let store = super::status::open(&select.db).await?;
        let result = async {
            let runs = selected_runs(&store, select).await?;
            match &args.what {
                PlotWhat::Series(a) => series_chart(&store, &runs, a).await,
                PlotWhat::Profile(a) => snapshot_chart(&store, &runs, a, false).await,
                PlotWhat::Distribution(a) => snapshot_chart(&store, &runs, a, true).await,
            }
        }
        .await;
        store.close().await;
        result
    })?;
    crate::plot::write_chart(std::slice::from_ref(&chart), size, &select.out)?;
    println!("{}", select.out.display());
    Ok(())
}

async fn selected_runs(store: &Store, select: &PlotRuns) -> anyhow::Result<Vec<RunRow>> {
    if let Some(job) = &select.job {
        let runs = store.runs_of_job_named(job).await?;
        if runs.is_empty() {
            bail!("no runs of a job named {job:?} (polydem jobs lists the jobs)");
        }
        Ok(runs)
    } else if !select.runs.is_empty() {
        Ok(store.runs_by_id(&select.runs).await?)
    } else {
        bail!("say which runs to plot: --job NAME or --runs 1,2,…");
    }
}

/// Legend entries of `runs`: "run N" and the swept values that differ between them, each key
/// by its last segment (`scene.prepare.pressure` → `pressure`) where that stays unambiguous.
fn run_labels(runs: &[RunRow]) -> Vec<String> {
    let keys: Vec<(i64, &str)> = runs.iter().map(|r| (r.id, r.run_key.as_str())).collect();
    labels(&keys)
}

/// [`run_labels`] of (run id, run key) pairs.
fn labels(runs: &[(i64, &str)]) -> Vec<String> {
    let keys: Vec<serde_json::Map<String, Value>> = runs
        .iter()
        .map(|r| match serde_json::from_str(r.1) {
            Ok(Value::Object(map)) => map,
            _ => serde_json::Map::new(),
        })
        .collect();
    let mut names: Vec<&String> = keys.iter().flat_map(|m| m.keys()).collect();
    names.sort();
    names.dedup();
    let varying: Vec<&String> = names
        .iter()
        .copied()
        .filter(|k| keys.iter().any(|m| m.get(*k) != keys[0].get(*k)))
        .collect();
    let shown = if varying.is_empty() { names } else { varying };
    let short = |k: &str| -> String {
        let last = k.rsplit('.').next().unwrap_or(k);
        let clash = shown
            .iter()
            .filter(|o| o.rsplit('.').next() == Some(last))
            .count();
        if clash > 1 { k } else { last }.to_string()
    };
    let value = |v: &Value| match v {
        Value::String(s) => s.clone(),
        Value::Number(n) => match n.as_f64() {
            Some(x) if x.fract() == 0.0 && x.abs() < 1e15 => format!("{}", x as i64),
            Some(x) => format!("{x}"),
            None => n.to_string(),
        },
        other => other.to_string(),
    };
    runs.iter()
        .zip(&keys)
        .map(|(r, m)| {
            let mut label = format!("run {}", r.0);
            for k in &shown {
                if let Some(v) = m.get(*k) {
                    label.push_str(&format!(" {}={}", short(k), value(v)));
                }
            }
            label
        })
        .collect()
}

async fn series_chart(store: &Store, runs: &[RunRow], a: &PlotSeriesArgs) -> anyhow::Result<Chart> {
    quantity_chart(store, runs, &a.quantity, a.x, a.log_y).await
}

/// The chart of `quantity` (a `samples` column, or `A-B`, `A/B`) against `x` for `runs`, one
/// curve per run labelled by its swept values.
pub(crate) async fn quantity_chart(
    store: &Store,
    runs: &[RunRow],
    quantity_name: &str,
    x: PlotAxis,
    log_y: bool,
) -> anyhow::Result<Chart> {
    let quantity = Ordinate::parse(quantity_name)?;
    let mut series = Vec::new();
    for (r, label) in runs.iter().zip(run_labels(runs)) {
        let samples = store.samples(r.id).await?;
        let points: Vec<(f64, f64)> = samples
            .iter()
            .filter_map(|s| {
                let x = match x {
                    PlotAxis::Step => Some(s.step as f64),
                    PlotAxis::Strain => s.get(Quantity::Strain),
                    PlotAxis::Time => s.get(Quantity::Time),
                }?;
                Some((x, quantity.of(s)?))
            })
            .collect();
        if !points.is_empty() {
            series.push(Series::line(label, points));
        }
    }
    if series.is_empty() {
        bail!(
            "none of the selected runs has samples with both {} and {:?}",
            quantity_name,
            x
        );
    }
    Ok(Chart {
        title: format!(
            "{} against {}",
            quantity.label().split(" (").next().unwrap_or_default(),
            axis_name(x)
        ),
        x_label: axis_label(x, runs),
        y_label: quantity.label(),
        log_x: false,
        log_y,
        equal_axes: false,
        legend: crate::plot::Legend::LowerRight,
        series,
    })
}

/// One snapshot table's rows of a run: (step, strain, bin rows as (a, b, value)).
type Snapshot = (i64, Option<f64>, Vec<(f64, f64, f64)>);

/// A run's snapshots of `name` in `table`, by step.
async fn snapshots(
    store: &Store,
    run: i64,
    table: SnapshotTable,
    name: &str,
) -> anyhow::Result<Vec<Snapshot>> {
    let mut out: Vec<Snapshot> = Vec::new();
    for bin in store.snapshot_bins(run, table, name).await? {
        let cell = (bin.lo, bin.hi, bin.value);
        match out.last_mut() {
            Some(last) if last.0 == bin.step => last.2.push(cell),
            _ => out.push((bin.step, bin.strain, vec![cell])),
        }
    }
    Ok(out)
}

async fn snapshot_chart(
    store: &Store,
    runs: &[RunRow],
    a: &PlotSnapshotArgs,
    distribution: bool,
) -> anyhow::Result<Chart> {
    let table = if distribution {
        SnapshotTable::Distributions
    } else {
        SnapshotTable::Profiles
    };
    let polar = distribution && a.name.ends_with("_polar");
    let mut series = Vec::new();
    for (r, label) in runs.iter().zip(run_labels(runs)) {
        let snaps = snapshots(store, r.id, table, &a.name).await?;
        let chosen = match a.strain {
            None => snaps.last(),
            Some(g) => snaps.iter().filter(|s| s.1.is_some()).min_by(|x, y| {
                let d = |s: &Snapshot| (s.1.unwrap_or(f64::NAN) - g).abs();
                d(x).total_cmp(&d(y))
            }),
        };
        let Some((step, strain, bins)) = chosen else {
            continue;
        };
        let points: Vec<(f64, f64)> = if polar {
            polar_curve(bins)
        } else if distribution {
            bins.iter()
                .map(|&(lo, hi, v)| (0.5 * (lo + hi), v))
                .collect()
        } else {
            bins.iter().map(|&(y, _, v)| (v, y)).collect()
        };
        let at = strain.map_or(format!("step {step}"), |g| format!("strain {g:.3}"));
        series.push(Series::line(format!("{label} at {at}"), points));
    }
    if series.is_empty() {
        bail!(
            "none of the selected runs recorded {table} {:?}: they are taken at the job's \
             scene.snapshots strains (shear_cell, biaxial)",
            a.name
        );
    }
    let (x_label, y_label) = if polar {
        (
            "ρ(θ) cos θ (1/°)".to_string(),
            "ρ(θ) sin θ (1/°)".to_string(),
        )
    } else if distribution {
        (
            format!("{} variable (rad or °)", a.name),
            "probability density".to_string(),
        )
    } else {
        (a.name.clone(), "height y (m)".to_string())
    };
    Ok(Chart {
        title: format!("{} ({table})", a.name),
        x_label,
        y_label,
        log_x: false,
        log_y: false,
        equal_axes: polar,
        legend: crate::plot::Legend::UpperRight,
        series,
    })
}

/// The closed curve (ρ cos θ, ρ sin θ) of a polar density over bins of direction `[lo, hi)` in
/// degrees, taken at the bin centres and mirrored through the origin (a direction and its
/// opposite are the same axis, so bins over [0°, 180°) give the whole curve).
fn polar_curve(bins: &[(f64, f64, f64)]) -> Vec<(f64, f64)> {
    let mirrored = bins.iter().map(|&(lo, hi, v)| (lo + 180.0, hi + 180.0, v));
    let mut p: Vec<(f64, f64)> = bins
        .iter()
        .copied()
        .chain(mirrored)
        .map(|(lo, hi, v)| {
            let t = (0.5 * (lo + hi)).to_radians();
            (v * t.cos(), v * t.sin())
        })
        .collect();
    if let Some(&first) = p.first() {
        p.push(first);
    }
    p
}

fn axis_name(x: PlotAxis) -> &'static str {
    match x {
        PlotAxis::Strain => "strain",
        PlotAxis::Step => "step",
        PlotAxis::Time => "time",
    }
}

/// The x axis label; the strain is named by the runs' experiment (γ = D_x/h of the shear
/// experiments, ε₁ of a biaxial test, Eq. 3.1).
fn axis_label(x: PlotAxis, runs: &[RunRow]) -> String {
    let kind = |r: &RunRow| {
        serde_json::from_str::<Value>(&r.params_json).ok()?["scene"]["kind"]
            .as_str()
            .map(str::to_string)
    };
    match x {
        PlotAxis::Strain => {
            let biaxial = runs
                .iter()
                .filter(|r| kind(r).as_deref() == Some("biaxial"));
            match biaxial.count() {
                0 => "shear strain γ".into(),
                n if n == runs.len() => "axial strain ε₁".into(),
                _ => "strain (γ of a shear, ε₁ of a biaxial test)".into(),
            }
        }
        PlotAxis::Step => "step".into(),
        PlotAxis::Time => Quantity::Time.label().into(),
    }
}

/// The y of `plot series`: a sampled quantity, or the difference or ratio of two (the thesis's
/// F₁₁ − F₂₂ is `fabric_yy-fabric_xx` of a biaxial test, F_s/F_n `shear_force/normal_force`).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Ordinate {
    One(Quantity),
    Difference(Quantity, Quantity),
    Ratio(Quantity, Quantity),
}

impl Ordinate {
    fn parse(text: &str) -> anyhow::Result<Self> {
        let two = |op: char| -> anyhow::Result<Option<(Quantity, Quantity)>> {
            match text.split_once(op) {
                Some((a, b)) => Ok(Some((parse_quantity(a.trim())?, parse_quantity(b.trim())?))),
                None => Ok(None),
            }
        };
        if let Some((a, b)) = two('/')? {
            return Ok(Ordinate::Ratio(a, b));
        }
        if let Some((a, b)) = two('-')? {
            return Ok(Ordinate::Difference(a, b));
        }
        Ok(Ordinate::One(parse_quantity(text.trim())?))
    }

    fn of(self, s: &crate::quantity::Sample) -> Option<f64> {
        match self {
            Ordinate::One(q) => s.get(q),
            Ordinate::Difference(a, b) => Some(s.get(a)? - s.get(b)?),
            Ordinate::Ratio(a, b) => {
                let d = s.get(b)?;
                (d != 0.0).then(|| s.get(a).map(|n| n / d)).flatten()
            }
        }
    }

    /// The axis label: a quantity's own; a difference in its first term's unit; a ratio of
    /// terms of one unit without one.
    fn label(self) -> String {
        let unit = |q: Quantity| q.label().split_once(" (").map(|(_, u)| format!(" ({u}"));
        match self {
            Ordinate::One(q) => q.label().to_string(),
            Ordinate::Difference(a, b) => format!(
                "{} − {}{}",
                a.column(),
                b.column(),
                unit(a).unwrap_or_default()
            ),
            Ordinate::Ratio(a, b) if unit(a) == unit(b) => {
                format!("{} / {}", a.column(), b.column())
            }
            Ordinate::Ratio(a, b) => format!(
                "{}{} / {}{}",
                a.column(),
                unit(a).unwrap_or_default(),
                b.column(),
                unit(b).unwrap_or_default()
            ),
        }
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

#[cfg(test)]
mod tests {
    use super::{labels, polar_curve, Ordinate};
    use crate::quantity::{Quantity, Sample};

    #[test]
    fn a_series_can_plot_a_difference_or_a_ratio_of_two_columns() {
        let mut s = Sample::at(10);
        s.set(Quantity::FabricYy, 2.5)
            .set(Quantity::FabricXx, 1.5)
            .set(Quantity::ShearForce, 3.0)
            .set(Quantity::NormalForce, 6.0);
        let d = Ordinate::parse("fabric_yy-fabric_xx").expect("difference");
        assert_eq!(d.of(&s), Some(1.0));
        assert_eq!(d.label(), "fabric_yy − fabric_xx");
        let r = Ordinate::parse("shear_force / normal_force").expect("ratio");
        assert_eq!(r.of(&s), Some(0.5));
        assert_eq!(r.label(), "shear_force / normal_force");
        let p = Ordinate::parse("deviatoric_stress-mean_stress").expect("difference");
        assert_eq!(p.label(), "deviatoric_stress − mean_stress (N/m)");
        // A missing column or a zero denominator leaves the sample out.
        assert_eq!(Ordinate::parse("sin_phi").expect("one").of(&s), None);
        s.set(Quantity::NormalForce, 0.0);
        assert_eq!(r.of(&s), None);
        let err = Ordinate::parse("shear_force/normal").expect_err("no such column");
        assert!(
            err.to_string()
                .contains("\"normal\" is not a sampled quantity"),
            "{err}"
        );
    }

    #[test]
    fn legend_labels_show_what_differs_by_its_short_name() {
        let keys = [
            (
                1,
                r#"{"scene.prepare.pressure":16000.0,"scene.prepare.seed":1,"material.mu":0.5}"#,
            ),
            (
                2,
                r#"{"scene.prepare.pressure":1.6e5,"scene.prepare.seed":1,"material.mu":0.5}"#,
            ),
            (
                3,
                r#"{"scene.prepare.pressure":16000.0,"scene.prepare.seed":2,"material.mu":0.25}"#,
            ),
        ];
        assert_eq!(
            labels(&keys),
            [
                "run 1 mu=0.5 pressure=16000 seed=1",
                "run 2 mu=0.5 pressure=160000 seed=1",
                "run 3 mu=0.25 pressure=16000 seed=2",
            ]
        );
        // Only one run, or nothing differs: every swept value is shown.
        assert_eq!(labels(&keys[..1]), ["run 1 mu=0.5 pressure=16000 seed=1"]);
        // Two keys ending alike keep their full names.
        let clash = [
            (4, r#"{"scene.seed":1,"scene.prepare.seed":2}"#),
            (5, r#"{"scene.seed":2,"scene.prepare.seed":3}"#),
        ];
        assert_eq!(
            labels(&clash),
            [
                "run 4 scene.prepare.seed=2 scene.seed=1",
                "run 5 scene.prepare.seed=3 scene.seed=2"
            ]
        );
        assert_eq!(labels(&[(6, "{}")]), ["run 6"]);
    }

    #[test]
    fn a_uniform_polar_density_is_a_closed_circle_of_its_value() {
        let bins: Vec<(f64, f64, f64)> = (0..18)
            .map(|k| (10.0 * k as f64, 10.0 * (k + 1) as f64, 1.0 / 180.0))
            .collect();
        let p = polar_curve(&bins);
        assert_eq!(p.len(), 37);
        assert_eq!(p.first(), p.last());
        for (x, y) in &p {
            assert!(((x * x + y * y).sqrt() - 1.0 / 180.0).abs() < 1e-15);
        }
        // The mirrored half points the other way.
        assert!((p[0].0 + p[18].0).abs() < 1e-15 && (p[0].1 + p[18].1).abs() < 1e-15);
    }

    #[test]
    fn an_anisotropic_density_is_longest_along_its_peak() {
        let bins: Vec<(f64, f64, f64)> = (0..18)
            .map(|k| {
                let c = (10.0 * k as f64 + 5.0).to_radians();
                (
                    10.0 * k as f64,
                    10.0 * (k + 1) as f64,
                    1.0 + 0.5 * (2.0 * c).cos(),
                )
            })
            .collect();
        let p = polar_curve(&bins);
        let far = p
            .iter()
            .max_by(|a, b| (a.0.hypot(a.1)).total_cmp(&b.0.hypot(b.1)))
            .expect("points");
        assert!(far.0.abs() > 5.0 * far.1.abs(), "peak along x: {far:?}");
    }
}
