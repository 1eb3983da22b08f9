//! Reports: a chapter of the thesis computed from a database and written as a markdown page
//! with its figures, so that a user's own sweep gets the same page as the project's study.

pub mod chapter3;
pub mod chapter4;
pub mod chapter5;
pub mod chapter6;

/// "`command` (polydem 0.1.0, commit 0123456789ab)": what made a page, for its first lines.
pub fn made_by(command: &str) -> String {
    let commit = crate::provenance::this_build()
        .ok()
        .and_then(|b| b.commit.clone())
        .map_or("an unknown commit".to_string(), |c| {
            format!("commit {}", &c[..c.len().min(12)])
        });
    format!(
        "`{command}` (polydem {}, {commit})",
        env!("CARGO_PKG_VERSION")
    )
}

/// A chart on linear axes with its title, axis labels (units included), legend corner and
/// series: the shape of every figure of the reports.
pub fn chart(
    title: &str,
    x: &str,
    y: &str,
    legend: crate::plot::Legend,
    series: Vec<crate::plot::Series>,
) -> crate::plot::Chart {
    crate::plot::Chart {
        title: title.into(),
        x_label: x.into(),
        y_label: y.into(),
        log_x: false,
        log_y: false,
        equal_axes: false,
        legend,
        series,
    }
}

/// The (strain, value) points of `rows` that have both, in strain order: a run's series for a
/// figure or a fit.
pub fn series<R>(
    rows: &[R],
    strain: impl Fn(&R) -> Option<f64>,
    value: impl Fn(&R) -> Option<f64>,
) -> Vec<(f64, f64)> {
    let mut points: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| Some((strain(r)?, value(r)?)))
        .collect();
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    points
}

/// The head of a page's side-by-side table: each finding of the thesis, polydem's value, the
/// difference and the measured reason.
pub const SIDE_BY_SIDE: &str = "## Side by side with the thesis\n\n\
     | finding | thesis | polydem | difference | why |\n|---|---|---|---|---|";

/// Append the figures (file, caption) to the page and write it as `name` into `out`.
pub fn finish_page(
    mut md: String,
    figures: Vec<(String, String)>,
    out: &std::path::Path,
    name: &str,
) -> anyhow::Result<std::path::PathBuf> {
    use std::fmt::Write as _;
    let _ = writeln!(md, "\n## Figures\n");
    for (file, caption) in figures {
        let _ = writeln!(md, "![{caption}]({file})\n\n*{caption}*\n");
    }
    let path = out.join(name);
    std::fs::write(&path, md)?;
    Ok(path)
}

/// A number for the page: three significant digits, powers of ten as 10⁻ⁿ.
pub fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let e = x.abs().log10().floor() as i32;
    if (-2..4).contains(&e) {
        let digits = (2 - e).max(0) as usize;
        return format!("{x:.digits$}").replace('-', "−");
    }
    let m = x / 10f64.powi(e);
    let sup = superscript(e);
    if (m.abs() - 1.0).abs() < 5e-3 {
        format!("{}10{sup}", if m < 0.0 { "−" } else { "" })
    } else {
        format!("{}·10{sup}", format!("{m:.2}").replace('-', "−"))
    }
}

fn superscript(e: i32) -> String {
    e.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect()
}

/// One of the thesis's conclusions as a check on the runs.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Check {
    /// Where the thesis says it.
    pub source: &'static str,
    /// The conclusion, in the thesis's words or close to them.
    pub thesis: &'static str,
    /// What the runs give.
    pub measured: String,
    /// The rule that decides it.
    pub rule: String,
    /// Passes, fails, or `None` when the runs cannot decide it (a λ or an orientation missing).
    pub pass: Option<bool>,
    /// A measured reason for a difference from the thesis, where the report can give one.
    pub why: Option<String>,
}

/// The table of `checks`: where the thesis says it, its words, what the runs give, the
/// verdict, the rule and the measured reason for a difference.
pub fn checks_table(md: &mut String, checks: &[Check]) {
    use std::fmt::Write as _;
    let _ = writeln!(
        md,
        "| where | thesis | polydem | check | rule | why they differ |\n|---|---|---|---|---|---|"
    );
    for c in checks {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            c.source,
            c.thesis,
            c.measured,
            verdict(c.pass),
            c.rule,
            c.why.as_deref().unwrap_or("")
        );
    }
}

/// A check's verdict as the pages print it.
pub fn verdict(pass: Option<bool>) -> &'static str {
    match pass {
        Some(true) => "**passes**",
        Some(false) => "**fails**",
        None => "not decided",
    }
}

/// Spearman's rank correlation of (x, y), ties given their mean rank; `None` with fewer than
/// three points or no spread.
pub fn rank_correlation(points: &[(f64, f64)]) -> Option<f64> {
    if points.len() < 3 {
        return None;
    }
    let ranks = |v: Vec<f64>| -> Vec<f64> {
        let mut order: Vec<usize> = (0..v.len()).collect();
        order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        let mut i = 0;
        while i < order.len() {
            let mut j = i;
            while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
                j += 1;
            }
            for &k in &order[i..=j] {
                r[k] = (i + j) as f64 / 2.0;
            }
            i = j + 1;
        }
        r
    };
    let rx = ranks(points.iter().map(|p| p.0).collect());
    let ry = ranks(points.iter().map(|p| p.1).collect());
    let n = rx.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    (sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
}
