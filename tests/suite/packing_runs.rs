//! The packing experiments through the runner: tests of one sweep share one prepared sample,
//! a `prepare` run ends at exactly that sample, snapshot tables are committed exactly once
//! across a kill and a resume, and bad preparation keys are refused with their place.

use crate::common::*;
use std::path::Path;
use std::time::Duration;

const BIAXIAL: &str = r#"
[job]
description = "biaxial, tiny"

[scene]
kind = "biaxial"
control = "strain"
strain_rate = 20.0
snapshots = [0.004, 0.012]
layers = 3

[scene.prepare]
nx = 6
ny = 6
pressure = 64.0e3
protocol = "dense"
seed = 3

[material]
kn = 1.6e8
kt_over_kn = 0.33
mu = 0.5
eps_n = 0.8
eps_t = 0.88
density = 1000.0
thickness = 0.01

[numerics]
dt_over_tc = 0.01

[run]
strain = 0.016
sample_every = 500
checkpoint_every = 1000

[sweep]
"scene.strain_rate" = [20.0, 30.0]
"#;

/// Everything a run committed, as text: samples and both snapshot tables.
fn output(db: &Path) -> String {
    [
        "SELECT * FROM samples ORDER BY run_id, step",
        "SELECT * FROM profiles ORDER BY run_id, step, name, bin",
        "SELECT * FROM distributions ORDER BY run_id, step, name, bin",
    ]
    .iter()
    .map(|sql| query(db, sql))
    .collect::<Vec<_>>()
    .join("\n")
}

/// The data curves of a plot SVG: polylines with more points than a grid line or a legend
/// swatch, as lists of points.
fn curves(svg: &Path) -> Vec<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(svg).expect("svg");
    let doc = roxmltree::Document::parse(&text).expect("the SVG parses");
    doc.descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .map(|n| {
            n.attribute("points")
                .unwrap_or("")
                .split_whitespace()
                .filter_map(|p| {
                    let (x, y) = p.split_once(',')?;
                    Some((x.parse().ok()?, y.parse().ok()?))
                })
                .collect::<Vec<(f64, f64)>>()
        })
        .filter(|p| p.len() > 2)
        .collect()
}

fn legend(svg: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(svg).expect("svg");
    let doc = roxmltree::Document::parse(&text).expect("the SVG parses");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .filter(|t| t.starts_with("run "))
        .collect()
}

/// `polydem plot profile|distribution` on the two runs' snapshots: one curve per run, a layer
/// profile with a point per layer, a polar distribution closed, `--strain` picking the
/// snapshot.
fn snapshot_plots(dir: &Path, db: &Path) {
    let plot = |what: &str, name: &str, extra: &[&str], out: &Path| {
        let mut c = polydem();
        c.args(["plot", what, name, "--job", "biaxial"])
            .args(extra)
            .arg("--db")
            .arg(db)
            .arg("--out")
            .arg(out);
        ok(c);
    };
    let profile = dir.join("profile.svg");
    plot("profile", "rotation_mean", &[], &profile);
    let lines = curves(&profile);
    assert_eq!(lines.len(), 2, "one profile per run");
    assert!(lines.iter().all(|l| l.len() == 3), "3 layers: {lines:?}");
    let names = legend(&profile);
    assert_eq!(names.len(), 2, "{names:?}");
    assert!(
        names.iter().all(|n| n.contains("at strain 0.012")),
        "{names:?}"
    );
    assert!(
        names.iter().any(|n| n.contains("strain_rate=20")),
        "{names:?}"
    );

    let polar = dir.join("polar.svg");
    plot(
        "distribution",
        "normal_polar",
        &["--strain", "0.004"],
        &polar,
    );
    let lines = curves(&polar);
    assert_eq!(lines.len(), 2, "one polar curve per run");
    let bins = count(
        db,
        "SELECT count(DISTINCT bin) FROM distributions WHERE name = 'normal_polar'",
    ) as usize;
    for l in &lines {
        assert_eq!(l.len(), 2 * bins + 1, "both halves and the closing point");
        assert_eq!(l.first(), l.last(), "a closed curve");
    }
    let names = legend(&polar);
    assert!(
        names.iter().all(|n| n.contains("at strain 0.004")),
        "{names:?}"
    );

    let mut c = polydem();
    c.args([
        "plot",
        "profile",
        "no_such_profile",
        "--job",
        "biaxial",
        "--db",
    ])
    .arg(db)
    .arg("--out")
    .arg(dir.join("none.svg"));
    let out = c.output().expect("polydem runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("recorded profiles \"no_such_profile\""),
        "{err}"
    );
    assert!(!dir.join("none.svg").exists(), "nothing written");
}

