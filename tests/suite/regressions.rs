//! Defects found by probing the runner as a new user would, each pinned by a test: foreign
//! files, broken pipes, quiet failures, misleading messages, job files whose errors pointed at
//! the wrong place, runs whose last step went unsampled.

use crate::common::*;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Stdio;

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The command ended with success and did not panic.
fn assert_quiet_success(out: std::process::Output) {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        stderr(&out)
    );
    assert!(!stderr(&out).contains("panicked"), "{}", stderr(&out));
}

/// A catalogue of the smoke job (two short runs).
fn catalogue(steps: u64) -> (Scratch, std::path::PathBuf) {
    let s = Scratch::new(steps);
    let db = s.db("catalogue");
    ok(s.run(&db));
    (s, db)
}

#[test]
fn query_and_status_end_quietly_when_the_reader_goes_away() {
    let (_s, db) = catalogue(1_000);
    // A result far larger than a pipe's buffer, read one line of.
    let mut c = polydem();
    c.args(["query", "--format", "csv", "--db"]).arg(&db).arg(
        "WITH RECURSIVE c(x) AS (SELECT 1 UNION ALL SELECT x + 1 FROM c LIMIT 2000000) SELECT x FROM c",
    );
    let mut child = c
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let mut first = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("read");
    assert_eq!(first, "x\n");
    assert_quiet_success(child.wait_with_output().expect("wait"));

    let mut c = polydem();
    c.args(["status", "--db"]).arg(&db);
    let mut child = c
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    drop(child.stdout.take()); // the reader is gone before anything is written
    assert_quiet_success(child.wait_with_output().expect("wait"));
}

/// `polydem run … 2>&1 | head -1`: the scheduler's stdout and stderr close after its first
/// line, and it must still finish every run, bitwise as without the pipe.
#[test]
fn the_scheduler_finishes_its_runs_when_its_output_pipe_closes() {
    let s = Scratch::new(3_000);
    let reference = reference(&s);
    let db = s.db("piped");
    let (reader, writer) = std::io::pipe().expect("pipe");
    let mut c = s.run(&db);
    let mut child = c
        .stdout(writer.try_clone().expect("clone"))
        .stderr(writer)
        .spawn()
        .expect("spawn");
    drop(c); // the parent's copies of the write end
    let mut first = String::new();
    let mut reader = BufReader::new(reader);
    reader.read_line(&mut first).expect("read");
    assert!(first.contains("run(s)"), "{first}");
    drop(reader);
    let status = child.wait().expect("wait");
    assert!(status.success(), "the scheduler ended with {status}");
    assert_same_as_reference(&db, &reference);
}

/// An analysis's `--where` is one expression (no statement after it, no parenthesis closing
/// the query's, not empty), and a mistyped `--db` is an error, not a new database.
#[test]
fn analysis_selections_are_one_expression_and_need_an_existing_database() {
    let (s, db) = catalogue(1_000);
    let before = query(&db, "SELECT * FROM runs ORDER BY id");
    for (condition, why) in [
        ("1; DROP TABLE runs", "one SQL expression only: a ';'"),
        (
            "1) UNION SELECT 1, 2, 3, 4 --",
            "closes a parenthesis it did not open",
        ),
        ("", "the condition is empty"),
    ] {
        let mut c = polydem();
        c.args(["analyze", "gutenberg-richter", "--db"])
            .arg(&db)
            .args(["--where", condition]);
        let out = output(c);
        assert!(!out.status.success(), "{condition:?} accepted");
        assert!(
            stderr(&out).contains(why),
            "{condition:?}: {}",
            stderr(&out)
        );
    }
    assert_eq!(query(&db, "SELECT * FROM runs ORDER BY id"), before);
    let missing = s.dir.path().join("mistyped.db");
    let mut c = polydem();
    c.args(["analyze", "gutenberg-richter", "--db"])
        .arg(&missing);
    let out = output(c);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("no database at"), "{}", stderr(&out));
    assert!(!missing.exists(), "the mistyped path became a database");
}

