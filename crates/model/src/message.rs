//! Numbers as messages and tables written for people show them.

/// A number for a message: plain when it reads well, in scientific notation when it is very
/// large or small (`1e300`, not three hundred digits).
pub fn num(v: f64) -> String {
    let a = v.abs();
    if v != 0.0 && a.is_finite() && !(1e-3..1e6).contains(&a) {
        format!("{v:.4e}")
    } else if a.is_finite() && v.fract() != 0.0 {
        format!("{:.6}", v)
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        format!("{v}")
    }
}
