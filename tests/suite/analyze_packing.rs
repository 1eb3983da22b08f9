//! `polydem analyze critical-state` and `analyze mohr-coulomb` on a catalogue of synthetic
//! runs with known answers: runs recorded through the library's `Store` API from job text (the
//! `slow_shear` kind, the only one on this branch, so p₀ is the measured fallback of the
//! `packing_runs` view: the mean stress of the first test-phase sample), samples built from a
//! known critical state line, stress ratio and friction law, and the binary run on them with a
//! `--where` selection. A separate test covers the view's parameter paths of the packing kinds
//! to come (`$.scene.prepare.pressure`, …) with parameters written as raw JSON.

use crate::common::records::{self, runtime};
use crate::common::{count, ok, output, polydem, query};
use polydem::quantity::Quantity;
use polydem::store::{NewRun, Sample, Store};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Deterministic pseudo-noise, uniform in [−1, 1) (splitmix64).
fn noise(k: usize, stream: u64) -> f64 {
    let mut z = (k as u64)
        .wrapping_add(stream.wrapping_mul(0x9e37_79b9_7f4a_7c15))
        .wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// The smoke job's text with `nx` cells across (so that the jobs' runs differ in their
/// parameters) and `sweep` as its `[sweep]` section.
fn job_text(nx: usize, sweep: &str) -> String {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/jobs/smoke-sweep.toml"
    ))
    .expect("smoke job");
    let (head, _) = text.split_once("[sweep]").expect("a [sweep] section");
    head.replace("nx = 16", &format!("nx = {nx}")) + "[sweep]\n" + sweep
}

/// Record the job `name` (its runs as `polydem run` would record them); returns each run's id
/// with its μ and seed.
async fn record_job(store: &Store, name: &str, text: &str) -> Vec<(i64, f64, u64)> {
    records::record_job(store, name, text)
        .await
        .into_iter()
        .map(|(id, params)| {
            let mu = params["material"]["mu"].as_f64().expect("μ");
            let seed = params["scene"]["seed"].as_u64().expect("a seed");
            (id, mu, seed)
        })
        .collect()
}

/// Commit `samples` of run `id` with one final checkpoint.
async fn commit(store: &Store, id: i64, samples: &[Sample]) {
    records::commit(store, id, samples, &Default::default()).await;
}

/// The critical state of the synthetic runs: e_cs = E_REF exp(−N p′_cs/p′_ref), q = M p′,
/// p′_cs = 1.5 p₀, so p′_ref = 1.5 × 16 kN/m.
const E_REF: f64 = 0.26;
const N: f64 = 0.1;
const M: f64 = 0.9;
const P_REF: f64 = 1.5 * 16e3;

/// Samples every 10 steps over ε ∈ [0, 0.4] approaching the critical state of confining
/// pressure `p0` (the first at ε = 0 isotropic at exactly p₀), with noise; `drifting` makes the
/// void ratio decrease throughout instead. `prepared` puts 20 preparation samples (phase 1,
/// with a mean stress far from p₀) first and marks the test's samples phase 3.
fn critical_samples(p0: f64, stream: u64, drifting: bool, prepared: bool) -> Vec<Sample> {
    let p_cs = 1.5 * p0;
    let e_cs = E_REF * (-N * p_cs / P_REF).exp();
    let mut out = Vec::new();
    let mut step = 0;
    if prepared {
        for k in 0..20 {
            let mut s = Sample::at(step);
            s.set(Quantity::Strain, 0.0)
                .set(Quantity::MeanStress, 1e6 + k as f64)
                .set(Quantity::DeviatoricStress, 0.0)
                .set(Quantity::SinPhi, 0.0)
                .set(Quantity::VoidRatio, 0.5)
                .set(Quantity::Phase, 1.0);
            out.push(s);
            step += 10;
        }
    }
    for k in 0..801 {
        let eps = 0.4 * k as f64 / 800.0;
        let n = |s: u64| {
            if k == 0 {
                0.0
            } else {
                noise(k, 10 * stream + s)
            }
        };
        let e = if drifting {
            0.25 - 0.2 * eps
        } else {
            e_cs - 0.03 * (-eps / 0.03).exp()
        } + 0.002 * n(1);
        let p = (p_cs + (p0 - p_cs) * (-eps / 0.02).exp()) * (1.0 + 0.01 * n(3));
        let q = M * p * (1.0 - (-eps / 0.01).exp()) * (1.0 + 0.02 * n(4));
        let mut s = Sample::at(step);
        s.set(Quantity::Strain, eps)
            .set(Quantity::VoidRatio, e)
            .set(Quantity::MeanStress, p)
            .set(Quantity::DeviatoricStress, q)
            .set(Quantity::SinPhi, q / (2.0 * p))
            .set(
                Quantity::Coordination,
                3.6 + 0.3 * (-eps / 0.03).exp() + 0.02 * n(5),
            )
            .set(Quantity::FabricXx, 1.75 + 0.005 * n(6))
            .set(Quantity::FabricYy, 1.85 + 0.005 * n(7))
            .set(Quantity::FabricXy, 0.1 + 0.005 * n(8));
        if prepared {
            s.set(Quantity::Phase, 3.0);
        }
        out.push(s);
        step += 10;
    }
    out
}