#[test]
fn query_prints_no_sql_warnings_and_refuses_a_settings_pragma_as_a_write() {
    let (_s, db) = catalogue(1_000);
    let mut c = polydem();
    c.args(["query", "--db"])
        .arg(&db)
        .arg("PRAGMA journal_mode=DELETE");
    let out = output(c);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(
        err.contains("read-only") && !err.contains("locked"),
        "{err}"
    );
    let mut c = polydem();
    c.args(["query", "--db"])
        .arg(&db)
        .arg("SELECT count(*) FROM samples");
    let out = ok(c);
    assert!(out.stderr.is_empty(), "{}", stderr(&out));
}

#[test]
fn failed_runs_are_not_skipped_quietly() {
    let s = Scratch::new(3_000);
    let text = std::fs::read_to_string(s.job())
        .expect("job")
        .replace("max_attempts = 3", "max_attempts = 1");
    std::fs::write(s.job(), text).expect("write");
    let db = s.db("failed");
    let mut c = s.run(&db);
    c.env("POLYDEM_FAULT_PANIC_AT_STEP", "1500");
    assert!(!output(c).status.success());
    let out = output(s.run(&db));
    assert!(
        !out.status.success(),
        "a job with only failed runs left exits 0"
    );
    let err = stderr(&out);
    assert!(
        err.contains("2 failed") && err.contains("--retry-failed"),
        "{err}"
    );
}

#[test]
fn a_worker_stopped_alone_makes_the_session_fail_and_status_tells_live_from_dead() {
    let s = Scratch::new(60_000);
    let db = s.db("alone");
    let mut child = background(s.run(&db));
    assert!(wait_for_progress(
        &db,
        &mut child,
        std::time::Duration::from_secs(60)
    ));
    // The worker records its own pid, and it is a worker of that run.
    let pid: u32 = query(&db, "SELECT worker_pid FROM runs WHERE id = 1")
        .lines()
        .nth(1)
        .and_then(|l| l.trim().parse().ok())
        .expect("a worker pid");
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).expect("the worker is alive");
    let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
    assert!(
        cmdline.contains("worker") && cmdline.contains("--run 1"),
        "{cmdline}"
    );
    let mut c = polydem();
    c.args(["status", "--db"]).arg(&db);
    let shown = String::from_utf8_lossy(&ok(c).stdout).into_owned();
    assert!(
        shown.lines().nth(1).is_some_and(|l| l.contains("running")),
        "{shown}"
    );
    // SIGTERM to that worker alone: it checkpoints, and the session must not report success.
    signal(pid, nix::sys::signal::Signal::SIGTERM);
    let status = child.wait().expect("wait");
    assert!(
        !status.success(),
        "the scheduler exited 0 with an interrupted run"
    );
    // Everything killed with SIGKILL while running: status says stale, not running.
    let mut child = background(s.run(&db));
    assert!(wait_for_progress(
        &db,
        &mut child,
        std::time::Duration::from_secs(60)
    ));
    let workers = children(child.id());
    signal(child.id(), nix::sys::signal::Signal::SIGKILL);
    for w in workers {
        signal(w, nix::sys::signal::Signal::SIGKILL);
    }
    let _ = child.wait();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let mut c = polydem();
    c.args(["status", "--db"]).arg(&db);
    let shown = String::from_utf8_lossy(&ok(c).stdout).into_owned();
    assert!(
        shown.contains("stale") && !shown.contains(" running "),
        "{shown}"
    );
}

#[test]
fn a_database_named_like_a_checkpoint_folder_is_refused_up_front() {
    let s = Scratch::new(1_000);
    let db = s.dir.path().join("x.runs");
    let mut c = polydem();
    c.arg("run").arg(s.job()).arg("--db").arg(&db);
    let out = output(c);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("x.db"), "{}", stderr(&out));
    assert!(!db.exists(), "something was created");
    let mut c = polydem();
    c.arg("run")
        .arg(s.job())
        .args(["--workers", "0", "--db"])
        .arg(s.db("w"));
    let out = output(c);
    assert!(!out.status.success() && stderr(&out).contains("--workers 0"));
}

