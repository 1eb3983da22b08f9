//! `polydem report chapter4` on synthetic runs with known answers: isotropic compressions whose
//! relaxed e, Z, fabric and orientation follow known laws in λ, and shear cells whose steady
//! state, settling strain, rotation profile and rotation PDF follow the thesis's trends, recorded
//! through the library's `Store` API from the shipped jobs' text. The report must recover the
//! laws, pass every check on them, fail the strength trend on cells made to weaken with λ,
//! leave undecided what a selection cannot decide, and write nothing to the database.

use crate::common::records::{commit, record_job, runtime};
use crate::common::{ok, output, polydem, query, run_job};
use polydem::quantity::Quantity;
use polydem::store::{Sample, Store};
use polydem::table::{DistributionRow, ProfileRow, Tables};
use serde_json::Value;
use std::borrow::Cow;
use std::path::{Path, PathBuf};

/// A shipped job's text with `[sweep]` replaced by `sweep` and `nx = 24` by `nx`.
fn job_text(file: &str, nx: usize, sweep: &str) -> String {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(file))
        .expect("job file");
    let (head, _) = text.split_once("[sweep]").expect("a [sweep] section");
    head.replace("nx = 24", &format!("nx = {nx}")) + "[sweep]\n" + sweep
}

/// The relaxed compressions' laws: e_min = 0.20 + 0.02 λ, e_max = 0.30 + 0.05 λ, Z rising by
/// 0.3 per unit λ up to λ = 3 and flat after, F₁₁ − F₂₂ = ±0.1 (λ − 1) by axis.
const E_MIN: (f64, f64) = (0.20, 0.02);
const E_MAX: (f64, f64) = (0.30, 0.05);

fn relaxed_samples(protocol: &str, lambda: f64, axis: &str) -> Vec<Sample> {
    let (a, b) = if protocol == "dense" { E_MIN } else { E_MAX };
    let sign = if axis == "V" { 1.0 } else { -1.0 };
    let z = 4.0 + 0.3 * (lambda.min(3.0) - 1.0);
    let f = 0.1 * (lambda - 1.0) * sign;
    // Long axes along the stretch: the least moment of inertia about them.
    let (ixx, iyy) = if axis == "V" {
        (lambda, 1.0)
    } else {
        (1.0, lambda)
    };
    let mut preparing = Sample::at(100);
    preparing
        .set(Quantity::Phase, 1.0)
        .set(Quantity::VoidRatio, 0.9);
    let mut relaxed = Sample::at(200);
    relaxed
        .set(Quantity::Phase, 3.0)
        .set(Quantity::VoidRatio, a + b * lambda)
        .set(Quantity::Coordination, z)
        // The normals' fabric stands across the grains, the contact vectors' along them: the
        // report must read the latter.
        .set(Quantity::FabricXx, (z + f) / 2.0)
        .set(Quantity::FabricYy, (z - f) / 2.0)
        .set(Quantity::FabricXy, 0.0)
        .set(Quantity::FabricLXx, (z - f) / 2.0)
        .set(Quantity::FabricLYy, (z + f) / 2.0)
        .set(Quantity::FabricLXy, 0.0)
        .set(Quantity::InertiaXx, ixx)
        .set(Quantity::InertiaYy, iyy)
        .set(Quantity::InertiaXy, 0.0)
        .set(Quantity::InertiaAngle, if axis == "V" { 90.0 } else { 0.0 });
    vec![preparing, relaxed]
}

