//! `[run] threads` and `polydem run --threads`: the count is checked, results are bitwise those
//! of one thread, and the count is not part of a run's identity.

use crate::common;
use crate::common::{count, final_states, ok, polydem, rejected, samples, Scratch};

#[test]
fn zero_threads_is_rejected_with_the_key_and_the_fix() {
    let s = Scratch::new(1_000);
    rejected(
        &s,
        "zero-threads",
        "checkpoint_every = 1000",
        "checkpoint_every = 1000\nthreads = 0",
        &[
            "zero-threads.toml:",
            "run.threads",
            "threads >= 1",
            "no key",
        ],
    );
    let mut c = polydem();
    c.arg("run").arg(s.job()).arg("--threads").arg("0");
    let out = common::output(c);
    assert!(!out.status.success(), "--threads 0 accepted");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--threads"));
}

/// The smoke sweep on a 32 × 32 cell, large enough that every stage of the step runs on the
/// pool, with `[run] threads = 1` and `= 2`, and with `--threads 2` overriding the key: the same
/// samples and final states bit for bit; and the job with another count is the same runs.
#[test]
fn two_threads_store_bitwise_the_results_of_one() {
    let s = Scratch::new(2_000);
    let base = std::fs::read_to_string(s.job())
        .expect("job")
        .replace("nx = 16\nny = 16", "nx = 32\nny = 32");
    let with_threads = |t: u32| {
        base.replace(
            "checkpoint_every = 1000",
            &format!("checkpoint_every = 1000\nthreads = {t}"),
        )
    };
    let run = |text: String, db: &std::path::Path, extra: &[&str]| {
        std::fs::write(s.job(), text).expect("write job");
        let mut c = polydem();
        c.arg("run")
            .arg(s.job())
            .arg("--db")
            .arg(db)
            .args(["--workers", "1", "--yes"])
            .args(extra);
        ok(c);
    };
    let one = s.db("one");
    run(with_threads(1), &one, &[]);
    let reference = (samples(&one), final_states(&one));
    assert_eq!(reference.1.len(), 2, "two finished runs");
    for (name, text, extra) in [
        ("two", with_threads(2), &[][..]),
        ("override", with_threads(1), &["--threads", "2"][..]),
    ] {
        let db = s.db(name);
        run(text, &db, extra);
        assert!(samples(&db) == reference.0, "{name}: samples differ");
        assert_eq!(
            final_states(&db),
            reference.1,
            "{name}: final states differ"
        );
    }
    run(with_threads(2), &one, &[]);
    assert_eq!(
        count(&one, "SELECT count(*) FROM runs"),
        2,
        "another thread count made new runs"
    );
}

/// Workers of different sessions share the machine's cores: with every core but one held (as
/// another session's workers hold them), a run given two threads steps on one, says so, and
/// stores bitwise what a run on one thread stores.
#[test]
fn a_worker_steps_on_the_cores_other_sessions_leave_free() {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let s = Scratch::new(1_000);
    let tmp = s.dir.path().join("tmp");
    std::fs::create_dir_all(&tmp).expect("tmp");
    let run = |db: &std::path::Path, threads: &str| {
        let mut c = polydem();
        c.env("TMPDIR", &tmp)
            .arg("run")
            .arg(s.job())
            .arg("--db")
            .arg(db)
            .args(["--workers", "1", "--yes", "--threads", threads]);
        common::output(c)
    };
    let one = s.db("one");
    assert!(run(&one, "1").status.success());
    let dir = polydem::cores::claims_dir_in(&tmp);
    let others = polydem::cores::claim(&dir, cores, cores - 1).expect("claim");
    assert_eq!(others.held(), cores - 1);
    let two = s.db("two");
    let out = run(&two, "2");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert_eq!(
        count(&two, "SELECT count(*) FROM attempts WHERE threads != 1"),
        0,
        "a worker stepped on cores another session holds"
    );
    if cores >= 2 {
        assert!(err.contains("held by other polydem workers"), "{err}");
    }
    assert!(samples(&two) == samples(&one), "samples differ");
    assert_eq!(final_states(&two), final_states(&one));
    // Released, the cores are the next worker's.
    drop(others);
    if cores >= 2 {
        let free = s.db("free");
        assert!(run(&free, "2").status.success());
        assert_eq!(
            count(&free, "SELECT count(*) FROM attempts WHERE threads != 2"),
            0
        );
    }
}