/// φ_peak of the synthetic friction law: the thesis's Fig. 3.15.
fn law(mu: f64) -> f64 {
    5.5 * mu.atan().to_degrees().powf(0.53) + 6.0
}

/// Samples of a test at confining σ₂ = p₀ whose peak (at ε = 0.05) is the circle tangent to
/// τ = c + σ tan φ; before and after it the mobilised sin φ is lower. With `boundary` the
/// samples carry σ₁, σ₂ (and p′, q, sin φ from them), otherwise only p′, q and sin φ.
fn peak_samples(p0: f64, phi_deg: f64, c: f64, boundary: bool) -> Vec<Sample> {
    let (sin, cos) = (phi_deg.to_radians().sin(), phi_deg.to_radians().cos());
    let sigma_1_peak = p0 * (1.0 + sin) / (1.0 - sin) + 2.0 * c * cos / (1.0 - sin);
    (0..201)
        .map(|k| {
            let eps = 0.3 * k as f64 / 200.0;
            // 1 at the peak sample (k = 33 is ε = 0.0495, the closest to 0.05), below elsewhere.
            let shape = if k == 33 {
                1.0
            } else {
                (1.0 - (-eps / 0.01).exp()) * (0.97 - 0.2 * ((eps - 0.05) / 0.25).powi(2))
            };
            let sigma_1 = p0 + (sigma_1_peak - p0) * shape;
            let (p, q) = (0.5 * (sigma_1 + p0), sigma_1 - p0);
            let mut s = Sample::at(10 * k as u64);
            s.set(Quantity::Strain, eps)
                .set(Quantity::MeanStress, p)
                .set(Quantity::DeviatoricStress, q)
                .set(Quantity::SinPhi, q / (2.0 * p))
                .set(Quantity::VoidRatio, 0.2);
            if boundary {
                s.set(Quantity::Sigma1, sigma_1).set(Quantity::Sigma2, p0);
            }
            s
        })
        .collect()
}

