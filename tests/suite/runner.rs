//! The batch runner under fault injection: SIGKILL of scheduler and workers at random moments,
//! SIGTERM/SIGINT, corrupt checkpoints, crashing workers, bad job files, repeated runs. Every
//! interrupted-and-resumed job must end with the same final states and the same `samples` table,
//! byte for byte, as an uninterrupted run of the same job.

use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use crate::common::*;

#[test]
fn sigkill_of_scheduler_and_workers_at_random_moments_resumes_bitwise() {
    let s = Scratch::new(12_000);
    let reference = reference(&s);
    let db = s.db("killed");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
    let mut kills = 0;
    for round in 0..8 {
        let mut child = background(s.run(&db));
        if !wait_for_progress(&db, &mut child, Duration::from_secs(60)) {
            let _ = child.wait();
            break;
        }
        std::thread::sleep(Duration::from_millis(rng.random_range(0..400)));
        let target = if round % 3 == 2 {
            children(child.id()).first().copied()
        } else {
            None
        };
        match target {
            Some(worker) => signal(worker, nix::sys::signal::Signal::SIGKILL),
            None => signal(child.id(), nix::sys::signal::Signal::SIGKILL),
        }
        kills += 1;
        let _ = child.wait();
        if target.is_some() {
            // The scheduler retried the worker and may have finished; kill it for the next round.
        }
        let unfinished = statuses(&db).iter().any(|(_, st, _)| st != "done");
        if !unfinished {
            break;
        }
    }
    assert!(
        kills >= 3,
        "only {kills} kills landed mid-run: the test proves nothing"
    );
    ok(s.run(&db));
    assert_same_as_reference(&db, &reference);
}

#[test]
fn sigterm_and_sigint_leave_a_valid_checkpoint_and_status_interrupted() {
    let s = Scratch::new(12_000);
    let reference = reference(&s);
    for (name, sig) in [
        ("term", nix::sys::signal::Signal::SIGTERM),
        ("int", nix::sys::signal::Signal::SIGINT),
    ] {
        let db = s.db(name);
        let mut child = s
            .run(&db)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn");
        assert!(
            wait_for_progress(&db, &mut child, Duration::from_secs(60)),
            "no progress"
        );
        signal(child.id(), sig);
        let out = child.wait_with_output().expect("wait");
        assert!(!out.status.success(), "a stopped run should exit non-zero");
        let st = statuses(&db);
        assert!(
            st.iter().any(|(_, status, _)| status == "interrupted"),
            "{name}: {st:?}"
        );
        assert!(
            st.iter().all(|(_, status, _)| status == "interrupted"
                || status == "done"
                || status == "queued"),
            "{st:?}"
        );
        let csv = query(&db, "SELECT r.id, c.path FROM runs r JOIN checkpoints c ON c.run_id = r.id AND c.step = r.last_checkpoint_step WHERE r.status = 'interrupted'");
        for line in csv.lines().skip(1) {
            let path = checkpoint_path(&db, line);
            polydem::checkpoint::read(&path)
                .expect("the checkpoint left by a graceful stop reads back");
        }
        ok(s.run(&db));
        assert_same_as_reference(&db, &reference);
    }
}

#[test]
fn truncated_or_bit_flipped_newest_checkpoint_falls_back_to_the_previous_one() {
    let s = Scratch::new(12_000);
    let reference = reference(&s);
    for damage in ["truncate", "flip"] {
        let db = s.db(damage);
        interrupted_job(&s, &db);
        let csv = query(&db, "SELECT run_id, path FROM checkpoints c WHERE step = (SELECT max(step) FROM checkpoints d WHERE d.run_id = c.run_id) AND (SELECT count(*) FROM checkpoints e WHERE e.run_id = c.run_id) >= 2 AND (SELECT status FROM runs WHERE id = c.run_id) != 'done'");
        let line = csv
            .lines()
            .nth(1)
            .expect("an interrupted run with two checkpoints");
        let path = checkpoint_path(&db, line);
        let mut bytes = std::fs::read(&path).expect("read checkpoint");
        match damage {
            "truncate" => bytes.truncate(bytes.len() / 2),
            _ => {
                let k = bytes.len() * 2 / 3;
                bytes[k] ^= 0x10;
            }
        }
        std::fs::write(&path, &bytes).expect("damage");
        let err = polydem::checkpoint::read(&path)
            .expect_err("damage must be detected")
            .to_string();
        assert!(
            err.contains(if damage == "truncate" {
                "truncated"
            } else {
                "checksum"
            }),
            "{err}"
        );
        let out = ok(s.run(&db));
        let log = String::from_utf8_lossy(&out.stderr);
        assert!(
            log.contains("falling back"),
            "the fallback is not reported:\n{log}"
        );
        assert_same_as_reference(&db, &reference);
    }
}