#[test]
fn job_file_errors_point_at_the_key_and_say_why() {
    let s = Scratch::new(6_000);
    // Wrong types inside [scene] are located at their key, not at the section header.
    rejected(
        &s,
        "nx-float",
        "nx = 16",
        "nx = 16.5",
        &["nx-float.toml:10:", "scene.nx"],
    );
    rejected(
        &s,
        "axis",
        "axis = \"H\"",
        "axis = \"X\"",
        &["axis.toml:15:", "scene.axis", "`H` or `V`"],
    );
    rejected(
        &s,
        "seed",
        "seed = 1",
        "seed = -1",
        &["seed.toml:16:", "scene.seed"],
    );
    // A value swept twice would make two identical runs.
    rejected(
        &s,
        "duplicate",
        "material.mu = [0.5, 5.0]",
        "material.mu = [0.5, 5.0, 0.5]",
        &["duplicate.toml:39:", "material.mu", "twice"],
    );
    // Keys outside a run's identity cannot be swept: their values would all be one run.
    for (name, key) in [
        ("swept-threads", "run.threads = [1, 2]"),
        ("swept-attempts", "job.max_attempts = [1, 3]"),
    ] {
        rejected(
            &s,
            name,
            "material.mu = [0.5, 5.0]",
            key,
            &[
                &format!("{name}.toml:39:"),
                "does not change a run",
                key.split(' ').next().expect("key"),
            ],
        );
    }
    // A swept stiffness that breaks the Δt limit names the sweep point.
    rejected(
        &s,
        "swept-kn",
        "material.mu = [0.5, 5.0]",
        "material.kn = [400.0, 4.0e9]",
        &[
            "numerics.dt",
            "above gear5's limit 0.075 t_c*",
            "(swept: kn=4000000000.0)",
        ],
    );
    // Absurd sizes are reported as the key that is absurd, in readable numbers.
    rejected(
        &s,
        "cell",
        "cell = 0.01",
        "cell = 1e300",
        &["scene.cell", "1.0000e300", "10 m"],
    );
    let text = std::fs::read_to_string(s.job())
        .expect("job")
        .replace("kn = 400.0", "kn = 1e300");
    let path = s.dir.path().join("jobs/kn.toml");
    std::fs::write(&path, text).expect("write");
    let mut c = polydem();
    c.arg("run").arg(&path).arg("--db").arg(s.db("kn"));
    let err = stderr(&output(c));
    assert!(err.contains("numerics.dt"), "{err}");
    assert!(
        !err.split(|c: char| !c.is_ascii_digit())
            .any(|d| d.len() > 20),
        "a number of more than 20 digits: {err}"
    );
    // A missing file is reported once, not twice.
    let mut c = polydem();
    c.arg("run").arg(s.dir.path().join("missing.toml"));
    let err = stderr(&output(c));
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
}

#[test]
fn a_huge_job_asks_first_and_every_run_prints_its_time_step() {
    let s = Scratch::new(1_000_000);
    let text = std::fs::read_to_string(s.job())
        .expect("job")
        .replace("nx = 16", "nx = 100000");
    std::fs::write(s.job(), text).expect("write");
    let db = s.db("huge");
    let out = output(s.run(&db));
    assert!(
        !out.status.success(),
        "a 1.6·10⁶-particle job started unasked"
    );
    let err = stderr(&out);
    assert!(err.contains("estimate:") && err.contains("--yes"), "{err}");
    assert!(
        err.contains("CPU") && err.contains("GB per worker"),
        "{err}"
    );
    assert!(!db.exists(), "the database was created before the answer");
    assert_eq!(
        err.matches("t_c (t_c =").count(),
        2,
        "Δt not printed per run: {err}"
    );
}

#[test]
fn the_last_step_is_sampled_when_the_interval_does_not_divide_the_run() {
    let s = Scratch::new(1_050);
    let db = s.db("last");
    ok(s.run(&db));
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM samples WHERE run_id = 1 AND step = 1050"
        ),
        1
    );
    assert_eq!(
        count(&db, "SELECT count(*) FROM samples WHERE run_id = 1"),
        12
    );
}

