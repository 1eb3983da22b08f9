//! `polydem analyze relaxation`: the two-particle test of Sec. 6.2–6.3 read from the
//! `relaxation_runs` view and the `envelope` table, fitted per run, and summarised per model as
//! the admissible time step T_t (Eq. 6.3) and its geometric/Cundall ratio.

use crate::cli::RelaxationFitArgs;

/// Refuse a fitted range or tolerance that cannot be used, naming the option.
pub(crate) fn check_args(a: &RelaxationFitArgs) -> anyhow::Result<()> {
    if !(a.from >= 0.0 && a.to > a.from && a.to.is_finite()) {
        anyhow::bail!(
            "--from {} --to {}: the fitted range must satisfy 0 <= from < to (e-folds of decay)",
            a.from,
            a.to
        );
    }
    if !(a.tolerance > 0.0 && a.tolerance < 1.0) {
        anyhow::bail!(
            "--tolerance {}: allowed 0 < tolerance < 1 (relative)",
            a.tolerance
        );
    }
    Ok(())
}
