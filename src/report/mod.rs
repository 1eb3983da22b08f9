//! Reports: a chapter of the thesis computed from a database and written as a markdown page
//! with its figures, so that a user's own sweep gets the same page as the project's study.

pub mod chapter3;
pub mod chapter5;
pub mod chapter6;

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