fn prepared(db: &Path) -> Vec<std::path::PathBuf> {
    let store = polydem::prepared::PreparedSamples::of_database(db);
    let dir = store.root();
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn a_sweep_shares_one_preparation_and_resumes_identically() {
    let dir = tempfile::tempdir().expect("tempdir");
    let job = write_job(dir.path(), "biaxial", BIAXIAL);
    let reference = dir.path().join("reference.db");
    ok(run_job(&job, &reference));
    let st = statuses(&reference);
    assert!(st.iter().all(|(_, s, _)| s == "done"), "{st:?}");
    // Two tests, one preparation.
    let stored = prepared(&reference);
    assert_eq!(stored.len(), 1, "{stored:?}");
    // Each test starts from the same prepared sample: the same e and Z at step 0.
    let starts = query(
        &reference,
        "SELECT void_ratio, coordination, fabric_xx FROM samples WHERE step = 0 ORDER BY run_id",
    );
    let rows: Vec<&str> = starts.lines().skip(1).collect();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0], rows[1], "both tests start from one sample");
    // Two snapshots per run, each with 3 layers × 3 profiles and 128 + 36 + 36 + 18 bins.
    assert_eq!(
        count(&reference, "SELECT count(*) FROM profiles"),
        2 * 2 * 9
    );
    assert_eq!(
        count(&reference, "SELECT count(*) FROM distributions"),
        2 * 2 * 218
    );
    assert_eq!(
        count(
            &reference,
            "SELECT count(*) FROM (SELECT run_id, step, name, sum(value * (hi - lo)) AS area \
             FROM distributions GROUP BY run_id, step, name HAVING abs(area - 1) > 1e-9)"
        ),
        0,
        "every distribution integrates to 1"
    );
    snapshot_plots(dir.path(), &reference);
    let want = output(&reference);

    // Killed (SIGKILL of the workers, then of the scheduler) and resumed: identical rows,
    // each snapshot once.
    let db = dir.path().join("killed.db");
    let mut child = background(run_job(&job, &db));
    assert!(wait_for_progress(&db, &mut child, Duration::from_secs(120)));
    while count(&db, "SELECT count(*) FROM checkpoints") < 2
        && child.try_wait().ok().flatten().is_none()
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    for pid in children(child.id()) {
        signal(pid, nix::sys::signal::Signal::SIGKILL);
    }
    signal(child.id(), nix::sys::signal::Signal::SIGKILL);
    let _ = child.wait();
    ok(run_job(&job, &db));
    assert_eq!(output(&db), want, "rows differ after a kill and a resume");
    assert_eq!(final_states(&db), final_states(&reference));
}