#[test]
fn worker_warnings_are_relogged_once() {
    let s = Scratch::new(12_000);
    let db = s.db("warn");
    interrupted_job(&s, &db);
    // Damage every run's newest checkpoint: each resume warns and falls back.
    let csv = query(
        &db,
        "SELECT run_id, path FROM checkpoints c WHERE step = (SELECT max(step) FROM checkpoints d WHERE d.run_id = c.run_id) AND (SELECT status FROM runs WHERE id = c.run_id) != 'done'",
    );
    for line in csv.lines().skip(1) {
        let path = checkpoint_path(&db, line);
        let mut bytes = std::fs::read(&path).expect("read");
        bytes.truncate(bytes.len() / 2);
        std::fs::write(&path, bytes).expect("write");
    }
    let out = ok(s.run(&db));
    let err = stderr(&out);
    let line = err
        .lines()
        .find(|l| l.contains("falling back"))
        .unwrap_or_else(|| panic!("no fallback warning: {err}"));
    assert_eq!(line.matches("WARN").count(), 1, "{line}");
    assert!(line.matches("run=").count() <= 1, "{line}");
}

#[test]
fn progress_bars_name_their_run_and_print_a_readable_rate() {
    let s = Scratch::new(20_000);
    let db = s.db("tty");
    let cmd = format!(
        "{} run {} --db {} --workers 2",
        env!("CARGO_BIN_EXE_polydem"),
        s.job().display(),
        db.display()
    );
    // `script` gives the scheduler a terminal, so it draws bars.
    let out = std::process::Command::new("script")
        .args(["-qec", &cmd, "/dev/null"])
        .env("COLUMNS", "200")
        .stdin(Stdio::null())
        .output()
        .expect("script");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let screen = String::from_utf8_lossy(&out.stdout);
    assert!(
        screen.contains("run 1 mu=0.5 ["),
        "bars do not name their run: {screen}"
    );
    assert!(screen.contains(" steps/s"), "{screen}");
    let mut parts: Vec<&str> = screen.split(" steps/s").collect();
    parts.pop();
    for p in parts {
        let rate = p.rsplit(' ').next().unwrap_or("");
        assert!(
            !rate.is_empty() && rate.chars().all(|c| c.is_ascii_digit()),
            "rate {rate:?} is not a plain number of steps/s"
        );
    }
}

/// `analyze --where` is the user's SQL, evaluated where nothing can write: neither a second
/// statement nor an ATTACH changes the catalogue or creates a file; a valid selection is fitted
/// and its result recorded in `fits`.
#[test]
fn analysis_selections_cannot_write() {
    let s = Scratch::new(1);
    let text = std::fs::read_to_string(s.job())
        .expect("job")
        .replace("steps = 1\n", "strain = 0.3\n")
        .replace("material.mu = [0.5, 5.0]", "material.mu = [0.5]")
        + "\n[avalanches]\ndiscard_strain = 0.2\ncalibrate_strain = 0.02\n";
    std::fs::write(s.job(), text).expect("write");
    let db = s.db("analysis");
    ok(s.run(&db));
    let before = query(&db, "SELECT * FROM runs");
    let events = count(&db, "SELECT count(*) FROM avalanches");
    assert!(events > 0, "no events to analyse");
    let attached = s.dir.path().join("evil.db");
    for evil in [
        "1; DROP TABLE runs".to_string(),
        "1) ; DELETE FROM runs; SELECT (1".to_string(),
        format!("1; ATTACH '{}' AS evil", attached.display()),
        "(SELECT count(*) FROM (SELECT 1)) > 0 AND (DELETE FROM runs) IS NULL".to_string(),
    ] {
        let mut c = polydem();
        c.args(["analyze", "gutenberg-richter", "--db"])
            .arg(&db)
            .args(["--where", &evil]);
        let out = output(c);
        assert!(!out.status.success(), "{evil:?} was accepted");
        assert_eq!(
            query(&db, "SELECT * FROM runs"),
            before,
            "{evil:?} changed runs"
        );
        assert!(!attached.exists(), "{evil:?} created a file");
    }
    assert_eq!(count(&db, "SELECT count(*) FROM fits"), 0);
    let mut c = polydem();
    c.args(["analyze", "omori", "--db"]).arg(&db).args([
        "--where",
        "mu = 0.5 AND orientation = 'H'",
        "--format",
        "json",
    ]);
    let out = ok(c);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v[0]["run"], 1);
    assert!(v[0]["sequences"].as_u64().is_some_and(|n| n > 0), "{v}");
    assert_eq!(
        count(&db, "SELECT count(*) FROM fits WHERE analysis = 'omori'"),
        1
    );
    // A run that has not finished is marked where its events are fitted.
    tokio::runtime::Runtime::new()
        .expect("runtime")
        .block_on(async {
            let pool = sqlx::SqlitePool::connect(&format!("sqlite:{}", db.display()))
                .await
                .expect("open");
            sqlx::query(
                "UPDATE runs SET status = 'interrupted', step = total_steps / 2 WHERE id = 1",
            )
            .execute(&pool)
            .await
            .expect("mark run 1 unfinished");
            pool.close().await;
        });
    let mut c = polydem();
    c.args(["analyze", "gutenberg-richter", "--db"]).arg(&db);
    let table = String::from_utf8(ok(c).stdout).expect("utf8");
    assert!(table.contains("run 1 (interrupted at 50 %)"), "{table}");
    let mut c = polydem();
    c.args(["analyze", "gutenberg-richter", "--format", "json", "--db"])
        .arg(&db);
    let v: serde_json::Value = serde_json::from_slice(&ok(c).stdout).expect("json");
    assert_eq!(v[0]["unfinished"], "interrupted at 50 %", "{v}");
}