/// A shear cell to γ = 5 whose steady values rise with λ (or, `weakening`, whose F_s/F_n falls),
/// whose fabric and orientation settle over 0.2 λ of strain, whose grains turn by γ/(2λ) on
/// average in a zone that narrows with λ, and whose elongated grains' rotations pile up at whole
/// half-turns.
fn shear_run(lambda: f64, weakening: bool) -> (Vec<Sample>, Tables) {
    let elongated = lambda > 1.0;
    let strength = if weakening {
        0.6 - 0.03 * lambda
    } else {
        0.4 + 0.03 * lambda
    };
    let tau = 0.2 * lambda;
    let mut samples = Vec::new();
    for k in 0..=250 {
        let g = k as f64 * 0.02;
        let wiggle = 1e-4 * ((k * 7919 % 13) as f64 - 6.0);
        let approach = 1.0 - (-g / tau).exp();
        let fa = 0.1 + 0.05 * lambda;
        let ia = 0.03 * lambda;
        let (theta_f, theta_i) = if elongated {
            (20.0, 20.0)
        } else {
            (130.0, 0.0)
        };
        let mut s = Sample::at(100 * k as u64);
        s.set(Quantity::Strain, g)
            .set(
                Quantity::ShearForce,
                strength * (1.0 - (-g / 0.1).exp()) + wiggle,
            )
            .set(Quantity::NormalForce, 1.0)
            .set(Quantity::VoidRatio, 0.2 + 0.01 * lambda + wiggle)
            .set(
                Quantity::Coordination,
                3.0 + 0.2 * (lambda.min(2.3) - 1.0) + wiggle,
            )
            // Tensors whose deviators and anisotropies all grow as `approach`.
            .set(Quantity::FabricXx, 1.5 * (1.0 - 0.5 * fa * approach))
            .set(Quantity::FabricYy, 1.5 * (1.0 + 0.5 * fa * approach))
            .set(Quantity::FabricXy, 1.5 * fa * approach + wiggle)
            .set(Quantity::InertiaXx, 1.0 - 0.5 * ia * approach)
            .set(Quantity::InertiaYy, 1.0 + 0.5 * ia * approach)
            .set(Quantity::InertiaXy, ia * approach + wiggle)
            .set(Quantity::FabricAngle, theta_f)
            .set(Quantity::InertiaAngle, theta_i)
            .set(Quantity::StressAngle, 135.0)
            .set(Quantity::RotationMean, -g / (2.0 * lambda));
        samples.push(s);
    }
    let mut tables = Tables::default();
    let (zone, peak) = if elongated { (4, 0.65) } else { (6, 1.0) };
    for (step, g) in [(10_000u64, 2.0), (25_000, 5.0)] {
        for bin in 0..12u32 {
            let inside = (6 - zone / 2..6 + zone / 2).contains(&bin);
            let rate = if inside { peak } else { 0.1 };
            tables.profiles.push(ProfileRow {
                step,
                strain: Some(g),
                name: Cow::Borrowed("rotation_mean"),
                bin,
                position: 0.005 + 0.01 * f64::from(bin),
                value: Some(-rate * g),
                count: 20,
            });
        }
        let (lo, hi, bins) = polydem::experiment::packing::ROTATION_PDF_RANGE;
        let width = (hi - lo) / f64::from(bins);
        for bin in 0..bins {
            let x = lo + (f64::from(bin) + 0.5) * width;
            let smooth = (-(x + 1.0) * (x + 1.0) / 4.0).exp();
            let value = if elongated {
                smooth * (1.0 + (2.0 * x).cos())
            } else {
                smooth
            };
            tables.distributions.push(DistributionRow {
                step,
                strain: Some(g),
                name: Cow::Borrowed("rotation_pdf"),
                bin,
                lo: lo + f64::from(bin) * width,
                hi: lo + f64::from(bin + 1) * width,
                value,
                count: 1,
            });
        }
    }
    (samples, tables)
}

/// A dense biaxial test to ε₁ = 0.3: isotropic grains settle at one e, stretched ones keep
/// dilating; H peaks highest; V grains turn from 90° to 60°, H stay horizontal; the fabric
/// changes by 0.3 before the peak for isotropic grains and by 0.1 for stretched ones.
fn biaxial_samples(lambda: f64, axis: &str) -> Vec<Sample> {
    let elongated = lambda > 1.0;
    let peak = match (elongated, axis) {
        (false, _) => 0.45,
        (true, "H") => 0.5,
        _ => 0.4,
    };
    let f0 = match (elongated, axis) {
        (false, _) => 0.0,
        (true, "H") => -0.2,
        _ => 0.2,
    };
    let induced = if elongated { 0.1 } else { 0.3 };
    (0..=150)
        .map(|k| {
            let eps = k as f64 * 0.002;
            let rise = (eps / 0.05).min(1.0);
            let e = if elongated {
                0.2 + 0.2 * eps
            } else {
                0.2 + 0.05 * (1.0 - (-eps / 0.03).exp())
            };
            let theta = match (elongated, axis) {
                (true, "V") => 90.0 - 100.0 * eps,
                _ => 0.0,
            };
            let mut s = Sample::at(100 * k as u64);
            s.set(Quantity::Phase, 3.0)
                .set(Quantity::Strain, eps)
                .set(Quantity::SinPhi, peak * rise - 0.2 * (eps - 0.05).max(0.0))
                .set(Quantity::VoidRatio, e)
                .set(Quantity::FabricLXx, 2.0)
                .set(Quantity::FabricLYy, 2.0 + f0 + induced * rise)
                .set(Quantity::FabricLXy, 0.0)
                .set(Quantity::InertiaAngle, theta);
            s
        })
        .collect()
}

