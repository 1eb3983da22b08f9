//! The shape study of the shear cell (thesis Sec. 4.3, Fig. 4.11–4.12 and 4.23): in the steady
//! state, elongated grains (λ = 2.3, stretched across the shear direction) sustain a higher
//! F_s/F_n at a higher coordination number and a larger void ratio than round ones (λ = 1).
//!
//! At 288 grains with k_n/p₀ = 1000 it takes about 26 minutes on two cores, so this test is run
//! by hand, not in CI: `cargo test --release --test suite shape_study -- --ignored --nocapture`.
//! It runs the shipped job `jobs/shape-shear-cell-medium.toml` through the binary; CI's
//! shear-cell test (`tests/suite/experiments.rs`) checks F_s/F_n and e at 192 grains, whose
//! grains are too soft for the thesis's Z.

use crate::common::*;

/// Steady-state means over γ ≥ 2 of each run: (λ, e, F_s/F_n, Z).
fn steady(db: &std::path::Path) -> Vec<(f64, f64, f64, f64)> {
    let csv = query(
        db,
        "SELECT p.lambda, avg(s.void_ratio), avg(s.shear_force) / avg(s.normal_force), \
         avg(s.coordination) FROM samples s JOIN packing_runs p \
         USING (run_id) WHERE s.strain >= 2 GROUP BY p.run_id ORDER BY p.lambda, p.seed",
    );
    csv.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.trim().parse().expect("a number"))
                .collect();
            (v[0], v[1], v[2], v[3])
        })
        .collect()
}

fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, var.sqrt())
}

#[test]
#[ignore]
fn elongated_grains_reach_a_larger_steady_void_ratio() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("shape.db");
    let mut run = polydem();
    run.arg("run")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/jobs/shape-shear-cell-medium.toml"
        ))
        .arg("--db")
        .arg(&db)
        .arg("--yes");
    ok(run);
    let rows = steady(&db);
    assert_eq!(rows.len(), 6, "{rows:?}");
    let pick = |lambda: f64, f: fn(&(f64, f64, f64, f64)) -> f64| -> Vec<f64> {
        rows.iter().filter(|r| r.0 == lambda).map(f).collect()
    };
    for r in &rows {
        eprintln!(
            "λ = {}: e {:.4}, F_s/F_n {:.3}, Z {:.2}",
            r.0, r.1, r.2, r.3
        );
    }
    let (e1, s1) = mean_sd(&pick(1.0, |r| r.1));
    let (e23, s23) = mean_sd(&pick(2.3, |r| r.1));
    // The difference of the means against its standard error over the seeds (Welch).
    let se = (s1 * s1 / 3.0 + s23 * s23 / 3.0).sqrt();
    eprintln!(
        "e: λ = 1 {e1:.4} ± {s1:.4}, λ = 2.3 {e23:.4} ± {s23:.4}; difference {:.1} SE",
        (e23 - e1) / se
    );
    assert!(
        e23 - e1 > 2.0 * se,
        "steady e: λ = 1 {e1} ± {s1}, λ = 2.3 {e23} ± {s23}"
    );
    let (f1, _) = mean_sd(&pick(1.0, |r| r.2));
    let (f23, _) = mean_sd(&pick(2.3, |r| r.2));
    assert!(f23 > f1, "F_s/F_n: λ = 1 {f1}, λ = 2.3 {f23}");
    let (z1, _) = mean_sd(&pick(1.0, |r| r.3));
    let (z23, _) = mean_sd(&pick(2.3, |r| r.3));
    assert!(z23 > z1, "Z: λ = 1 {z1}, λ = 2.3 {z23}");
}