/// A dense 10×10 preparation of λ = 4 needles under 64 kPa at Δt = 0.035 t_c, just below the
/// largest Δt validation accepts for Gear and these needles (0.038 t_c), with an overlap limit
/// lowered to 0.02. Its deepest overlap, 0.025 of a needle when last measured, comes when the
/// walls first push with p₀ (step 39 200); the limit stands in for a time step too large, which
/// validation now refuses. The damping is weak (ε = 0.99) so that the job passes the damping
/// check and the overlap, not the viscous force, is what trips.
const BLOWING_UP_JOB: &str = r#"
[job]
description = "a preparation whose time step is too large for its stiffness"

[scene]
kind = "prepare"
nx = 10
ny = 10
pressure = 64.0e3
protocol = "dense"
lambda = 4.0
axis = "V"
seed = 1

[material]
kn = 1.6e8
kt_over_kn = 0.33
mu = 0.5
eps_n = 0.99
eps_t = 0.99
density = 1000.0
thickness = 0.01

[numerics]
dt_over_tc = 0.035
max_overlap_fraction = 0.02

[run]
steps = 60000
sample_every = 50
checkpoint_every = 100
"#;

/// A run that blows up stops `failed` at once (not retried), its error naming the step, the
/// particles, the quantity with its value and the Δt to try; its last checkpoint is one of a
/// healthy state before the failure, it reads back, and nothing after it was committed.
#[test]
fn a_run_that_blows_up_fails_with_the_place_and_the_time_step_to_try() {
    let dir = tempfile::tempdir().expect("tempdir");
    let job = dir.path().join("blow-up.toml");
    std::fs::write(&job, BLOWING_UP_JOB).expect("write");
    let db = dir.path().join("blow-up.db");
    let mut c = polydem();
    c.arg("run").arg(&job).arg("--db").arg(&db);
    let out = output(c);
    assert!(!out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("1 failed"), "{}", stderr(&out));
    let row = query(&db, "SELECT status, attempts, error FROM runs WHERE id = 1");
    assert!(row.contains("failed,1,"), "{row}");
    let error = row.lines().nth(1).expect("row");
    let step: u64 = error
        .split("step ")
        .nth(1)
        .and_then(|t| t.split(':').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no step in {error}"));
    for part in [
        "blew up",
        // The deepest overlap: of two particles or of a particle and a wall, whichever the
        // blow-up reaches first.
        "the overlap of particle",
        "of the smaller particle's area, above the limit max_overlap_fraction = 0.02",
        "Δt = 0.035 t_c",
        "try Δt ≤ 0.008 t_c",
        "numerics.dt_over_tc",
    ] {
        assert!(error.contains(part), "{part:?} missing from {error}");
    }
    let kept = query(
        &db,
        "SELECT run_id, path, step, checksum FROM checkpoints WHERE run_id = 1 ORDER BY step DESC",
    );
    let newest = kept.lines().nth(1).expect("a checkpoint is kept");
    let f: Vec<&str> = newest.split(',').collect();
    let kept_step: u64 = f[2].parse().expect("step");
    assert!(kept_step < step, "checkpoint {kept_step} not before {step}");
    assert!(
        error.contains(&format!("checkpoint, step {kept_step}, is kept")),
        "{error}"
    );
    let path = checkpoint_path(&db, &format!("{},{}", f[0], f[1]));
    let saved = polydem::checkpoint::read_recorded(&path, f[3].trim_matches('"'))
        .expect("checkpoint reads");
    assert_eq!(saved.world.step_count(), kept_step);
    polydem_engine::measure::Monitor::new(Default::default())
        .check(&saved.world)
        .expect("the kept state is healthy");
    assert_eq!(
        count(
            &db,
            &format!("SELECT count(*) FROM samples WHERE step > {kept_step}")
        ),
        0
    );
}

/// The same preparation at Δt = t_c/50 and the default overlap limit is healthy to its end
/// and is not flagged.
#[test]
fn a_healthy_preparation_is_not_flagged() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = BLOWING_UP_JOB
        .replace("dt_over_tc = 0.035", "dt_over_tc = 0.02")
        .replace("max_overlap_fraction = 0.02\n", "")
        .replace("steps = 60000", "steps = 400000");
    let job = dir.path().join("healthy.toml");
    std::fs::write(&job, text).expect("write");
    let db = dir.path().join("healthy.db");
    let mut c = polydem();
    c.arg("run").arg(&job).arg("--db").arg(&db);
    ok(c);
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM runs WHERE status = 'done' AND error IS NULL"
        ),
        1,
        "{}",
        query(&db, "SELECT status, error FROM runs")
    );
}