/// The catalogue: `iso` (isotropic compressions, λ = 1 … 4, V and H, dense and loose), `bx`
/// (dense biaxial tests of λ = 1, 2.3 V and 2.3 H), `cell`
/// (the shear cells of jobs/shape-shear-cell-lambda.toml) and `weak` (the same cells, 26 wide,
/// weakening with λ).
fn catalogue(dir: &Path) -> PathBuf {
    let db = dir.join("chapter4.db");
    runtime().block_on(async {
        let store = Store::open(&db).await.expect("store");
        let iso = job_text(
            "jobs/isotropic-compression.toml",
            30,
            "\"scene.protocol\" = [\"dense\", \"loose\"]\n\
             \"scene.lambda\" = [1.0, 1.5, 2.3, 3.0, 4.0]\n\
             \"scene.axis\" = [\"V\", \"H\"]\n",
        );
        for (id, params) in record_job(&store, "iso", &iso).await {
            let scene = &params["scene"];
            let samples = relaxed_samples(
                scene["protocol"].as_str().expect("protocol"),
                scene["lambda"].as_f64().expect("lambda"),
                scene["axis"].as_str().expect("axis"),
            );
            commit(&store, id, &samples, &Tables::default()).await;
        }
        let biaxial = job_text(
            "jobs/shape-biaxial.toml",
            20,
            "[[sweep.zip]]\n\
             \"scene.prepare.lambda\" = [1.0, 2.3, 2.3]\n\
             \"scene.prepare.axis\" = [\"V\", \"V\", \"H\"]\n",
        );
        for (id, params) in record_job(&store, "bx", &biaxial).await {
            let prepare = &params["scene"]["prepare"];
            let samples = biaxial_samples(
                prepare["lambda"].as_f64().expect("lambda"),
                prepare["axis"].as_str().expect("axis"),
            );
            commit(&store, id, &samples, &Tables::default()).await;
        }
        let sweep = "[[sweep.zip]]\n\
             \"scene.prepare.lambda\" = [1.0, 1.5, 2.3, 3.0, 4.0, 2.3, 2.3, 2.3]\n\
             \"scene.prepare.axis\" = [\"V\", \"V\", \"V\", \"V\", \"V\", \"H\", \"H\", \"V\"]\n\
             \"scene.prepare.random_rotation\" = [false, false, false, false, false, false, true, true]\n";
        for (name, nx, weakening) in [("cell", 24, false), ("weak", 26, true)] {
            let text = job_text("jobs/shape-shear-cell-lambda.toml", nx, sweep);
            for (id, params) in record_job(&store, name, &text).await {
                let lambda = params["scene"]["prepare"]["lambda"].as_f64().expect("lambda");
                let (samples, tables) = shear_run(lambda, weakening);
                commit(&store, id, &samples, &tables).await;
            }
        }
        store.close().await;
    });
    db
}

fn report(db: &Path, out: &Path, extra: &[&str]) -> std::process::Command {
    let mut c = polydem();
    c.args(["report", "chapter4", "--db"])
        .arg(db)
        .arg("--out")
        .arg(out)
        .args(extra);
    c
}

fn summary(c: std::process::Command) -> Value {
    let stdout = String::from_utf8(ok(c).stdout).expect("utf8");
    let (_, json) = stdout.split_once('\n').expect("the page's path, then JSON");
    serde_json::from_str(json).expect("JSON summary")
}

