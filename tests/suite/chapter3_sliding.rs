//! `polydem report chapter3` on stress-controlled biaxial tests (thesis Sec. 3.2): the
//! drop-offs of the sliding contacts n_s. On synthetic runs with known collapse times the
//! report must find every drop-off, their frequency falling with μ, the first one later for
//! bigger samples and γ jumping across each, and keep the tests out of the critical-state
//! study; on the shipped small job, n_s must collapse only when σ₁ nears the peak strength.

use crate::common::records::{commit, record_job, runtime};
use crate::common::{ok, polydem, run_job};
use polydem::quantity::Quantity;
use polydem::store::{Sample, Store};
use polydem::table::Tables;
use serde_json::Value;
use std::path::Path;

fn shipped(file: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).expect("job file")
}

/// Sample interval (s) and duration of the synthetic tests.
const DT: f64 = 1e-4;
const DURATION: f64 = 0.125;
/// Samples n_s stays at zero after a collapse, while γ jumps by [`JUMP`].
const LOW: usize = 5;
const JUMP: f64 = 0.002;

/// The waiting time between collapses: growing with μ up to 0.6, then constant (Fig. 3.7).
fn wait(mu: f64) -> f64 {
    0.01 * (1.0 + 4.0 * mu.min(0.5))
}

/// The first collapse: later for bigger samples (Fig. 3.2).
fn first(grains: f64) -> f64 {
    0.02 + 2e-5 * grains
}

/// n_s climbing at 4/s from 0.05 and collapsing to 0 at `first`, `first + w`, …; γ growing at
/// 0.01/s and by `JUMP` over each low stretch.
fn sawtooth(first: f64, w: f64) -> Vec<Sample> {
    let mut out = Vec::new();
    let (mut since, mut low, mut jumps, mut next) = (0.0, 0usize, 0.0, first);
    let mut k = 0u64;
    loop {
        let t = k as f64 * DT;
        if t > DURATION {
            break;
        }
        if t >= next {
            low = LOW;
            next += w;
        }
        let ns = if low > 0 {
            low -= 1;
            jumps += JUMP / LOW as f64;
            if low == 0 {
                since = t;
            }
            0.0
        } else {
            (0.05 + 4.0 * (t - since)).min(0.6)
        };
        let gamma = 0.01 * t + jumps;
        let mut s = Sample::at(100 * k);
        s.set(Quantity::Time, t)
            .set(Quantity::Phase, 3.0)
            .set(Quantity::Strain, 0.5 * gamma)
            .set(Quantity::Strain1, 0.5 * gamma)
            .set(Quantity::Strain2, -0.5 * gamma)
            .set(Quantity::SlidingFraction, ns)
            .set(Quantity::MeanStress, 64e3)
            .set(Quantity::SinPhi, 0.2);
        out.push(s);
        k += 1;
    }
    out
}

fn report(db: &Path, out: &Path, extra: &[&str]) -> Value {
    let mut c = polydem();
    c.args(["report", "chapter3", "--db"])
        .arg(db)
        .arg("--out")
        .arg(out)
        .arg("--json")
        .args(extra);
    let stdout = String::from_utf8(ok(c).stdout).expect("utf8");
    let (_, json) = stdout.split_once('\n').expect("the page's path, then JSON");
    serde_json::from_str(json).expect("JSON summary")
}