/// The quickstart cell with `integrator`, Δt = `dt_over_tc` t_c and λ swept over `lambdas`,
/// parsed and checked as `polydem run` does.
fn quickstart_at(integrator: &str, dt_over_tc: f64, lambdas: &str) -> Result<(), String> {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/jobs/quickstart.toml"))
            .expect("quickstart job");
    let edited = text
        .replace(
            "integrator = \"gear5\"",
            &format!("integrator = \"{integrator}\""),
        )
        .replace("dt = 0.005\n", &format!("dt_over_tc = {dt_over_tc:?}\n"))
        .replace(
            "scene.lambda = [1.0, 2.3]",
            &format!("scene.lambda = [{lambdas}]"),
        );
    assert_ne!(
        edited.matches("dt_over_tc").count(),
        0,
        "edit did not apply"
    );
    polydem::job::parse(Path::new("quickstart.toml"), &edited)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// Gear at 0.12 and 0.15 t_c on the quickstart cell ran to `done` with mean E_k 1300 and
/// 40 000 times the converged value (docs/accuracy.md): the Δt limit is now measured per
/// integrator, in the shape's contact time t_c* (t_c scaled by the smallest dimension), and
/// refuses them, naming velocity Verlet, which holds there. Elongated grains get a shorter
/// limit: 0.05 t_c passes at λ = 1 and is refused at λ = 4.
#[test]
fn a_time_step_that_gives_wrong_energies_is_refused_per_integrator_and_shape() {
    for f in [0.12, 0.15] {
        let err = quickstart_at("gear5", f, "1.0").expect_err("refused");
        assert!(
            err.contains("numerics.dt_over_tc")
                && err.contains("above gear5's limit 0.075 t_c*")
                && err.contains("or integrator = \"velocity_verlet\""),
            "{err}"
        );
        quickstart_at("velocity_verlet", f, "1.0")
            .unwrap_or_else(|e| panic!("Verlet at {f} t_c: {e}"));
    }
    quickstart_at("velocity_verlet", 0.2, "4.0").expect_err("Verlet at 0.2 t_c, λ = 4");
    quickstart_at("gear5", 0.05, "1.0").expect("λ = 1 at 0.05 t_c");
    let err = quickstart_at("gear5", 0.05, "4.0").expect_err("λ = 4 at 0.05 t_c");
    assert!(err.contains("0.51"), "names the smallest dimension: {err}");
    quickstart_at("gear5", 0.03, "4.0").expect("λ = 4 at 0.03 t_c");
}

/// `numerics.normal_model` selects the area potential for a job's runs; the thesis's law stays
/// the default and does not appear in a run's parameters (so that runs expanded before the
/// key existed keep their identity); a misspelt value is refused at its line with the allowed
/// values.
#[test]
fn the_normal_model_is_a_job_key() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/jobs/quickstart.toml"))
            .expect("quickstart job");
    let parse = |t: &str| polydem::job::parse(Path::new("quickstart.toml"), t);
    let thesis = parse(&text).expect("quickstart");
    let spec = &thesis.runs[0].spec;
    assert_eq!(
        spec.common().normal,
        polydem_engine::contact::NormalModel::Thesis
    );
    let json = serde_json::to_string(spec).expect("json");
    assert!(!json.contains("normal_model"), "{json}");
    let potential =
        parse(&text.replace("dt = 0.005\n", "dt = 0.005\nnormal_model = \"potential\"\n"))
            .expect("potential");
    assert_eq!(
        potential.runs[0].spec.common().normal,
        polydem_engine::contact::NormalModel::Potential
    );
    let err = parse(&text.replace("dt = 0.005\n", "dt = 0.005\nnormal_model = \"energy\"\n"))
        .expect_err("refused")
        .to_string();
    assert!(
        err.contains("quickstart.toml:") && err.contains("thesis") && err.contains("potential"),
        "{err}"
    );
}