#[test]
fn a_prepare_run_ends_at_the_sample_the_tests_start_from() {
    let dir = tempfile::tempdir().expect("tempdir");
    let job = write_job(dir.path(), "biaxial", BIAXIAL);
    let db = dir.path().join("p.db");
    ok(run_job(&job, &db));
    let prepare = BIAXIAL
        .replace("kind = \"biaxial\"\ncontrol = \"strain\"\nstrain_rate = 20.0\nsnapshots = [0.004, 0.012]\nlayers = 3\n\n[scene.prepare]\n", "kind = \"prepare\"\n")
        .replace("strain = 0.016", "steps = 2000000")
        .replace("\"scene.strain_rate\" = [20.0, 30.0]", "");
    assert!(prepare.contains("kind = \"prepare\"\nnx = 6"), "{prepare}");
    let pjob = write_job(dir.path(), "prepare", &prepare);
    ok(run_job(&pjob, &db));
    // The prepare run ends by itself once relaxed, long before its step budget.
    let (status, step, total) = {
        let q = query(
            &db,
            "SELECT status, step, total_steps FROM runs WHERE json_extract(params, '$.scene.kind') = 'prepare'",
        );
        let l: Vec<String> = q
            .lines()
            .nth(1)
            .expect("row")
            .split(',')
            .map(String::from)
            .collect();
        (
            l[0].clone(),
            l[1].parse::<u64>().expect("step"),
            l[2].parse::<u64>().expect("total"),
        )
    };
    assert_eq!(status, "done");
    assert!(step < total, "ended at {step} of {total}");
    assert_eq!(
        query(&db, "SELECT phase FROM samples s JOIN runs r ON r.id = s.run_id WHERE json_extract(r.params, '$.scene.kind') = 'prepare' ORDER BY s.step DESC LIMIT 1").lines().nth(1),
        Some("3")
    );
    // Its final state is the stored sample, bitwise.
    let stored = prepared(&db);
    assert_eq!(stored.len(), 1);
    let sample = polydem::checkpoint::read(&stored[0].join(polydem::checkpoint::file_name(0)))
        .expect("stored sample reads")
        .world;
    let id: i64 = count(
        &db,
        "SELECT id FROM runs WHERE json_extract(params, '$.scene.kind') = 'prepare'",
    );
    let last = query(
        &db,
        &format!(
            "SELECT run_id, path FROM checkpoints WHERE run_id = {id} ORDER BY step DESC LIMIT 1"
        ),
    );
    let ckpt = checkpoint_path(&db, last.lines().nth(1).expect("checkpoint"));
    let ended = polydem::checkpoint::read(&ckpt)
        .expect("final checkpoint")
        .world;
    assert_eq!(
        polydem_engine::snapshot::state_hash(&ended).expect("hash"),
        polydem_engine::snapshot::state_hash(&sample).expect("hash"),
        "the prepare run and the tests' stored sample differ"
    );
    // A prepare run first: the tests then start from its sample, with the same results.
    let db2 = dir.path().join("prepare-first.db");
    ok(run_job(&pjob, &db2));
    assert_eq!(prepared(&db2).len(), 1, "the prepare run stored its sample");
    let stored = prepared(&db2)[0].join(polydem::checkpoint::file_name(0));
    let written = std::fs::metadata(&stored)
        .and_then(|m| m.modified())
        .expect("mtime");
    ok(run_job(&job, &db2));
    assert_eq!(
        std::fs::metadata(&stored)
            .and_then(|m| m.modified())
            .expect("mtime"),
        written,
        "the tests prepared again instead of starting from the prepare run's sample"
    );
    let tests = "SELECT s.step, s.void_ratio, s.sin_phi, s.coordination, s.fabric_xx \
                 FROM samples s JOIN runs r ON r.id = s.run_id \
                 WHERE json_extract(r.params, '$.scene.kind') = 'biaxial' \
                 ORDER BY json_extract(r.params, '$.scene.strain_rate'), s.step";
    assert_eq!(query(&db2, tests), query(&db, tests));
    // And the tests' first row has the e the preparation ended with.
    let e_prepared = query(
        &db,
        &format!("SELECT void_ratio FROM samples WHERE run_id = {id} ORDER BY step DESC LIMIT 1"),
    );
    let e_test = query(
        &db,
        "SELECT void_ratio FROM samples WHERE run_id = 1 AND step = 0",
    );
    assert_eq!(e_prepared.lines().nth(1), e_test.lines().nth(1));
}

#[test]
fn bad_preparation_keys_are_refused_with_their_place() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (from, to, expect) in [
        (
            "pressure = 64.0e3",
            "pressure = -5.0",
            vec!["scene.prepare.pressure", "pressure > 0"],
        ),
        (
            "strain_rate = 20.0\n",
            "",
            vec!["scene.strain_rate", "missing"],
        ),
        (
            "protocol = \"dense\"",
            "protocol = \"medium\"",
            vec!["medium"],
        ),
    ] {
        let text = BIAXIAL
            .replace(from, to)
            .replace("\"scene.strain_rate\" = [20.0, 30.0]", "");
        let job = write_job(dir.path(), "bad", &text);
        let db = dir.path().join("bad.db");
        let out = output_of(run_job(&job, &db));
        assert!(!out.status.success(), "{from} -> {to} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        for e in &expect {
            assert!(err.contains(e), "{from} -> {to}: {e:?} not in {err}");
        }
        assert!(!db.exists() || count(&db, "SELECT count(*) FROM runs") == 0);
    }
    // A loose preparation whose damping the integrator does not hold fails with the Δt to use.
    let text = BIAXIAL
        .replace(
            "protocol = \"dense\"",
            "protocol = \"loose\"\nloose_damping = 100.0",
        )
        .replace("\"scene.strain_rate\" = [20.0, 30.0]", "");
    let job = write_job(dir.path(), "unstable", &text);
    let db = dir.path().join("unstable.db");
    let out = output_of(run_job(&job, &db));
    assert!(!out.status.success());
    let error = query(&db, "SELECT error FROM runs");
    assert!(
        error.contains("loose_damping = 100") && error.contains("dt_over_tc <="),
        "{error}"
    );
}

fn output_of(mut c: std::process::Command) -> std::process::Output {
    c.output().expect("polydem runs")
}