/// A catalogue with the critical-state job `csl` (4 runs: p₀ = 16, 32, 64 kN/m and a
/// still-drifting one at 32 kN/m) and the friction jobs `mc` (μ = 0.1, 0.25, 0.4, 0.55 ×
/// p₀ = 80, 160, 320 kN/m; c = 5 kN/m at μ = 0.4, else 0) and `mc1` (μ = 0.7 at one p₀).
fn catalogue(dir: &Path) -> PathBuf {
    let db = dir.join("packing.db");
    runtime().block_on(async {
        let store = Store::open(&db).await.expect("open");
        let csl = record_job(&store, "csl", &job_text(16, "scene.seed = [1, 2, 3, 4]\n")).await;
        for (id, _, seed) in csl {
            let (p0, drifting) = match seed {
                1 => (16e3, false),
                2 => (32e3, false),
                3 => (64e3, false),
                _ => (32e3, true),
            };
            commit(&store, id, &critical_samples(p0, seed, drifting, seed == 1)).await;
        }
        let mc = record_job(
            &store,
            "mc",
            &job_text(
                12,
                "material.mu = [0.1, 0.25, 0.4, 0.55]\nscene.seed = [1, 2, 3]\n",
            ),
        )
        .await;
        let single = record_job(
            &store,
            "mc1",
            &job_text(12, "material.mu = [0.7]\nscene.seed = [2]\n"),
        )
        .await;
        for (id, mu, seed) in mc.into_iter().chain(single) {
            let p0 = [80e3, 160e3, 320e3][seed as usize - 1];
            let c = if mu == 0.4 { 5e3 } else { 0.0 };
            commit(&store, id, &peak_samples(p0, law(mu), c, mu < 0.3)).await;
        }
        store.close().await;
    });
    db
}

fn analyze(db: &Path, args: &[&str]) -> std::process::Command {
    let mut c = polydem();
    c.arg("analyze")
        .arg(args[0])
        .arg("--db")
        .arg(db)
        .args(&args[1..]);
    c
}