#[test]
fn crashing_worker_is_retried_and_a_persistent_crash_fails_only_its_run() {
    let s = Scratch::new(6_000);
    let reference = reference(&s);
    // Run 1 panics once at step 2500: retried from its checkpoint, the result is unchanged.
    let db = s.db("retried");
    let mut c = s.run(&db);
    c.env("POLYDEM_FAULT_PANIC_AT_STEP", "2500")
        .env("POLYDEM_FAULT_RUN", "1")
        .env("POLYDEM_FAULT_ATTEMPTS", "1");
    let out = ok(c);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("retrying"),
        "no retry reported"
    );
    let attempts = query(&db, "SELECT attempts FROM runs WHERE id = 1");
    assert_eq!(attempts.lines().nth(1), Some("2"), "{attempts}");
    assert_same_as_reference(&db, &reference);
    // Run 1 always panics: failed after max_attempts = 3 with the error text; run 2 finishes.
    let db = s.db("failed");
    let mut c = s.run(&db);
    c.env("POLYDEM_FAULT_PANIC_AT_STEP", "2500")
        .env("POLYDEM_FAULT_RUN", "1");
    let out = output(c);
    assert!(
        !out.status.success(),
        "a failed run must make `polydem run` exit non-zero"
    );
    let rows = query(
        &db,
        "SELECT id, status, attempts, error FROM runs ORDER BY id",
    );
    let lines: Vec<&str> = rows.lines().collect();
    assert!(lines[1].starts_with("1,failed,3,"), "{rows}");
    assert!(
        lines[1].contains("injected fault"),
        "error text missing: {rows}"
    );
    assert!(lines[2].starts_with("2,done,"), "{rows}");
}

#[test]
fn bad_job_files_are_rejected_with_the_place_and_nothing_is_written() {
    let s = Scratch::new(6_000);
    rejected(
        &s,
        "unknown-key",
        "kn = 400.0",
        "kn = 400.0\nkk = 1.0",
        &["unknown-key.toml:", "unknown field `kk`"],
    );
    rejected(
        &s,
        "wrong-type",
        "nx = 16",
        "nx = \"sixteen\"",
        &["wrong-type.toml:", "nx"],
    );
    rejected(
        &s,
        "negative-kn",
        "kn = 400.0",
        "kn = -400.0",
        &["negative-kn.toml:20:", "material.kn", "k_n > 0"],
    );
    rejected(
        &s,
        "eps-above-one",
        "eps_n = 0.9875",
        "eps_n = 1.2",
        &["eps-above-one.toml:23:", "material.eps_n", "0 < ε_n <= 1"],
    );
    rejected(
        &s,
        "dt-too-large",
        "dt = 0.005",
        "dt = 0.5",
        &[
            "dt-too-large.toml:31:",
            "numerics.dt",
            "above gear5's limit 0.075 t_c*",
            "or integrator = \"velocity_verlet\"",
        ],
    );
    // ε_n = 0.5 at the thesis's Δt = t_c/39: ν_n Δt = 0.035, eight times that above Gear's
    // limit 0.1636 (this cell ran 4000 times too hot and blew up).
    rejected(
        &s,
        "gear-damping",
        "eps_n = 0.9875",
        "eps_n = 0.5",
        &[
            "gear-damping.toml:31:",
            "numerics.dt",
            "pumps energy in",
            "dt <= 2.9",
            "velocity_verlet",
        ],
    );
    rejected(
        &s,
        "overlap-limit",
        "dt = 0.005",
        "dt = 0.005\nmax_overlap_fraction = 1.5",
        &[
            "overlap-limit.toml:32:",
            "numerics.max_overlap_fraction",
            "0 < max_overlap_fraction <= 1",
        ],
    );
    rejected(
        &s,
        "energy-limit",
        "dt = 0.005",
        "dt = 0.005\nmax_energy_growth = -1.0",
        &[
            "energy-limit.toml:32:",
            "numerics.max_energy_growth",
            "max_energy_growth > 0",
        ],
    );
    rejected(
        &s,
        "step-error",
        "dt = 0.005",
        "dt = 0.005\nmax_step_error = 0.0",
        &[
            "step-error.toml:32:",
            "numerics.max_step_error",
            "max_step_error > 0",
        ],
    );
    rejected(
        &s,
        "step-window",
        "dt = 0.005",
        "dt = 0.005\nstep_check_every = 1000\nstep_check_window = 1000",
        &[
            "step-window.toml:33:",
            "numerics.step_check_window",
            "step_check_window < step_check_every",
        ],
    );
    rejected(
        &s,
        "bad-sweep",
        "material.mu = [0.5, 5.0]",
        "material.mu = [0.5, -1.0]",
        &["bad-sweep.toml:39:", "material.mu", "swept"],
    );
}

