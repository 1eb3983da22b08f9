//! The chart of `analyze critical-state --plot`: the critical state line in its two projections
//! (thesis Figs. 3.11–3.12).

use super::*;
use crate::plot::{Chart, Colour, Legend, Series};

/// The critical state line in its two projections (Fig. 3.11–3.12): the steady void ratio e_cs
/// against p′_cs with the fitted e = e_ref exp(−n p′/p′_ref) (Eq. 3.6), and q_cs against p′_cs
/// with the line q = M p′ (Eq. 3.7); markers by preparation protocol and friction, stresses in
/// kN/m.
pub(super) fn critical_state_chart(
    runs: &[PackingRun],
    sections: &[Section],
) -> anyhow::Result<Vec<crate::plot::Chart>> {
    let pooled = sections
        .last()
        .and_then(|s| s.fits.first())
        .map(|f| &f.result)
        .context("the critical-state analysis gave no pooled result")?;
    let groups = steady_groups(runs, pooled);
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
    voids.extend(void_ratio_line(pooled, p_min, p_max));
    let mut stresses: Vec<Series> = groups
        .iter()
        .map(|(l, g)| (l, &g.1))
        .enumerate()
        .map(marker)
        .filter(|s| !s.points.is_empty())
        .collect();
    stresses.extend(stress_line(pooled, p_max));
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

/// Stresses are drawn in kN/m.
const KILO: f64 = 1e-3;

/// (p′, value) points of one group of runs.
type Points = Vec<(f64, f64)>;

/// The steady points by preparation protocol and friction: (p′_cs, e_cs) and (p′_cs, q_cs).
fn steady_groups(runs: &[PackingRun], pooled: &Value) -> BTreeMap<String, (Points, Points)> {
    let kilo = KILO;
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
    groups
}

/// The fitted critical state line e = e_ref exp(−n p′/p′_ref) (Eq. 3.6) over the points' range.
fn void_ratio_line(pooled: &Value, p_min: f64, p_max: f64) -> Option<Series> {
    let kilo = KILO;
    let fit = |key: &str| pooled[key].as_f64();
    let (e_ref, n, p_ref) = (fit("e_ref")?, fit("n")?, fit("p_ref")?);
    let line = (0..=40)
        .map(|k| {
            let p = p_min + (p_max - p_min) * k as f64 / 40.0;
            (p, e_ref * (-n * p / (p_ref * kilo)).exp())
        })
        .collect();
    Some(
        Series::dashed(
            format!(
                "e = {e_ref:.3} exp(−{n:.3} p′/p′_ref), p′_ref = {:.0} kN/m",
                p_ref * kilo
            ),
            line,
        )
        .coloured(Colour::Black),
    )
}

/// The fitted line q = M p′ (Eq. 3.7) from the origin.
fn stress_line(pooled: &Value, p_max: f64) -> Option<Series> {
    let fit = |key: &str| pooled[key].as_f64();
    let m = fit("m")?;
    Some(
        Series::dashed(
            format!(
                "q = {m:.3} p′ (φ_cs = {:.1}°)",
                fit("phi_cs").unwrap_or(f64::NAN)
            ),
            vec![(0.0, 0.0), (p_max, m * p_max)],
        )
        .coloured(Colour::Black),
    )
}