fn json_out(c: std::process::Command) -> Vec<Value> {
    let out = ok(c);
    serde_json::from_slice(&out.stdout).expect("JSON output")
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

#[test]
fn critical_state_and_mohr_coulomb_recover_the_known_inputs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = catalogue(dir.path());

    // Critical state of the csl runs.
    let list = json_out(analyze(
        &db,
        &[
            "critical-state",
            "--where",
            "job = 'csl'",
            "--format",
            "json",
        ],
    ));
    assert_eq!(list.len(), 5, "four runs and the pooled fit: {list:?}");
    for (k, (p0, steady)) in [(16e3, "yes"), (32e3, "yes"), (64e3, "yes"), (32e3, "no")]
        .into_iter()
        .enumerate()
    {
        let r = &list[k];
        assert_eq!(r["run"], Value::from(k as i64 + 1));
        assert_eq!(r["label"], Value::from(format!("run {}", k + 1)));
        assert_eq!(r["steady"], steady, "{r}");
        // p₀ measured: the first test-phase sample (run 1's preparation samples excluded).
        assert_eq!(num(r, "p0"), p0, "{r}");
        assert_eq!(r["p0_source"], "measured");
        assert_eq!(r["kind"], "slow_shear");
        if steady == "no" {
            assert!(r["drifts"].is_array() && r.get("e_cs").is_none(), "{r}");
            continue;
        }
        let p_cs = 1.5 * p0;
        let e_cs = E_REF * (-N * p_cs / P_REF).exp();
        assert!((num(r, "e_cs") - e_cs).abs() < 0.001, "{r}");
        assert!(
            num(r, "e_cs_sd") > 0.0005 && num(r, "e_cs_sd") < 0.002,
            "{r}"
        );
        assert!((num(r, "p_cs") / p_cs - 1.0).abs() < 0.005, "{r}");
        assert!((num(r, "q_cs") / (M * p_cs) - 1.0).abs() < 0.01, "{r}");
        assert!((num(r, "sin_phi_cs") - M / 2.0).abs() < 0.005, "{r}");
        assert!((num(r, "z_cs") - 3.6).abs() < 0.01, "{r}");
        // A slow-shear run: the principal difference √((xx − yy)² + 4 xy²) = √0.05.
        assert!((num(r, "f_cs") - 0.05f64.sqrt()).abs() < 0.005, "{r}");
        assert!((num(r, "f_yy_minus_xx_cs") - 0.1).abs() < 0.002, "{r}");
        let start = num(r, "start_strain");
        assert!((0.05..0.2).contains(&start), "{r}");
        assert_eq!(
            r["samples"],
            Value::from(801 - (start / 0.0005).round() as i64)
        );
    }
    let pooled = &list[4];
    assert_eq!(pooled["run"], Value::Null);
    assert_eq!(pooled["steady_runs"], 3);
    assert!(
        (num(pooled, "p_ref") / P_REF - 1.0).abs() < 0.005,
        "{pooled}"
    );
    assert!((num(pooled, "e_ref") - E_REF).abs() < 0.003, "{pooled}");
    assert!((num(pooled, "n") - N).abs() < 0.01, "{pooled}");
    assert!((num(pooled, "m") - M).abs() < 0.01, "{pooled}");
    let phi_cs = (M / 2.0f64).asin().to_degrees();
    assert!((num(pooled, "phi_cs") - phi_cs).abs() < 0.5, "{pooled}");
    assert!(num(pooled, "m_se") > 0.0 && num(pooled, "n_se") > 0.0);
    // Recorded in fits as printed.
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM fits WHERE analysis = 'critical-state' AND selection = 'job = ''csl'''"
        ),
        5
    );
    let recorded = query(
        &db,
        "SELECT json_extract(result, '$.n'), json_extract(result, '$.m') FROM fits \
         WHERE analysis = 'critical-state' AND run_id IS NULL",
    );
    let line = recorded.lines().nth(1).expect("pooled row");
    let (n, m) = line.split_once(',').expect("two values");
    assert_eq!(n.parse::<f64>().ok(), pooled["n"].as_f64());
    assert_eq!(m.parse::<f64>().ok(), pooled["m"].as_f64());

    // The table names both parts and the drifting run.
    let table =
        String::from_utf8(ok(analyze(&db, &["critical-state", "--where", "job = 'csl'"])).stdout)
            .expect("utf8");
    eprintln!("{table}");
    assert!(table.contains("steady state of each run"), "{table}");
    assert!(table.contains("critical state line (Eq. 3.6)"), "{table}");
    assert!(
        table
            .lines()
            .any(|l| l.starts_with("run 4") && l.contains(" no ")),
        "{table}"
    );

    // Mohr–Coulomb over both friction jobs.
    let list = json_out(analyze(
        &db,
        &[
            "mohr-coulomb",
            "--where",
            "job IN ('mc', 'mc1')",
            "--format",
            "json",
        ],
    ));
    let runs: Vec<&Value> = list.iter().filter(|v| v["run"].is_i64()).collect();
    assert_eq!(runs.len(), 13);
    for r in &runs {
        let (mu, p0) = (num(r, "mu"), num(r, "p0"));
        assert!((num(r, "sigma_2") - p0).abs() < 1e-6 * p0, "{r}");
        assert!((num(r, "peak_strain") - 0.0495).abs() < 1e-9, "{r}");
        let expected = if mu < 0.3 {
            "sigma_1, sigma_2"
        } else {
            "p' +- q/2"
        };
        assert_eq!(r["stresses"], expected, "{r}");
    }
    let groups: Vec<&Value> = list
        .iter()
        .filter(|v| v["label"].as_str().is_some_and(|l| l.starts_with("mu ")))
        .collect();
    assert_eq!(groups.len(), 5, "{list:?}");
    for g in &groups {
        let mu = num(g, "mu");
        assert!((num(g, "phi_micro") - mu.atan().to_degrees()).abs() < 1e-12);
        assert!((num(g, "phi_peak") - law(mu)).abs() < 1e-6, "{g}");
        let c = if mu == 0.4 { 5e3 } else { 0.0 };
        assert!((num(g, "cohesion") - c).abs() < 1e-3, "{g}");
        if mu == 0.7 {
            assert_eq!(g["pressures"], 1);
            assert_eq!(g["cohesion_assumed_zero"], true);
            assert!(
                g["note"].as_str().is_some_and(|n| n.contains("c = 0")),
                "{g}"
            );
        } else {
            assert_eq!(g["pressures"], 3);
            assert_eq!(g["cohesion_assumed_zero"], false);
        }
    }
    let fl = list.last().expect("friction law");
    assert_eq!(fl["label"], "friction law");
    assert_eq!(fl["groups"], 5);
    assert!((num(fl, "a") - 5.5).abs() < 1e-3, "{fl}");
    assert!((num(fl, "b") - 0.53).abs() < 1e-4, "{fl}");
    assert!((num(fl, "d") - 6.0).abs() < 1e-3, "{fl}");
    assert!(num(fl, "thesis_rms") < 1e-6, "{fl}");
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM fits WHERE analysis = 'mohr-coulomb'"
        ),
        13 + 5 + 1
    );
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM fits WHERE analysis = 'mohr-coulomb' AND run_id IS NULL"
        ),
        6
    );
    // The table: three parts; every invocation records its fits.
    let table = String::from_utf8(
        ok(analyze(
            &db,
            &["mohr-coulomb", "--where", "job IN ('mc', 'mc1')"],
        ))
        .stdout,
    )
    .expect("utf8");
    eprintln!("{table}");
    for part in [
        "peak state of each run",
        "Mohr-Coulomb envelope per friction mu",
        "phi_peak = a phi_micro^b + d",
    ] {
        assert!(table.contains(part), "{table}");
    }
    assert!(
        table
            .lines()
            .any(|l| l.starts_with("mu 0.7") && l.contains("true")),
        "{table}"
    );
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM fits WHERE analysis = 'mohr-coulomb'"
        ),
        2 * (13 + 5 + 1)
    );
}