#[test]
fn running_the_same_job_twice_adds_no_runs_and_no_rows() {
    let s = Scratch::new(3_000);
    let db = s.db("twice");
    ok(s.run(&db));
    let before = contents(&db);
    let out = ok(s.run(&db));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("0 to run"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let after = contents(&db);
    assert_eq!(before, after);
}

/// What a run must not change: the runs, the samples and the jobs.
fn contents(db: &Path) -> (String, String, String) {
    (
        query(db, "SELECT count(*) FROM runs"),
        samples(db),
        query(db, "SELECT count(*) FROM jobs"),
    )
}

/// `run --estimate` prints the estimate and starts nothing: no database appears, and on an
/// existing one no run, row or job is added.
#[test]
fn run_with_estimate_starts_nothing() {
    let s = Scratch::new(3_000);
    let db = s.db("estimate");
    let mut c = s.run(&db);
    c.arg("--estimate");
    let out = ok(c);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("estimate:") && err.contains("nothing was started"),
        "{err}"
    );
    assert!(!db.exists(), "--estimate created the database");
    ok(s.run(&db));
    let before = contents(&db);
    let mut c = s.run(&db);
    c.arg("--estimate");
    ok(c);
    let after = contents(&db);
    assert_eq!(before, after);
}

/// `run --only` runs the part of the sweep asked for and nothing else; the whole job run later
/// finds that run done (the same identity: its samples are not touched) and runs only the rest.
/// A key the job does not sweep is refused before the database exists.
#[test]
fn run_only_runs_part_of_the_sweep_and_the_whole_job_continues_from_it() {
    let s = Scratch::new(3_000);
    let db = s.db("only");
    let mut c = s.run(&db);
    c.args(["--only", "material.seed=1"]);
    let out = output(c);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("does not sweep this key") && err.contains("material.mu"),
        "{err}"
    );
    assert!(!db.exists(), "a refused --only created the database");

    let mut c = s.run(&db);
    c.args(["--only", "material.mu=5"]);
    let out = ok(c);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--only keeps 1 of its 2 run(s)"),
        "{out:?}"
    );
    assert_eq!(
        query(
            &db,
            "SELECT json_extract(params, '$.material.mu') AS mu, status FROM runs"
        ),
        "mu,status\n5.0,done\n"
    );
    let part = query(&db, "SELECT * FROM samples ORDER BY step");
    ok(s.run(&db));
    assert_eq!(
        query(
            &db,
            "SELECT json_extract(params, '$.material.mu') AS mu, status FROM runs ORDER BY id"
        ),
        "mu,status\n5.0,done\n0.5,done\n"
    );
    assert_eq!(
        query(&db, "SELECT * FROM samples WHERE run_id = 1 ORDER BY step"),
        part,
        "the run of --only was run again"
    );
    assert_eq!(
        query(&db, "SELECT count(*) FROM attempts WHERE run_id = 1"),
        "count(*)\n1\n"
    );
}

