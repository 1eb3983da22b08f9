//! `[run] threads` and `polydem run --threads`: the count is checked, results are bitwise those
//! of one thread, and the count is not part of a run's identity.

mod common;

use common::{count, final_states, ok, polydem, rejected, samples, Scratch};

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