#[test]
fn selections_are_checked_and_cannot_write() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = catalogue(dir.path());
    let before = (
        query(&db, "SELECT * FROM runs ORDER BY id"),
        count(&db, "SELECT count(*) FROM samples"),
    );
    for analysis in ["critical-state", "mohr-coulomb"] {
        // A condition that is not SQL over the view: the error names it and the view.
        let out = output(analyze(&db, &[analysis, "--where", "pressure_kpa > 10"]));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "accepted: {err}");
        assert!(err.contains("--where \"pressure_kpa > 10\""), "{err}");
        assert!(err.contains("no such column: pressure_kpa"), "{err}");
        assert!(err.contains("packing_runs"), "{err}");
        // Nothing selected is an error too, naming the selection.
        let out = output(analyze(&db, &[analysis, "--where", "mu = 99"]));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains("no runs match"),
            "{err}"
        );
        // Statements that would write are refused and change nothing.
        for evil in [
            "1) ; DELETE FROM samples; SELECT * FROM packing_runs WHERE (1",
            "1) ; DELETE FROM samples; SELECT (1",
            "1; DELETE FROM runs",
            "run_id IN (SELECT run_id FROM packing_runs) AND (DELETE FROM runs) IS NULL",
        ] {
            let out = output(analyze(&db, &[analysis, "--where", evil]));
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(!out.status.success(), "{evil:?} accepted");
            assert!(err.contains(evil), "{evil:?}: {err}");
            assert_eq!(
                (
                    query(&db, "SELECT * FROM runs ORDER BY id"),
                    count(&db, "SELECT count(*) FROM samples"),
                ),
                before,
                "{evil:?} changed the catalogue"
            );
        }
    }
    let out = output(analyze(
        &db,
        &[
            "critical-state",
            "--where",
            "1) ; DELETE FROM samples; SELECT * FROM packing_runs WHERE (1",
        ],
    ));
    let err = String::from_utf8_lossy(&out.stderr);
    // Refused before SQLite sees it: a condition is one expression (the read-only connection
    // would refuse the write behind it too).
    assert!(
        err.contains("one SQL expression only"),
        "a statement after the condition was not refused: {err}"
    );
    // A bad rule is refused before any database is opened (or created).
    let missing = dir.path().join("missing.db");
    for (flag, value) in [
        ("--window", "0"),
        ("--tolerance", "-1"),
        ("--tolerance", "NaN"),
    ] {
        let arg = format!("{flag}={value}");
        let out = output(analyze(&missing, &["critical-state", &arg]));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{flag} {value} accepted");
        assert!(err.contains(&format!("{flag} {value}")), "{err}");
        assert!(!missing.exists(), "{flag} {value} created a database");
    }
    assert_eq!(
        count(&db, "SELECT count(*) FROM fits"),
        0,
        "a refused selection was recorded"
    );
}