/// A run is its parameters: an edited comment and description, a renamed file, and a sweep
/// extended by one value recompute nothing that exists; only the new point runs.
#[test]
fn edited_renamed_or_extended_jobs_recompute_only_new_runs() {
    let s = Scratch::new(3_000);
    let db = s.db("identity");
    ok(s.run(&db));
    let before = samples(&db);
    let text = std::fs::read_to_string(s.job())
        .expect("job")
        .replace("[job]", "# tuned for the paper\n[job]")
        .replace("description = \"", "description = \"renamed: ");
    let renamed = s.dir.path().join("jobs/renamed.toml");
    std::fs::write(&renamed, &text).expect("write");
    let run = |path: &std::path::Path| {
        let mut c = polydem();
        c.arg("run").arg(path).arg("--db").arg(&db);
        String::from_utf8_lossy(&ok(c).stderr).into_owned()
    };
    let log = run(&renamed);
    assert!(log.contains("2 done, 0 to run"), "{log}");
    assert_eq!(count(&db, "SELECT count(*) FROM runs"), 2);
    assert_eq!(samples(&db), before);
    let extended = s.dir.path().join("jobs/extended.toml");
    std::fs::write(
        &extended,
        text.replace("material.mu = [0.5, 5.0]", "material.mu = [0.5, 5.0, 1.0]"),
    )
    .expect("write");
    let log = run(&extended);
    assert!(log.contains("3 run(s): 2 done, 1 to run"), "{log}");
    assert_eq!(count(&db, "SELECT count(*) FROM runs"), 3);
    assert_eq!(
        count(&db, "SELECT count(*) FROM runs WHERE status = 'done'"),
        3
    );
    let old_rows: Vec<&str> = before.lines().skip(1).collect();
    let now = samples(&db);
    assert!(old_rows.iter().all(|l| now.lines().any(|m| m == *l)));
    // Each version of the job lists its runs, shared ones included.
    assert_eq!(count(&db, "SELECT count(*) FROM job_runs"), 2 + 2 + 3);
}

/// Checkpoints every few wall-clock milliseconds (at moments that differ from run to run), with
/// the run killed and resumed from one of them, give the same samples and final states as
/// checkpoints every 1000 steps.
#[test]
fn results_do_not_depend_on_when_checkpoints_are_taken() {
    let s = Scratch::new(12_000);
    let reference = reference(&s);
    let text = std::fs::read_to_string(s.job())
        .expect("job")
        .replace("checkpoint_every = 1000", "checkpoint_minutes = 0.002");
    std::fs::write(s.job(), text).expect("write");
    let db = s.db("wallclock");
    let mut child = background(s.run(&db));
    assert!(
        wait_for_progress(&db, &mut child, Duration::from_secs(60)),
        "no progress"
    );
    std::thread::sleep(Duration::from_millis(300));
    signal(child.id(), nix::sys::signal::Signal::SIGKILL);
    let _ = child.wait();
    let resumed: i64 = count(
        &db,
        "SELECT count(*) FROM runs WHERE status != 'done' AND last_checkpoint_step > 0",
    );
    assert!(
        resumed > 0,
        "no run was killed after a wall-clock checkpoint: the test proves nothing"
    );
    ok(s.run(&db));
    assert_same_as_reference(&db, &reference);
}

/// The Δt check steps copies of the state: checking every 1000 steps changes no sample, and a
/// run whose check fails (a tolerance no trajectory meets) fails once, naming the check, with
/// its samples up to the last checkpoint kept.
#[test]
fn the_step_check_changes_no_result_and_fails_a_run_that_depends_on_dt() {
    let s = Scratch::new(4_000);
    let reference = reference(&s);
    let plain = std::fs::read_to_string(s.job()).expect("job");
    let checked = plain.replace(
        "dt = 0.005",
        "dt = 0.005\nstep_check_every = 1000\nstep_check_window = 50",
    );
    std::fs::write(s.job(), &checked).expect("write");
    let db = s.db("checked");
    ok(s.run(&db));
    assert_same_as_reference(&db, &reference);

    std::fs::write(
        s.job(),
        checked.replace(
            "step_check_window = 50",
            "step_check_window = 50\nmax_step_error = 1e-15",
        ),
    )
    .expect("write");
    let db = s.db("strict");
    let out = output(s.run(&db));
    assert!(!out.status.success(), "a run passed a check of 1e-15");
    let rows = query(&db, "SELECT status, attempts, error FROM runs ORDER BY id");
    for line in rows.lines().skip(1) {
        assert!(line.starts_with("failed,1,"), "{rows}");
        for part in [
            "its Δt is too large",
            "step 1000: the mean kinetic energy over the next 50 steps",
            "at Δt/2",
            "numerics.max_step_error",
            "step_check_every = 0",
        ] {
            assert!(line.contains(part), "{part:?} missing from {line}");
        }
    }
    assert_eq!(
        count(&db, "SELECT count(*) FROM samples WHERE step > 1000"),
        0
    );
}