/// `discard_strain` at or past the run's end would leave the avalanche detector idle through
/// the whole run; it is refused at its line.
#[test]
fn a_detector_that_would_never_start_is_refused() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/jobs/avalanches-small.toml"
    ))
    .expect("avalanches-small job");
    let parse = |t: &str| polydem::job::parse(Path::new("avalanches-small.toml"), t);
    parse(&text).expect("the job as it is");
    let err = parse(&text.replace("discard_strain = 0.2", "discard_strain = 1.5"))
        .expect_err("refused")
        .to_string();
    assert!(
        err.contains("avalanches-small.toml:48:")
            && err.contains("avalanches.discard_strain")
            && err.contains("run's end at strain 1.4"),
        "{err}"
    );
}

/// Under a file-size limit (`ulimit -f`) the scheduler is not killed by SIGXFSZ: the write
/// fails, SQLite calls it a disk I/O error, and the message names the limit and its size
/// instead of the disk or a lock; what was committed before stays readable.
#[test]
fn a_file_size_limit_is_named() {
    use std::os::unix::process::CommandExt;
    let s = Scratch::new(6000);
    let db = s.db("limited");
    let mut c = s.run(&db);
    // SAFETY: between fork and exec the closure only calls setrlimit, which is
    // async-signal-safe, and allocates nothing.
    unsafe {
        c.pre_exec(|| {
            nix::sys::resource::setrlimit(
                nix::sys::resource::Resource::RLIMIT_FSIZE,
                300 * 1024,
                300 * 1024,
            )
            .map_err(std::io::Error::from)
        });
    }
    let out = output(c);
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("beyond 307200 bytes (ulimit -f)") && !err.contains("locked"),
        "{err}"
    );
    assert!(out.status.code().is_some(), "killed by a signal: {err}");
    let mut c = polydem();
    c.arg("status").arg("--db").arg(&db);
    ok(c);
}

/// On the way to the limit `polydem run` warns: at 0.045 t_c the λ = 2.3 run of the
/// quickstart cell is at 90 % of Gear's limit (0.0502 t_c there) and says so; the λ = 1 run
/// (limit 0.0645 t_c, 70 %) does not.
#[test]
fn a_time_step_near_the_limit_is_warned_about() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/jobs/quickstart.toml"))
            .expect("quickstart job")
            .replace("dt = 0.005\n", "dt_over_tc = 0.045\n");
    let job = polydem::job::parse(Path::new("quickstart.toml"), &text).expect("parses");
    let (one, stretched) = (job.runs[0].timestep(), job.runs[1].timestep());
    assert!(
        !one.contains("WARNING") && one.contains("gear5's limit here is"),
        "{one}"
    );
    assert!(
        stretched.contains("WARNING: 90 % of the limit"),
        "{stretched}"
    );
    let limit = job.runs[1].step_limit / job.runs[1].contact_time;
    assert!((limit - 0.0502).abs() < 5e-4, "{limit}");
}