/// The view reads the parameters of the packing kinds at their documented paths; a biaxial
/// run's fabric is the thesis's F₁₁ − F₂₂ = F_yy − F_xx.
#[test]
fn packing_runs_reads_the_prepare_parameters() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("biaxial.db");
    runtime().block_on(async {
        let store = Store::open(&db).await.expect("open");
        let job = store
            .ensure_job("biax", "jobs/biax.toml", "0", "")
            .await
            .expect("job");
        let params = serde_json::json!({
            "scene": {"kind": "biaxial", "prepare": {
                "pressure": 16000.0, "protocol": "dense", "lambda": 1.5, "seed": 7,
                "nx": 20, "ny": 30}},
            "material": {"mu": 0.3},
        });
        let ids = store
            .ensure_runs(
                job,
                &[NewRun {
                    run_key: "{}".into(),
                    params_json: params.to_string(),
                    swept: Vec::new(),
                    total_steps: 1000,
                    dt: 1e-4,
                }],
            )
            .await
            .expect("run");
        // Preparation (phase 0–2) then the test: the steady state and the fabric use phase 3.
        let samples: Vec<Sample> = (0..400)
            .map(|k| {
                let mut s = Sample::at(10 * k as u64);
                let (phase, eps) = if k < 100 {
                    ((k / 34) as f64, 0.0)
                } else {
                    (3.0, 0.3 * (k - 100) as f64 / 299.0)
                };
                s.set(Quantity::Phase, phase)
                    .set(Quantity::Strain, eps)
                    .set(Quantity::VoidRatio, 0.2 + 0.001 * noise(k, 1))
                    .set(Quantity::MeanStress, 20e3 * (1.0 + 0.01 * noise(k, 2)))
                    .set(
                        Quantity::DeviatoricStress,
                        16e3 * (1.0 + 0.02 * noise(k, 3)),
                    )
                    .set(Quantity::FabricXx, if phase < 3.0 { 2.0 } else { 1.7 })
                    .set(Quantity::FabricYy, if phase < 3.0 { 2.0 } else { 1.9 });
                s
            })
            .collect();
        commit(&store, ids[0], &samples).await;
        store.close().await;
    });
    let view = query(
        &db,
        "SELECT run_id, job, kind, p0, p0_source, mu, lambda, protocol, seed, grains, status \
         FROM packing_runs",
    );
    assert_eq!(
        view.lines().nth(1),
        Some("1,biax,biaxial,16000.0,parameter,0.3,1.5,dense,7,600,done"),
        "{view}"
    );
    let list = json_out(analyze(
        &db,
        &[
            "critical-state",
            "--where",
            "kind = 'biaxial' AND protocol = 'dense'",
            "--format",
            "json",
        ],
    ));
    let r = &list[0];
    assert_eq!(r["steady"], "yes", "{r}");
    assert_eq!(num(r, "p0"), 16e3);
    assert!((num(r, "f_cs") - 0.2).abs() < 1e-9, "{r}");
    assert!(
        r["f_definition"]
            .as_str()
            .is_some_and(|d| d.contains("F11-F22")),
        "{r}"
    );
    assert_eq!(num(r, "samples_used"), 300.0);
    // One run: M from one point, no critical state line.
    let pooled = &list[1];
    assert!((num(pooled, "m") - 0.8).abs() < 0.02, "{pooled}");
    assert!(pooled["csl_error"].is_string(), "{pooled}");
}