/// The catalogue does not care how its path is spelled: a run stopped with `--db k.db` resumes
/// from its checkpoints with `--db ./k.db` and with an absolute path, from another directory.
#[test]
fn the_database_path_may_be_spelled_differently_on_resume() {
    let s = Scratch::new(12_000);
    let reference = reference(&s);
    let dir = s.dir.path();
    let mut c = polydem();
    c.current_dir(dir)
        .arg("run")
        .arg(s.job())
        .arg("--db")
        .arg("k.db");
    let mut child = background(c);
    assert!(wait_for_progress(
        &dir.join("k.db"),
        &mut child,
        Duration::from_secs(60)
    ));
    signal(child.id(), nix::sys::signal::Signal::SIGTERM);
    let _ = child.wait();
    let unfinished = statuses(&dir.join("k.db"))
        .iter()
        .any(|(_, st, _)| st != "done");
    assert!(
        unfinished,
        "the job finished before the stop: the test proves nothing"
    );
    for (cwd, db) in [
        (dir.to_path_buf(), PathBuf::from("./k.db")),
        (std::env::temp_dir(), dir.join("k.db")),
    ] {
        let mut c = polydem();
        c.current_dir(cwd).arg("resume").arg("--db").arg(&db);
        let out = ok(c);
        let log = String::from_utf8_lossy(&out.stderr);
        assert!(
            !log.contains("restarting the run from step 0"),
            "{}: checkpoints lost:\n{log}",
            db.display()
        );
    }
    assert_same_as_reference(&dir.join("k.db"), &reference);
}

/// `polydem run JOB --db DB --workers 1` in the background, its stderr kept.
fn one_worker_scheduler(s: &Scratch, db: &Path) -> std::process::Child {
    let mut c = polydem();
    c.arg("run")
        .arg(s.job())
        .arg("--db")
        .arg(db)
        .arg("--workers")
        .arg("1");
    c.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn")
}

