//! `polydem report chapter3` on biaxial tests that kept their states as frames (thesis
//! Sec. 3.3.2, Fig. 3.13): the shear band of the displacement since the start and of each
//! strain increment, beside the Mohr–Coulomb and Roscoe inclinations of the run's own φ and Ψ.
//! On the shipped small job the band must cross the sample diagonally and the dense samples
//! must dilate at their peak, less steeply than they resist (Ψ < φ); a damaged frame must stop
//! the report with the run and step named.

use crate::common::{ok, polydem, run_job};
use serde_json::Value;
use std::path::Path;

fn report(db: &Path, out: &Path) -> std::process::Output {
    let mut c = polydem();
    c.args(["report", "chapter3", "--db"])
        .arg(db)
        .arg("--out")
        .arg(out)
        .arg("--json");
    c.output().expect("polydem report")
}

#[test]
fn the_small_job_has_diagonal_bands_and_dilating_peaks() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("bands.db");
    let job = Path::new(env!("CARGO_MANIFEST_DIR")).join("jobs/shear-band-small.toml");
    // Two of its three seeds: the third adds 33 s of CPU and no other case.
    let mut run = run_job(&job, &db);
    run.args(["--only", "scene.prepare.seed=1,2"]);
    ok(run);
    let page = dir.path().join("page");
    let out = report(&db, &page);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).expect("utf8");
    let (_, json) = stdout.split_once('\n').expect("the page's path, then JSON");
    let s: Value = serde_json::from_str(json).expect("JSON summary");
    let runs = s["bands"]["runs"].as_array().expect("bands of the runs");
    assert_eq!(runs.len(), 2, "{}", s["bands"]);
    for r in runs {
        let id = r["run"].as_i64().unwrap();
        // ε₁ = 0.2 in steps of 0.001, and step 0.
        assert!(r["frames"].as_u64().unwrap() >= 200, "{r}");
        let total = &r["total"];
        assert!(
            (total["to"].as_f64().unwrap() - 0.2).abs() <= 0.002,
            "{total}"
        );
        let inclination = total["inclination"].as_f64().unwrap();
        let (phi, psi) = (
            r["peak"][0].as_f64().unwrap(),
            r["peak"][1].as_f64().unwrap(),
        );
        eprintln!(
            "run {id}: band at {inclination}° since the start, peak φ = {phi}°, Ψ = {psi}°, {} increments",
            r["increments"].as_array().unwrap().len()
        );
        // Measured on seeds 1–3: 41.5°, 28.5°, 40.5°; never along a wall. Seed 2, the
        // shallowest, is run.
        assert!((20.0..=70.0).contains(&inclination), "{r}");
        // One increment every 0.005 of strain to 0.2.
        assert!(r["increments"].as_array().unwrap().len() >= 35, "{r}");
        // Dense samples dilate at their peak, and by stress–dilatancy Ψ < φ (measured:
        // Ψ 12–23° against φ 40–42°), so θ_R < θ_C.
        assert!(psi > 2.0 && psi < phi, "{r}");
        assert!(page.join(format!("fig3-13-columns-run-{id}.png")).is_file());
    }
    let page_text = std::fs::read_to_string(page.join("chapter3.md")).expect("page");
    assert!(page_text.contains("## Shear bands (Sec. 3.3.2, Fig. 3.13)"));
    assert!(page.join("fig3-13-shear-bands.png").is_file());

    // A damaged frame: the report stops and names it, and the database is not touched.
    // ε₁ = 0.1 of the first run (the run folders sit beside the database as `bands.runs`).
    let victim = dir.path().join("bands.runs/run-1/ckpt-000000180000.bin");
    let mut bytes = std::fs::read(&victim).expect("the kept frame at ε₁ = 0.1");
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&victim, bytes).unwrap();
    let before = std::fs::read(&db).unwrap();
    let out = report(&db, &dir.path().join("page2"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("run 1: reading the state at step 180000"),
        "{err}"
    );
    assert_eq!(std::fs::read(&db).unwrap(), before);
}