/// `report chapter3` on the same catalogue: the critical state line, M and the friction law it
/// states beside the thesis's are the known inputs, per sample size (the `csl` and `mc` jobs
/// differ in nx), with their figures, and nothing is written to the database.
#[test]
fn the_chapter3_report_recovers_the_known_inputs_beside_the_thesis() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = catalogue(dir.path());
    let contents = "SELECT (SELECT count(*) FROM fits), (SELECT count(*) FROM samples), \
                    (SELECT group_concat(status) FROM runs), (SELECT count(*) FROM sqlite_master)";
    let before = query(&db, contents);
    let out = dir.path().join("page");
    let report = |extra: &[&str]| {
        let mut c = polydem();
        c.args(["report", "chapter3", "--db"])
            .arg(&db)
            .args(["--where", "job IN ('csl', 'mc', 'mc1')", "--out"])
            .arg(&out)
            .args(extra);
        c
    };
    let bad = output(report(&["--tolerance=-1"]));
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("--tolerance -1"),
        "{bad:?}"
    );
    assert!(!out.exists(), "a refused report writes nothing");

    let stdout = String::from_utf8(ok(report(&["--json"])).stdout).expect("utf8");
    let (path, json) = stdout.split_once('\n').expect("the page's path, then JSON");
    assert_eq!(Path::new(path), out.join("chapter3.md"));
    let summary: Value = serde_json::from_str(json).expect("JSON summary");
    assert_eq!(summary["runs"], 17);
    let sizes = summary["sizes"].as_array().expect("sizes");
    assert_eq!(sizes.len(), 2, "nx = 12 and 16: {summary}");
    let csl = sizes
        .iter()
        .flat_map(|s| s["critical"].as_array().into_iter().flatten())
        .find(|c| c["steady_runs"] == 3)
        .expect("the csl job's critical state");
    let line = &csl["csl"];
    assert!(
        (line["e_ref"][0].as_f64().unwrap() - E_REF).abs() < 0.003,
        "{csl}"
    );
    assert!((line["n"][0].as_f64().unwrap() - N).abs() < 0.01, "{csl}");
    assert!((line["p_ref"].as_f64().unwrap() / P_REF - 1.0).abs() < 0.005);
    assert!(
        (csl["m"]["m"][0].as_f64().unwrap() - M).abs() < 0.01,
        "{csl}"
    );
    assert!(
        (csl["z_cs"][0].as_f64().unwrap() - 3.6).abs() < 0.01,
        "{csl}"
    );
    let friction = sizes
        .iter()
        .find(|s| s["friction"].as_array().is_some_and(|f| f.len() == 5))
        .expect("the mc jobs' size");
    for f in friction["friction"].as_array().unwrap() {
        let mu = f["mu"].as_f64().unwrap();
        let phi = f["phi_peak"][0].as_f64().unwrap();
        assert!((phi - law(mu)).abs() < 1e-6, "{f}");
    }
    let abd = &friction["law"]["abd"];
    assert!((abd[0].as_f64().unwrap() - 5.5).abs() < 1e-3, "{friction}");
    assert!((abd[1].as_f64().unwrap() - 0.53).abs() < 1e-4, "{friction}");
    assert!((abd[2].as_f64().unwrap() - 6.0).abs() < 1e-3, "{friction}");
    assert!(friction["thesis_rms"].as_f64().unwrap() < 1e-6);

    let page = std::fs::read_to_string(out.join("chapter3.md")).expect("page");
    for row in [
        "| M = q/p′ = 2 sin φ_cs, Eq. 3.7",
        "| one critical state line for dense and loose, Eq. 3.6",
        "| φ_peak at μ = 0.55 from the Mohr–Coulomb envelope",
        "| φ_peak = a φ_micro^b + d (Fig. 3.15, N = 400) | 5.5 φ^0.53 + 6 | 5.50 φ^0.530 + 6.00",
    ] {
        assert!(page.contains(row), "{row} missing:\n{page}");
    }
    for figure in [
        "fig3-11-critical-state-line.png",
        "fig3-14-mohr-coulomb.png",
        "fig3-15-friction-law.png",
    ] {
        assert!(page.contains(figure), "{figure} not on the page");
        let bytes = std::fs::read(out.join(figure)).expect("figure");
        assert!(bytes.starts_with(b"\x89PNG"), "{figure}");
    }
    assert_eq!(
        query(&db, contents),
        before,
        "the report changed the database"
    );
}