/// Two schedulers on one database: each run is run by exactly one worker (the run lock), no
/// sample row is doubled, and the result equals the uninterrupted run.
#[test]
fn two_schedulers_on_one_database_do_not_run_a_run_twice() {
    let s = Scratch::new(12_000);
    let reference = reference(&s);
    let db = s.db("shared");
    let a = one_worker_scheduler(&s, &db);
    std::thread::sleep(Duration::from_millis(300));
    let b = one_worker_scheduler(&s, &db);
    for child in [a, b] {
        let out = child.wait_with_output().expect("wait");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert_same_as_reference(&db, &reference);
}

/// The run lock follows the database file, not its name: two schedulers, one reaching the
/// database through a symbolic link, still run each run once, and every checkpoint lands in
/// the one folder beside the real file.
#[test]
fn a_symbolic_link_to_the_database_shares_its_runs_and_their_locks() {
    let s = Scratch::new(12_000);
    let reference = reference(&s);
    let db = s.db("real");
    let link = s.dir.path().join("link.db");
    std::os::unix::fs::symlink(&db, &link).expect("symlink");
    let a = one_worker_scheduler(&s, &db);
    std::thread::sleep(Duration::from_millis(300));
    let b = one_worker_scheduler(&s, &link);
    for child in [a, b] {
        let out = child.wait_with_output().expect("wait");
        let log = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{log}");
        assert!(
            !log.contains("restarting the run from step 0"),
            "a run restarted:\n{log}"
        );
    }
    assert!(
        !s.dir.path().join("link.runs").exists(),
        "a second run folder was made for the link"
    );
    assert_same_as_reference(&db, &reference);
    assert_eq!(
        count(&db, "SELECT count(*) FROM runs WHERE attempts <> 1"),
        0,
        "{}",
        query(&db, "SELECT id, attempts, error FROM runs")
    );
}

/// A database moved without its `.runs` folder is not resumed from step 0 (which would delete
/// every sample its checkpoints back): the command stops, changing nothing, and says what to
/// do; `--recompute` then restarts those runs, to the same result as an uninterrupted run.
#[test]
fn a_database_moved_without_its_folder_stops_until_told_to_recompute() {
    let s = Scratch::new(12_000);
    let reference = reference(&s);
    let db = s.db("old");
    interrupted_job(&s, &db);
    let moved = s.dir.path().join("moved.db");
    std::fs::rename(&db, &moved).expect("move");
    for ext in ["db-wal", "db-shm"] {
        let _ = std::fs::rename(db.with_extension(ext), moved.with_extension(ext));
    }
    let before = samples(&moved);
    assert!(!before.is_empty());
    let out = output(s.run(&moved));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("are missing") && err.contains("--recompute") && !err.contains("old.runs"),
        "{err}"
    );
    assert!(err.contains("moved.runs"), "{err}");
    assert_eq!(samples(&moved), before, "the refusal changed rows");
    let mut c = s.run(&moved);
    c.arg("--recompute");
    let out = ok(c);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("restart from step 0"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_same_as_reference(&moved, &reference);
}

/// A checkpoint this build cannot read for reasons other than damage (another format version)
/// stops the attempt without discarding anything, and is not retried (another attempt would
/// read the same file the same way): one attempt, the reason said once. Once it is readable
/// again the run finishes.
#[test]
fn an_unreadable_format_is_an_error_not_a_restart() {
    let s = Scratch::new(12_000);
    let reference = reference(&s);
    let db = s.db("version");
    interrupted_job(&s, &db);
    let line = query(&db, "SELECT run_id, path FROM checkpoints c WHERE step = (SELECT max(step) FROM checkpoints d WHERE d.run_id = c.run_id) AND (SELECT status FROM runs WHERE id = c.run_id) != 'done'")
        .lines()
        .nth(1)
        .expect("an interrupted run")
        .to_string();
    let id = line.split_once(',').expect("row").0.to_string();
    let path = checkpoint_path(&db, &line);
    let original = std::fs::read(&path).expect("read");
    let mut bytes = original.clone();
    // The previous format: the same payload from the plain polygon clip, which the slab clip
    // would not continue bit for bit.
    let older = polydem::checkpoint::FORMAT_VERSION - 1;
    bytes[8..12].copy_from_slice(&older.to_le_bytes());
    std::fs::write(&path, &bytes).expect("write");
    let rows_before = samples(&db);
    let attempts = count(&db, &format!("SELECT attempts FROM runs WHERE id = {id}"));
    let out = output(s.run(&db));
    assert!(!out.status.success());
    let err = query(
        &db,
        &format!("SELECT status, attempts, error FROM runs WHERE id = {id}"),
    );
    assert!(
        err.contains(&format!("failed,{},", attempts + 1))
            && err.contains(&format!("checkpoint format {older}")),
        "{err}"
    );
    assert_eq!(err.matches("nothing was discarded").count(), 1, "{err}");
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("retrying"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let now = samples(&db);
    let kept = rows_before
        .lines()
        .filter(|l| l.starts_with(&format!("{id},")));
    assert!(
        kept.clone().count() > 1 && kept.into_iter().all(|l| now.lines().any(|m| m == l)),
        "rows of the run were discarded"
    );
    std::fs::write(&path, &original).expect("restore");
    let mut c = s.run(&db);
    c.arg("--retry-failed");
    ok(c);
    assert_same_as_reference(&db, &reference);
}

/// The number of workers changes only the wall-clock time: one worker gives the same samples
/// and final states as two.
#[test]
fn results_do_not_depend_on_the_number_of_workers() {
    let s = Scratch::new(4_000);
    let reference = reference(&s);
    let db = s.db("one-worker");
    let mut c = polydem();
    c.arg("run")
        .arg(s.job())
        .arg("--db")
        .arg(&db)
        .arg("--workers")
        .arg("1");
    ok(c);
    assert_same_as_reference(&db, &reference);
}

/// An observer's state is part of the checkpoint: with `kinetic_energy_peak` on and checkpoints
/// falling between samples, a run stopped and resumed reports the same peaks as an
/// uninterrupted one; the peaks bound E_k from above and catch maxima between samples.
#[test]
fn observer_state_survives_interruption() {
    let s = Scratch::new(12_000);
    let text = std::fs::read_to_string(s.job()).expect("job").replace(
        "checkpoint_every = 1000",
        "checkpoint_every = 750\nobservers = [\"kinetic_energy_peak\"]",
    );
    std::fs::write(s.job(), text).expect("write");
    let reference = reference(&s);
    let db = s.db("observer");
    interrupted_job(&s, &db);
    let stopped_mid_interval = count(
        &db,
        "SELECT count(*) FROM runs WHERE status = 'interrupted' AND last_checkpoint_step % 100 != 0",
    );
    ok(s.run(&db));
    assert_same_as_reference(&db, &reference);
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM samples WHERE kinetic_energy_peak IS NULL \
             OR kinetic_energy_peak < kinetic_energy"
        ),
        0
    );
    assert!(
        count(
            &db,
            "SELECT count(*) FROM samples WHERE kinetic_energy_peak > kinetic_energy"
        ) > 0,
        "no peak between samples: the observer looks only at sampled steps"
    );
    // Checkpoints every 750 steps fall between samples in any case; a stop mid-interval adds one.
    eprintln!("runs stopped between two samples: {stopped_mid_interval}");
}

