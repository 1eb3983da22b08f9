//! What the packing analyses (thesis Sec. 3.3) print of a run, and their checks of the command
//! line. The runs themselves and what they measure are the Chapter 3 report's
//! (`report::chapter3::{data, models}`), which these analyses print.

use super::*;

/// The parameters every result of the run carries.
pub(super) fn describe(run: &PackingRun) -> Value {
    json!({
        "kind": run.kind,
        "p0": run.p0,
        "p0_source": run.p0_source,
        "mu": run.mu,
        "protocol": run.protocol,
        "status": run.status,
    })
}

/// Refuse a bad `--tolerance` or `--window` before reading anything.
pub(crate) fn check_rule(rule: &SteadyRule) -> anyhow::Result<()> {
    if !(rule.min_span.is_finite() && rule.min_span > 0.0) {
        anyhow::bail!(
            "--window {}: the window is a strain span > 0 (e.g. 0.05)",
            rule.min_span
        );
    }
    if !(rule.tolerance.is_finite() && rule.tolerance >= 0.0) {
        anyhow::bail!(
            "--tolerance {}: the tolerance is a number of fluctuations >= 0 (e.g. 2)",
            rule.tolerance
        );
    }
    Ok(())
}

/// A mean and standard deviation as `name` and `name_sd` in `v`.
pub(super) fn put_stat(v: &mut Value, name: &str, stat: Option<(f64, f64)>) {
    if let Some((mean, sd)) = stat {
        v[name] = json!(mean);
        v[format!("{name}_sd")] = json!(sd);
    }
}

/// A drift report as JSON.
pub(super) fn drift_json(d: &critical_state::Drift) -> Value {
    json!({
        "series": d.name,
        "drift": d.drift,
        "offset": d.offset,
        "fluctuation": d.fluctuation,
        "allowed": d.allowed,
        "window_start": d.window_start,
    })
}