fn verdicts(s: &Value) -> Vec<(String, Value)> {
    s["checks"]
        .as_array()
        .expect("checks")
        .iter()
        .map(|c| {
            (
                c["source"].as_str().unwrap_or("").to_string(),
                c["pass"].clone(),
            )
        })
        .collect()
}

#[test]
fn the_chapter4_report_recovers_the_known_laws_and_checks_the_thesis_trends() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = catalogue(dir.path());
    let contents = "SELECT (SELECT count(*) FROM samples), (SELECT count(*) FROM profiles), \
                    (SELECT group_concat(status) FROM runs), (SELECT count(*) FROM sqlite_master)";
    let before = query(&db, contents);
    let out = dir.path().join("page");

    let bad = output(report(&db, &out, &["--from=-1"]));
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("--from -1"),
        "{bad:?}"
    );
    assert!(!out.exists(), "a refused report writes nothing");

    let s = summary(report(
        &db,
        &out,
        &["--where", "job IN ('iso', 'bx', 'cell')", "--json"],
    ));
    assert_eq!(s["runs"], 31, "{s}");
    let line = |name: &str| {
        let l = &s[name];
        (
            l["intercept"].as_f64().unwrap(),
            l["slope"].as_f64().unwrap(),
        )
    };
    let (a, b) = line("e_min");
    assert!(
        (a - E_MIN.0).abs() < 1e-9 && (b - E_MIN.1).abs() < 1e-9,
        "{}",
        s["e_min"]
    );
    let (a, b) = line("e_max");
    assert!(
        (a - E_MAX.0).abs() < 1e-9 && (b - E_MAX.1).abs() < 1e-9,
        "{}",
        s["e_max"]
    );
    // λ = 1 compressions count once per protocol and seed, whichever axis they were given.
    let isotropic = s["compressed"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["lambda"] == 1.0)
        .count();
    assert_eq!(isotropic, 2, "{}", s["compressed"]);
    // The compressions and biaxial tests carry the contact-vector fabric, the cells only the
    // normals' (as runs recorded before it).
    let normals: Vec<i64> = s["normal_fabric_runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect();
    let cells: Vec<i64> = s["shear"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["run"].as_i64().unwrap())
        .collect();
    assert_eq!(normals, cells, "{}", s["normal_fabric_runs"]);
    let checks = verdicts(&s);
    assert_eq!(checks.len(), 22, "{checks:?}");
    for (source, pass) in &checks {
        assert_eq!(pass, &Value::Bool(true), "{source}: {s}");
    }
    let shear = s["shear"].as_array().expect("shear");
    let one = shear.iter().find(|r| r["lambda"] == 1.0).expect("λ = 1");
    assert!((one["force_ratio"]["mean"].as_f64().unwrap() - 0.43).abs() < 1e-3);
    assert!((one["profile"]["width"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    assert!((one["profile"]["peak"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    let four = shear.iter().find(|r| r["lambda"] == 4.0).expect("λ = 4");
    // The fabric's anisotropy settles where a tenth of its change is left: γ = 0.8 ln 10.
    let settled = four["fabric_anisotropy"]["settling"]["at"]
        .as_f64()
        .unwrap_or_else(|| panic!("{}", four["fabric_anisotropy"]));
    assert!(
        (settled - 0.8 * 10f64.ln()).abs() <= 0.1 + 1e-9,
        "{settled}"
    );

    let page = std::fs::read_to_string(out.join("chapter4.md")).expect("page");
    assert!(
        page.contains("**22 of 22 checks pass, 0 fail, 0 cannot be decided"),
        "{page}"
    );
    for figure in [
        "fig4-2-density-coordination.png",
        "fig4-3-initial-anisotropy.png",
        "fig4-4-biaxial.png",
        "fig4-7-biaxial-directions.png",
        "fig4-11-force-void-ratio.png",
        "fig4-13-initial-orientation.png",
        "fig4-20-rotation-profile.png",
        "fig4-22-rotation-pdf.png",
        "fig4-23-critical-state.png",
        "fig4-24-evolution.png",
    ] {
        assert!(page.contains(figure), "{figure} not on the page");
        let bytes = std::fs::read(out.join(figure)).expect("figure");
        assert!(bytes.starts_with(b"\x89PNG"), "{figure}");
    }

    // Cells that weaken with λ fail the strength trend and pass the others of Sec. 4.3.5.
    let weak = summary(report(&db, &out, &["--where", "job = 'weak'", "--json"]));
    let strength = verdicts(&weak)
        .into_iter()
        .find(|c| c.0 == "Sec. 4.3.5, Fig. 4.23a")
        .expect("the strength trend");
    assert_eq!(strength.1, Value::Bool(false), "{weak}");
    let void = verdicts(&weak)
        .into_iter()
        .find(|c| c.0 == "Sec. 4.3.5, Fig. 4.23b")
        .expect("the void-ratio trend");
    assert_eq!(void.1, Value::Bool(true));

    // Two λ cannot decide a trend: the checks say so instead of passing.
    let two = summary(report(
        &db,
        &out,
        &["--where", "job = 'cell' AND lambda <= 1.5", "--json"],
    ));
    let trend = verdicts(&two)
        .into_iter()
        .find(|c| c.0 == "Sec. 4.3.5, Fig. 4.23b")
        .expect("the void-ratio trend");
    assert_eq!(trend.1, Value::Null, "{two}");

    assert_eq!(
        query(&db, contents),
        before,
        "the report changed the database"
    );
}

/// The shipped small compression job through the binary and the report, at λ = 1, 1.5 and 3
/// (6 samples of 100 grains, 160 s of CPU; its λ = 2.3, whose frictionless dense sample takes
/// 1.4·10⁶ steps to come to rest, would add 110 s): the trends of Sec. 4.1 that hold at that
/// size pass, and the two fabrics of the same V samples stand across each other, the contact
/// vectors' along the stretch as the thesis's (Fig. 4.3a), the normals' across it.
#[test]
fn the_small_compression_job_keeps_the_shape_trends_of_section_4_1() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("small.db");
    let job = Path::new(env!("CARGO_MANIFEST_DIR")).join("jobs/isotropic-compression-small.toml");
    let mut run = run_job(&job, &db);
    run.args(["--only", "scene.lambda=1.0,1.5,3.0"]);
    ok(run);
    let out = dir.path().join("page");
    let s = summary(report(&db, &out, &["--json"]));
    let pass = |source: &str, thesis_start: &str| {
        s["checks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| {
                c["source"] == source && c["thesis"].as_str().unwrap().starts_with(thesis_start)
            })
            .unwrap_or_else(|| panic!("{source}: {s}"))["pass"]
            .clone()
    };
    assert_eq!(
        pass("Sec. 4.1, Fig. 4.3", "the stretch axis controls"),
        Value::Bool(true),
        "{s}"
    );
    assert_eq!(
        pass("Sec. 4.1, Fig. 4.3a", "from close to zero"),
        Value::Bool(true),
        "{s}"
    );
    assert_eq!(
        pass("Sec. 4.1, Fig. 4.2a", "the difference"),
        Value::Bool(true),
        "{s}"
    );
    for line in ["e_min", "e_max"] {
        assert!(s[line]["slope"].as_f64().unwrap() > 0.0, "{line}: {s}");
    }
    let across = query(
        &db,
        "SELECT count(*) FROM samples s JOIN packing_runs p USING (run_id) \
         WHERE p.lambda >= 2.3 AND s.phase = 3 AND s.fabric_l_yy - s.fabric_l_xx > 0 \
         AND s.fabric_yy - s.fabric_xx < 0",
    );
    let stretched = query(
        &db,
        "SELECT count(*) FROM samples s JOIN packing_runs p USING (run_id) \
         WHERE p.lambda >= 2.3 AND s.phase = 3",
    );
    assert_eq!(
        across, stretched,
        "every stretched sample's two fabrics cross"
    );
    let n: i64 = stretched
        .lines()
        .last()
        .and_then(|l| l.trim().parse().ok())
        .expect("a count");
    assert_eq!(n, 2, "λ = 3, dense and loose: {stretched}");
}