#[test]
fn an_unknown_observer_is_rejected_with_the_known_ones() {
    let s = Scratch::new(6_000);
    rejected(
        &s,
        "bad-observer",
        "checkpoint_every = 1000",
        "checkpoint_every = 1000\nobservers = [\"avalanche_oracle\"]",
        &[
            "bad-observer.toml:",
            "run.observers",
            "avalanche_oracle",
            "kinetic_energy_peak",
        ],
    );
}

/// An intact checkpoint of another run, copied under this run's newest file name, is refused
/// like a damaged one: the run falls back to its own previous checkpoint instead of continuing
/// the other run's trajectory (the file's CRC is checked against the catalogue's record).
#[test]
fn another_runs_checkpoint_is_refused_not_resumed() {
    let s = Scratch::new(14_000);
    let text = std::fs::read_to_string(s.job())
        .expect("job")
        .replace("max_attempts = 3", "max_attempts = 1");
    std::fs::write(s.job(), text).expect("write");
    let reference = reference(&s);
    let db = s.db("foreign");
    // Both runs stop at step 12500: their newest checkpoints are both at step 12000.
    let mut c = s.run(&db);
    c.env("POLYDEM_FAULT_PANIC_AT_STEP", "12500");
    assert!(!output(c).status.success());
    let newest = |id: i64| {
        query(
            &db,
            &format!("SELECT run_id, path FROM checkpoints WHERE run_id = {id} ORDER BY step DESC LIMIT 1"),
        )
        .lines()
        .nth(1)
        .map(|l| checkpoint_path(&db, l))
        .expect("a checkpoint")
    };
    let (one, two) = (newest(1), newest(2));
    assert_eq!(one.file_name(), two.file_name(), "both at the same step");
    std::fs::copy(&two, &one).expect("copy run 2's checkpoint over run 1's");
    let mut c = s.run(&db);
    c.arg("--retry-failed");
    let out = ok(c);
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        log.contains("belongs to another run") && log.contains("falling back"),
        "the foreign file is not reported:\n{log}"
    );
    assert_same_as_reference(&db, &reference);
}

