//! Every job file shipped in `jobs/` parses, checks and expands: a full-size study that only
//! fails when someone finally runs it for days is a bug found too late.

#[test]
fn every_shipped_job_file_expands() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("jobs");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("jobs/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let job =
                polydem::job::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(!job.runs.is_empty(), "{}: no runs", path.display());
            names.push((job.name, job.runs.len()));
        }
    }
    names.sort();
    // The thesis's studies, each full size beside a small one.
    for study in [
        "critical-state",
        "friction",
        "shape-shear-cell",
        "isotropic-compression",
        "chapter6-timestep",
        "chapter5",
    ] {
        for name in [study.to_string(), format!("{study}-small")] {
            assert!(
                names.iter().any(|(n, _)| *n == name),
                "jobs/{name}.toml missing: {names:?}"
            );
        }
    }
    let runs = |n: &str| names.iter().find(|(m, _)| m == n).map(|(_, r)| *r);
    assert_eq!(runs("critical-state"), Some(36));
    assert_eq!(runs("friction"), Some(75));
    assert_eq!(runs("friction-mu0"), Some(15));
    assert_eq!(runs("friction-fluctuations"), Some(6));
    assert_eq!(runs("shear-band"), Some(3));
    assert_eq!(runs("shear-band-small"), Some(3));
    assert_eq!(runs("sliding-dropoffs"), Some(21));
    assert_eq!(runs("shape-shear-cell"), Some(16));
    assert_eq!(runs("shape-shear-cell-orientation"), Some(3));
    assert_eq!(runs("shape-shear-cell-orientation-tall"), Some(2));
    assert_eq!(runs("isotropic-compression"), Some(60));
    assert_eq!(runs("chapter6-timestep"), Some(858));
    assert_eq!(runs("chapter6-timestep-small"), Some(84));
    assert_eq!(runs("chapter6-timestep-fine"), Some(12));
    // λ = 1, 2.3H, 2.3V × μ = 0, 0.5, 5 and two more seeds of λ = 1, μ = 0.5 (Fig. 5.7a).
    assert_eq!(runs("chapter5"), Some(11));
    assert_eq!(runs("chapter5-small"), Some(2));
    assert_eq!(runs("chapter5-rates"), Some(3));
    assert_eq!(runs("chapter5-variants"), Some(3));
    // 16 × 16 against 32 × 32; the geometric spring at the thesis's rate.
    assert_eq!(runs("chapter5-size"), Some(2));
    assert_eq!(runs("chapter5-spring"), Some(1));
}