#[test]
fn the_report_finds_the_drop_offs_and_the_thesis_trends_in_them() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("c3.db");
    let rt = runtime();
    rt.block_on(async {
        let store = Store::open(&db).await.expect("store");
        for (id, params) in record_job(
            &store,
            "sliding-dropoffs",
            &shipped("jobs/sliding-dropoffs.toml"),
        )
        .await
        {
            let nx = params["scene"]["prepare"]["nx"].as_f64().unwrap();
            let mu = params["material"]["mu"].as_f64().unwrap();
            commit(
                &store,
                id,
                &sawtooth(first(nx * nx), wait(mu)),
                &Tables::default(),
            )
            .await;
        }
        // A strain-controlled test belongs to the critical-state study, not to Sec. 3.2.
        let strain = shipped("jobs/critical-state-small.toml");
        let (head, _) = strain.split_once("[sweep]").expect("sweep");
        for (id, _) in record_job(&store, "bx", head).await {
            commit(&store, id, &sawtooth(0.05, 0.02), &Tables::default()).await;
        }
    });
    let s = report(&db, &dir.path().join("page"), &[]);
    let sliding = &s["sliding"];
    let runs = sliding["runs"].as_array().expect("runs");
    // Seven tests of each of three seeds.
    assert_eq!(
        runs.len(),
        21,
        "only the stress-controlled tests: {sliding}"
    );
    let sized: i64 = s["sizes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|z| z["runs"].as_i64().unwrap())
        .sum();
    assert_eq!(
        sized, 1,
        "the critical-state study has the strain-controlled test only"
    );
    for r in runs {
        let grains = r["grains"].as_f64().unwrap();
        let mu = r["mu"].as_f64().unwrap();
        let expected = ((DURATION - first(grains)) / wait(mu)).floor() as usize + 1;
        let events = r["events"].as_array().unwrap();
        assert_eq!(events.len(), expected, "{r}");
        assert_eq!(r["complete"].as_u64().unwrap() as usize, expected, "{r}");
        // It falls from the sample before the collapse.
        let start = events[0]["start"].as_f64().unwrap();
        assert!((start - (first(grains) - DT)).abs() <= DT + 1e-12, "{r}");
        let waits: Vec<f64> = r["waits"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| w.as_f64().unwrap())
            .collect();
        assert!(
            waits.iter().all(|w| (w - wait(mu)).abs() <= DT + 1e-12),
            "{waits:?}"
        );
    }
    for g in sliding["groups"].as_array().unwrap() {
        assert_eq!(
            g["runs"].as_u64(),
            Some(3),
            "the seeds pool into one group: {g}"
        );
        let f = g["characteristic"].as_f64().unwrap();
        let mu = g["mu"].as_f64().unwrap();
        assert!((f * wait(mu) - 1.0).abs() < 0.02, "{g}");
    }
    let checks = sliding["checks"].as_array().unwrap();
    assert_eq!(checks.len(), 7);
    for c in &checks[..4] {
        assert_eq!(c["pass"], Value::Bool(true), "{c}");
    }
    // Within a test: waiting times constant up to the sampling do not fall in time, every
    // collapse is complete (nothing to compare), and the first peak of n_s, climbing from the
    // test's start, is the highest.
    assert_eq!(checks[4]["pass"], Value::Bool(false), "{}", checks[4]);
    assert_eq!(checks[5]["pass"], Value::Null, "{}", checks[5]);
    assert_eq!(checks[6]["pass"], Value::Bool(false), "{}", checks[6]);
    let page = std::fs::read_to_string(dir.path().join("page/chapter3.md")).expect("page");
    assert!(page.contains("## Small deformation: the drop-offs of the sliding contacts"));
    for fig in [
        "fig3-2-sliding-contacts.png",
        "fig3-6-dropoff-frequency.png",
        "fig3-7-characteristic-frequency.png",
    ] {
        assert!(dir.path().join("page").join(fig).exists(), "{fig}");
    }

    // Frequencies made to rise with μ fail the Fig. 3.7 check, the others still pass.
    let flipped = dir.path().join("flipped.db");
    rt.block_on(async {
        let store = Store::open(&flipped).await.expect("store");
        for (id, params) in record_job(
            &store,
            "sliding-dropoffs",
            &shipped("jobs/sliding-dropoffs.toml"),
        )
        .await
        {
            let mu = params["material"]["mu"].as_f64().unwrap();
            commit(
                &store,
                id,
                &sawtooth(0.03, wait(0.6 - mu.min(0.5))),
                &Tables::default(),
            )
            .await;
        }
    });
    let s = report(&flipped, &dir.path().join("flipped"), &[]);
    let verdicts: Vec<(String, Value)> = s["sliding"]["checks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["source"].as_str().unwrap().to_string(), c["pass"].clone()))
        .collect();
    assert_eq!(verdicts[2].1, Value::Bool(false), "{verdicts:?}");
    assert_eq!(verdicts[0].1, Value::Bool(true), "{verdicts:?}");
}

#[test]
fn the_sliding_contacts_collapse_only_near_the_peak_strength() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("small.db");
    let job = Path::new(env!("CARGO_MANIFEST_DIR")).join("jobs/sliding-dropoffs-small.toml");
    ok(run_job(&job, &db));
    let s = report(&db, &dir.path().join("page"), &[]);
    let runs = s["sliding"]["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 2, "{}", s["sliding"]);
    // Stress-controlled tests that keep no frames have no shear-band section.
    assert!(s["bands"].is_null(), "{}", s["bands"]);
    for r in runs {
        let peak = r["peak"].as_f64().unwrap();
        let events = r["events"].as_array().unwrap().len();
        let complete = r["complete"].as_u64().unwrap();
        let jumps: Vec<f64> = r["gamma_jumps"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(Value::as_f64)
            .collect();
        eprintln!(
            "Δσ = {}: largest n_s {peak:.3}, {events} drop-offs, {complete} complete, γ jumps {jumps:?}",
            r["delta_sigma"]
        );
        // n_s grows with the stress whatever Δσ (measured: 0.55 and 0.61).
        assert!(peak > 0.4, "{r}");
        if r["delta_sigma"].as_f64().unwrap() < 1.2 {
            assert_eq!(events, 0, "no collapse at φ ≤ 19.5°: {r}");
        } else {
            // Measured: 1 drop-off, complete (n_s to 0.03); γ grows 4.3 times faster across
            // it than between drop-offs.
            assert!(complete >= 1, "{r}");
            assert!(jumps.iter().any(|&j| j >= 3.0), "{r}");
        }
    }
}