/// The observers' tables are exactly-once: a run killed (SIGKILL, scheduler and workers) while
/// events are open and resumed from its checkpoints ends with the same `avalanches` and
/// `overlap_records` rows, bit for bit, as an uninterrupted run; the detector finds events at
/// all after the transient; each overlap record exceeds the one before by the observer's factor,
/// and the final state overlaps no deeper than the last record allows.
#[test]
fn observer_tables_survive_kills_identically() {
    let s = Scratch::new(1);
    let text = std::fs::read_to_string(s.job())
        .expect("job")
        .replace("steps = 1\n", "strain = 0.32\n")
        .replace(
            "checkpoint_every = 1000",
            "checkpoint_every = 7000\nobservers = [\"overlap_records\"]",
        )
        .replace("material.mu = [0.5, 5.0]", "material.mu = [0.5]")
        + "\n[avalanches]\ndiscard_strain = 0.2\ncalibrate_strain = 0.02\n";
    std::fs::write(s.job(), text).expect("write");
    let catalogue =
        |db: &std::path::Path| query(db, "SELECT * FROM avalanches ORDER BY run_id, start_step");
    let reference_db = s.db("reference");
    ok(s.run(&reference_db));
    let reference = catalogue(&reference_db);
    let events = reference.lines().count() - 1;
    assert!(events >= 5, "only {events} avalanches: {reference}");
    let db = s.db("killed");
    kill_repeatedly(|| s.run(&db), &db, 2, 500..2500, 7);
    ok(s.run(&db));
    assert_eq!(catalogue(&db), reference, "the avalanche catalogue differs");
    assert_eq!(samples(&db), samples(&reference_db));
    let records =
        |db: &std::path::Path| query(db, "SELECT * FROM overlap_records ORDER BY run_id, step");
    assert_eq!(
        records(&db),
        records(&reference_db),
        "the overlap records differ"
    );
    let fractions: Vec<f64> = query(&db, "SELECT fraction FROM overlap_records ORDER BY step")
        .lines()
        .skip(1)
        .map(|l| l.trim().parse().expect("a fraction"))
        .collect();
    assert!(fractions.len() >= 5, "only {} records", fractions.len());
    let growth = polydem::observer::overlap_records::GROWTH;
    assert!(
        fractions.windows(2).all(|w| w[1] > w[0] * growth),
        "{fractions:?}"
    );
    let newest = query(
        &db,
        "SELECT run_id, path FROM checkpoints ORDER BY step DESC LIMIT 1",
    );
    let last = checkpoint_path(&db, newest.lines().nth(1).expect("a checkpoint"));
    let world = polydem::checkpoint::read(&last)
        .expect("the final checkpoint")
        .world;
    let deepest = polydem_engine::measure::health::max_overlap(&world).expect("contacts");
    let record = *fractions.last().expect("a record");
    assert!(
        deepest.fraction <= record * growth,
        "{} > {record} · {growth}",
        deepest.fraction
    );
    // The catalogue view carries the run's parameters.
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM catalogue WHERE mu = 0.5 AND lambda = 1.0 AND orientation = 'H'"
        ),
        events as i64
    );
}

/// The same on the real `jobs/avalanches-small.toml` (two seeds, about 400 events): three
/// SIGKILLs of the whole session at random moments, then a resume, give the uninterrupted
/// catalogue bit for bit. Long (about four minutes on 2 cores): run it with `--ignored`.
#[test]
#[ignore = "long: runs jobs/avalanches-small.toml twice, about 4 minutes on 2 cores"]
fn avalanches_small_survives_kills_identically() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Checkpoints every 20 000 steps instead of every wall-clock minute, so that the kills land
    // after some (results do not depend on when checkpoints are taken).
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/jobs/avalanches-small.toml"
    ))
    .expect("job")
    .replace("checkpoint_minutes = 1.0", "checkpoint_every = 20000");
    let job = dir.path().join("avalanches-small.toml");
    std::fs::write(&job, text).expect("write");
    let run = |db: &std::path::Path| {
        let mut c = polydem();
        c.arg("run")
            .arg(&job)
            .arg("--db")
            .arg(db)
            .args(["--workers", "2"]);
        c
    };
    let catalogue =
        |db: &std::path::Path| query(db, "SELECT * FROM avalanches ORDER BY run_id, start_step");
    let reference_db = dir.path().join("reference.db");
    ok(run(&reference_db));
    let reference = catalogue(&reference_db);
    assert!(reference.lines().count() > 300, "fewer than 300 events");
    let db = dir.path().join("killed.db");
    kill_repeatedly(|| run(&db), &db, 3, 5_000..25_000, 11);
    assert!(
        count(
            &db,
            "SELECT count(*) FROM runs WHERE status != 'done' AND last_checkpoint_step > 0"
        ) > 0
            || count(&db, "SELECT count(*) FROM avalanches") > 0,
        "no kill landed after a checkpoint: the test proves nothing"
    );
    ok(run(&db));
    assert_eq!(catalogue(&db), reference, "the avalanche catalogue differs");
    assert_eq!(samples(&db), samples(&reference_db));
}
