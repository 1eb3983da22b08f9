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
