//! Job management through the real binary: `jobs` counts, `cancel` (queued and running runs,
//! `--undo`), `forget` (exactly its rows and folders, confirmation, locked runs) and `export`
//! (values identical to the table's, params as an object, a closed pipe).

use crate::common;
use crate::common::{background, count, ok, output, polydem, query, query_command};
use std::collections::BTreeMap;
use std::io::BufRead;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The smoke job (two runs, μ = 0.5 and 5) with `steps` steps and the given text
/// replacements, and its database `m.db`.
struct Scratch {
    s: common::Scratch,
}

impl Scratch {
    fn new(steps: u64, edits: &[(&str, &str)]) -> Self {
        let s = common::Scratch::new(steps);
        let mut text = std::fs::read_to_string(s.job()).expect("job");
        for (from, to) in edits {
            assert!(text.contains(from), "edit {from:?} does not apply");
            text = text.replace(from, to);
        }
        std::fs::write(s.job(), text).expect("write job");
        Self { s }
    }

    fn dir(&self) -> &Path {
        self.s.dir.path()
    }

    fn job(&self) -> PathBuf {
        self.s.job()
    }

    fn db(&self) -> PathBuf {
        self.s.db("m")
    }

    fn run(&self, workers: u32) -> Command {
        let mut c = polydem();
        c.arg("run")
            .arg(self.job())
            .arg("--db")
            .arg(self.db())
            .arg("--workers")
            .arg(workers.to_string());
        c
    }

    /// `polydem SUBCOMMAND --db DB ARGS…`
    fn cmd(&self, sub: &str, args: &[&str]) -> Command {
        let mut c = polydem();
        c.arg(sub).arg("--db").arg(self.db()).args(args);
        c
    }
}

/// Runs and must fail; returns its stderr.
fn fails(c: Command) -> String {
    let out = output(c);
    assert!(
        !out.status.success(),
        "polydem succeeded but should not have"
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn stdout(out: &Output) -> String {
    String::from_utf8(out.stdout.clone()).expect("utf8")
}

/// Every row of every table, and every file under the run folders with its bytes.
fn everything(db: &Path) -> (Vec<String>, BTreeMap<PathBuf, Vec<u8>>) {
    let tables = ["jobs", "runs", "samples", "checkpoints"]
        .map(|t| query(db, &format!("SELECT * FROM {t} ORDER BY 1, 2")))
        .to_vec();
    (tables, files(&db.with_file_name("m.runs")))
}

fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files(&p));
        } else {
            out.insert(p.clone(), std::fs::read(&p).expect("read"));
        }
    }
    out
}

fn jobs_json(s: &Scratch) -> serde_json::Value {
    let out = ok(s.cmd("jobs", &["--json"]));
    serde_json::from_slice(&out.stdout).expect("jobs --json is JSON")
}

/// `polydem jobs --json` agrees with the runs table: per status (cancelled runs that are not
/// done counted apart), the total and the number of versions.
fn assert_jobs_match_the_table(s: &Scratch) {
    let db = s.db();
    let jobs = jobs_json(s);
    let names = query(&db, "SELECT DISTINCT name FROM jobs ORDER BY name");
    let names: Vec<&str> = names.lines().skip(1).collect();
    assert_eq!(jobs.as_array().expect("array").len(), names.len(), "{jobs}");
    for j in jobs.as_array().expect("array") {
        let name = j["name"].as_str().expect("name");
        let of = format!("JOIN jobs j ON j.id = r.job_id WHERE j.name = '{name}'");
        let live = "(r.cancelled_at IS NULL OR r.status = 'done')";
        for status in ["queued", "running", "done", "failed", "interrupted"] {
            let n = count(
                &db,
                &format!("SELECT count(*) FROM runs r {of} AND r.status = '{status}' AND {live}"),
            );
            assert_eq!(j["runs"][status], n, "{status} of {name}: {j}");
        }
        let cancelled = count(
            &db,
            &format!("SELECT count(*) FROM runs r {of} AND NOT {live}"),
        );
        assert_eq!(j["runs"]["cancelled"], cancelled, "{j}");
        let total = count(&db, &format!("SELECT count(*) FROM runs r {of}"));
        assert_eq!(j["runs"]["total"], total, "{j}");
        let versions = count(
            &db,
            &format!("SELECT count(*) FROM jobs WHERE name = '{name}'"),
        );
        assert_eq!(j["versions"], versions, "{j}");
    }
}

fn status_of(db: &Path, run: i64) -> (String, u64, bool) {
    let csv = query(
        db,
        &format!("SELECT status, step, cancelled_at IS NOT NULL FROM runs WHERE id = {run}"),
    );
    let line = csv.lines().nth(1).expect("run row");
    let f: Vec<&str> = line.split(',').collect();
    (f[0].to_string(), f[1].parse().expect("step"), f[2] == "1")
}

/// Run 1's step, or `None` while the database is missing or not yet set up by its scheduler.
fn progress_of_run_1(db: &Path) -> Option<u64> {
    let mut c = query_command(db, "SELECT step FROM runs WHERE id = 1");
    let out = c.stdin(Stdio::null()).output().ok()?;
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .nth(1)?
        .trim()
        .parse()
        .ok()
}

/// Wait until `cond` holds (polling), or panic after `limit`.
fn wait_until(what: &str, limit: Duration, mut cond: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(t0.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Take a run folder's lock as a worker does; `None` if someone holds it.
fn try_lock(db: &Path, run: i64) -> Option<std::fs::File> {
    let dir = polydem::checkpoint::run_dir(db, run);
    std::fs::create_dir_all(&dir).expect("mkdir");
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(dir.join("lock"))
        .expect("open lock");
    // SAFETY: flock on a descriptor we own.
    let r = unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    (r == 0).then_some(f)
}

#[test]
fn forget_removes_exactly_its_runs_and_jobs_counts_follow() {
    let s = Scratch::new(1000, &[]);
    let db = s.db();
    ok(s.run(2));
    assert_jobs_match_the_table(&s);
    assert_eq!(jobs_json(&s)[0]["runs"]["done"], 2);
    // An edited job file with other friction values is a second version of the job, with two
    // runs of its own (an edit of the description alone would reuse the runs it has).
    let text = std::fs::read_to_string(s.job()).expect("job");
    let v2 = text
        .replace("smoke test", "smoke test v2")
        .replace("material.mu = [0.5, 5.0]", "material.mu = [0.25, 2.5]");
    assert_ne!(v2, text);
    std::fs::write(s.job(), v2).expect("write");
    ok(s.run(2));
    let j = jobs_json(&s);
    assert_eq!(
        (j[0]["versions"].clone(), j[0]["runs"]["total"].clone()),
        (2.into(), 4.into())
    );
    assert_jobs_match_the_table(&s);
    let table = stdout(&ok(s.cmd("jobs", &[])));
    assert!(table.starts_with("job "), "{table}");
    assert!(
        table
            .lines()
            .nth(1)
            .is_some_and(|l| l.starts_with("smoke ")),
        "{table}"
    );

    let others = |db: &Path| {
        let (tables, files) = everything(db);
        // `jobs` whole (job 1 keeps run 2); `runs`, `samples` and `checkpoints` rows start with
        // their run id: the rows not starting with "1," are those of the other runs.
        let of_others: Vec<String> = tables
            .iter()
            .enumerate()
            .map(|(i, t)| {
                t.lines()
                    .filter(|l| i == 0 || !l.starts_with("1,"))
                    .collect::<Vec<_>>()
                    .join("\n")
            })
            .collect();
        let run1 = polydem::checkpoint::run_dir(db, 1);
        let files: BTreeMap<PathBuf, Vec<u8>> = files
            .into_iter()
            .filter(|(p, _)| !p.starts_with(&run1))
            .collect();
        (of_others, files)
    };
    let before = others(&db);
    assert!(count(&db, "SELECT count(*) FROM samples WHERE run_id = 1") > 0);
    let out = ok(s.cmd("forget", &["--run", "1", "--yes"]));
    assert!(stdout(&out).contains("forgot run 1"), "{}", stdout(&out));
    for sql in [
        "SELECT count(*) FROM samples WHERE run_id = 1",
        "SELECT count(*) FROM checkpoints WHERE run_id = 1",
        "SELECT count(*) FROM runs WHERE id = 1",
    ] {
        assert_eq!(count(&db, sql), 0, "{sql}");
    }
    assert!(
        !polydem::checkpoint::run_dir(&db, 1).exists(),
        "run-1 folder left"
    );
    // Job 1 still has run 2: its row stays; everything else is byte-identical.
    assert_eq!(
        others(&db),
        before,
        "forget touched rows or files of other runs"
    );
    assert_eq!(count(&db, "SELECT count(*) FROM jobs"), 2);
    let j = jobs_json(&s);
    assert_eq!(
        (j[0]["runs"]["done"].clone(), j[0]["runs"]["total"].clone()),
        (3.into(), 3.into())
    );
    assert_jobs_match_the_table(&s);

    // The last run of version 1 takes its job row with it.
    ok(s.cmd("forget", &["--run", "2", "--yes"]));
    assert_eq!(count(&db, "SELECT count(*) FROM jobs"), 1);
    assert_eq!(jobs_json(&s)[0]["versions"], 1);
    assert_jobs_match_the_table(&s);

    // By name: every run of every version, all their rows and folders.
    ok(s.cmd("forget", &["--job", "smoke", "--yes"]));
    for t in ["jobs", "runs", "samples", "checkpoints"] {
        assert_eq!(count(&db, &format!("SELECT count(*) FROM {t}")), 0, "{t}");
    }
    assert!(
        files(&db.with_file_name("m.runs")).is_empty(),
        "run folders left"
    );
    assert_eq!(jobs_json(&s), serde_json::json!([]));
    assert!(stdout(&ok(s.cmd("jobs", &[]))).starts_with("no jobs in"));
}

/// Two jobs whose sweeps give the same parameters share their runs: forgetting either by name
/// keeps every row and file of the runs the other still has, whichever recorded them first.
#[test]
fn forget_job_keeps_the_runs_another_job_shares() {
    let s = Scratch::new(1000, &[]);
    let db = s.db();
    // Job "other" (another file, the same sweep) is recorded second and shares both runs.
    let other = s.dir().join("jobs/other.toml");
    std::fs::copy(s.job(), &other).expect("copy job");
    ok(s.run(2));
    let mut c = polydem();
    c.args(["run", "--workers", "2", "--db"])
        .arg(&db)
        .arg(&other);
    ok(c);
    assert_eq!(count(&db, "SELECT count(*) FROM runs"), 2);
    assert_eq!(count(&db, "SELECT count(*) FROM job_runs"), 4);
    let before = everything(&db);

    // The job that recorded the runs first goes: the runs stay, now recorded by "other".
    let out = ok(s.cmd("forget", &["--job", "smoke", "--yes"]));
    let text = stdout(&out);
    assert!(text.contains("kept run 1: job other has it too"), "{text}");
    assert!(text.contains("no run was deleted"), "{text}");
    let (tables, folders) = everything(&db);
    assert_eq!(folders, before.1, "run folders or checkpoints changed");
    assert_eq!(
        tables[2..],
        before.0[2..],
        "samples or checkpoint rows changed"
    );
    assert_eq!(
        query(&db, "SELECT DISTINCT name FROM jobs"),
        "name\nother\n",
        "job rows"
    );
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM runs r JOIN jobs j ON j.id = r.job_id WHERE j.name = 'other'"
        ),
        2
    );
    assert_eq!(count(&db, "SELECT count(*) FROM job_runs"), 2);
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM runs WHERE job_id NOT IN (SELECT id FROM jobs)"
        ),
        0,
        "a run names a forgotten job"
    );
    assert_eq!(jobs_json(&s)[0]["runs"]["done"], 2);
    assert_jobs_match_the_table(&s);
    // "other" resumes nothing: its runs are done.
    let mut c = polydem();
    c.args(["run", "--db"]).arg(&db).arg(&other);
    ok(c);
    assert_eq!(everything(&db).0[2..], before.0[2..]);

    // The last job that has them takes them with it.
    let out = ok(s.cmd("forget", &["--job", "other", "--yes"]));
    assert!(stdout(&out).contains("forgot run 1, 2"), "{}", stdout(&out));
    for t in ["jobs", "runs", "samples", "checkpoints", "job_runs"] {
        assert_eq!(count(&db, &format!("SELECT count(*) FROM {t}")), 0, "{t}");
    }
    assert!(
        files(&db.with_file_name("m.runs")).is_empty(),
        "run folders left"
    );
}

#[test]
fn forget_refuses_without_a_terminal_or_for_a_locked_run_and_changes_nothing() {
    let s = Scratch::new(1000, &[]);
    let db = s.db();
    ok(s.run(2));
    let before = everything(&db);

    // stdin is not a terminal (null) and no --yes.
    let err = fails(s.cmd("forget", &["--run", "1"]));
    assert!(
        err.contains("--yes") && err.contains("not a terminal"),
        "{err}"
    );
    assert_eq!(
        everything(&db),
        before,
        "a refused forget changed something"
    );

    // Run 2 is held by a "worker" (this test, holding its lock like one).
    let held = try_lock(&db, 2).expect("lock free");
    for args in [
        &["--run", "1", "2", "--yes"][..],
        &["--job", "smoke", "--yes"],
    ] {
        let err = fails(s.cmd("forget", args));
        assert!(err.contains("run 2 is busy"), "{err}");
        assert!(!err.contains("run 1 is busy"), "{err}");
        assert_eq!(
            everything(&db),
            before,
            "a refused forget changed something"
        );
    }

    // Bad input names what was asked for and where to look.
    let err = fails(s.cmd("forget", &["--run", "99", "--yes"]));
    assert!(
        err.contains("no run 99") && err.contains("polydem status"),
        "{err}"
    );
    let err = fails(s.cmd("cancel", &["--job", "nope"]));
    assert!(
        err.contains("no job \"nope\"") && err.contains("polydem jobs"),
        "{err}"
    );
    let err = fails(s.cmd("export", &["99"]));
    assert!(err.contains("no run 99"), "{err}");
    let mut c = polydem();
    c.args(["forget", "--run", "1", "--yes", "--db"])
        .arg(s.dir().join("missing.db"));
    assert!(fails(c).contains("no database at"));
    assert!(!s.dir().join("missing.db").exists());
    assert_eq!(everything(&db), before);

    drop(held);
    ok(s.cmd("forget", &["--run", "1", "2", "--yes"]));
    assert_eq!(count(&db, "SELECT count(*) FROM runs"), 0);
}

#[test]
fn a_cancelled_queued_run_is_never_started_until_undo() {
    let s = Scratch::new(30_000, &[]);
    let db = s.db();
    // One worker: run 1 runs, run 2 waits in the session's queue.
    let mut child = background(s.run(1));
    wait_until("run 1 to make progress", Duration::from_secs(60), || {
        progress_of_run_1(&db).is_some_and(|step| step > 0)
    });
    let out = ok(s.cmd("cancel", &["--run", "2"]));
    let text = stdout(&out);
    assert!(
        text.contains("run 2: cancelled (queued at step 0/30000)"),
        "{text}"
    );
    assert!(child.wait().expect("wait").success());
    assert_eq!(status_of(&db, 1).0, "done");
    assert_eq!(status_of(&db, 2), ("queued".into(), 0, true));
    assert_eq!(
        count(&db, "SELECT count(*) FROM samples WHERE run_id = 2"),
        0
    );
    assert_eq!(jobs_json(&s)[0]["runs"]["cancelled"], 1);
    assert_jobs_match_the_table(&s);

    // Not by a later run, nor by resume, nor with --retry-failed.
    let out = ok(s.run(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("0 to run"));
    ok(s.cmd("resume", &["--retry-failed"]));
    assert_eq!(status_of(&db, 2), ("queued".into(), 0, true));
    // Cancelling again or cancelling a done run changes nothing.
    let text = stdout(&ok(s.cmd("cancel", &["--job", "smoke"])));
    assert!(text.contains("run 1: done; nothing to cancel"), "{text}");
    assert!(text.contains("run 2: already cancelled"), "{text}");

    let text = stdout(&ok(s.cmd("cancel", &["--undo", "--run", "2"])));
    assert!(text.contains("run 2: cancellation undone"), "{text}");
    ok(s.run(2));
    assert_eq!(status_of(&db, 2), ("done".into(), 30_000, false));
    assert_eq!(
        count(&db, "SELECT count(*) FROM samples WHERE run_id = 2"),
        301
    );
}

#[test]
fn cancelling_a_running_run_stops_its_worker_and_no_other_process() {
    let s = Scratch::new(400_000, &[]);
    let db = s.db();
    // Leave run 1 `running` with no live worker: SIGKILL the scheduler (its worker dies with it).
    let mut child = background(s.run(1));
    wait_until("run 1 to make progress", Duration::from_secs(60), || {
        progress_of_run_1(&db).is_some_and(|step| step > 0)
    });
    child.kill().expect("kill");
    let _ = child.wait();
    wait_until("the worker to die", Duration::from_secs(30), || {
        try_lock(&db, 1).is_some()
    });
    assert_eq!(status_of(&db, 1).0, "running");

    // Run 2 claims a process that is not its worker; run 1 gets a real worker, from a copy of
    // the binary whose name does not say polydem (a worker is known by its arguments).
    let mut impostor = Command::new("sleep").arg("60").spawn().expect("sleep");
    let renamed = s.dir().join("dem-worker");
    std::fs::copy(env!("CARGO_BIN_EXE_polydem"), &renamed).expect("copy binary");
    let mut c = Command::new(&renamed);
    c.env("RUST_LOG", "info")
        .arg("worker")
        .arg("--db")
        .arg(&db)
        .arg("--run")
        .arg("1");
    let mut worker = background(c);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    rt.block_on(async {
        let store = polydem::store::Store::open(&db).await.expect("open");
        store
            .start_attempt(1, Some(worker.id()))
            .await
            .expect("claim 1");
        store
            .start_attempt(2, Some(impostor.id()))
            .await
            .expect("claim 2");
        store.close().await;
    });
    let step = status_of(&db, 1).1;
    wait_until(
        "the worker to make progress",
        Duration::from_secs(30),
        || status_of(&db, 1).1 > step,
    );

    let text = stdout(&ok(s.cmd("cancel", &["--run", "1", "2"])));
    assert!(
        text.contains(&format!(
            "asked its worker (pid {}) to checkpoint",
            worker.id()
        )),
        "{text}"
    );
    assert!(
        text.contains(&format!("pid {} is not its worker", impostor.id())),
        "{text}"
    );
    let t0 = Instant::now();
    let code = loop {
        if let Some(st) = worker.try_wait().expect("wait") {
            break st.code();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the worker did not stop"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(code, Some(polydem::worker::EXIT_INTERRUPTED));
    assert!(
        impostor.try_wait().expect("wait").is_none(),
        "the impostor was signalled"
    );
    let _ = impostor.kill();
    let _ = impostor.wait();
    let (status, step, cancelled) = status_of(&db, 1);
    assert_eq!((status.as_str(), cancelled), ("interrupted", true));
    let ckpt = count(&db, "SELECT last_checkpoint_step FROM runs WHERE id = 1");
    assert_eq!(
        ckpt as u64, step,
        "the worker stopped without a final checkpoint"
    );

    // Neither run is started again.
    ok(s.run(2));
    assert_eq!(status_of(&db, 1), ("interrupted".into(), step, true));
    assert_eq!(status_of(&db, 2).1, 0);
    assert_jobs_match_the_table(&s);
}

/// The data lines of an export CSV, after its `# key = value` block: (keys, header, rows).
fn parse_csv(text: &str) -> (BTreeMap<String, String>, Vec<String>, Vec<Vec<String>>) {
    let mut keys = BTreeMap::new();
    let mut lines = text.lines();
    let header = loop {
        let l = lines.next().expect("a header row");
        match l.strip_prefix("# ") {
            Some(kv) => {
                let (k, v) = kv
                    .split_once(" = ")
                    .unwrap_or((kv.trim_end_matches(" ="), ""));
                keys.insert(k.to_string(), v.to_string());
            }
            None => break l.split(',').map(str::to_string).collect(),
        }
    };
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (keys, header, rows)
}

fn bits(cell: &str) -> u64 {
    cell.parse::<f64>()
        .unwrap_or_else(|_| panic!("not a number: {cell:?}"))
        .to_bits()
}

#[test]
fn export_gives_the_stored_values_exactly_and_ends_quietly_on_a_closed_pipe() {
    let s = Scratch::new(2000, &[("sample_every = 100", "sample_every = 1")]);
    let db = s.db();
    ok(s.run(2));
    let all: Vec<&str> = polydem::quantity::Quantity::ALL
        .iter()
        .map(|q| q.column())
        .collect();
    for (run, mu) in [(1, "0.5"), (2, "5.0")] {
        let csv = stdout(&ok(s.cmd("export", &[&run.to_string()])));
        let (keys, header, rows) = parse_csv(&csv);
        assert_eq!(keys["run_id"], run.to_string());
        assert_eq!(keys["job_name"], "smoke");
        assert_eq!(keys["status"], "done");
        assert_eq!(keys["dt"], "0.005");
        assert_eq!(keys["material.mu"], mu);
        assert_eq!(keys["scene.kind"], "slow_shear");
        assert_eq!(keys["run.sample_every"], "1");
        // Exactly the columns that are not NULL for this run.
        let non_null = query(
            &db,
            &format!(
                "SELECT {} FROM samples WHERE run_id = {run}",
                all.iter()
                    .map(|c| format!("count({c}) > 0"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        );
        let flags: Vec<&str> = non_null.lines().nth(1).expect("row").split(',').collect();
        let expected: Vec<String> = std::iter::once("step".to_string())
            .chain(
                all.iter()
                    .zip(&flags)
                    .filter(|(_, f)| **f == "1")
                    .map(|(c, _)| c.to_string()),
            )
            .collect();
        assert_eq!(header, expected);
        assert!(
            !header.iter().any(|c| c == "kinetic_energy_peak"),
            "observer off"
        );
        let table = query(
            &db,
            &format!(
                "SELECT {} FROM samples WHERE run_id = {run} ORDER BY step",
                header.join(", ")
            ),
        );
        let table: Vec<Vec<&str>> = table
            .lines()
            .skip(1)
            .map(|l| l.split(',').collect())
            .collect();
        assert_eq!(rows.len(), 2001);
        assert_eq!(rows.len(), table.len());
        for (mine, theirs) in rows.iter().zip(&table) {
            assert_eq!(mine[0], theirs[0], "step");
            assert_eq!(mine.len(), theirs.len());
            for (a, b) in mine.iter().zip(theirs).skip(1) {
                assert_eq!(bits(a), bits(b), "{a} vs {b} at step {}", mine[0]);
            }
        }

        // JSON: the same header and values; params an object; one sample row per line.
        let json = stdout(&ok(s.cmd("export", &[&run.to_string(), "--format", "json"])));
        let v: serde_json::Value = serde_json::from_str(&json).expect("export is JSON");
        assert!(v["params"].is_object(), "params is not an object");
        assert_eq!(v["params"]["material"]["mu"].as_f64(), mu.parse().ok());
        assert_eq!(v["run"]["id"], run);
        assert_eq!(v["run"]["job_name"], "smoke");
        assert_eq!(v["columns"], serde_json::json!(header));
        assert_eq!(v["samples"].as_array().map(Vec::len), Some(2001));
        // Compare the number text itself (serde_json parses floats only approximately).
        let body = json.split_once("\"samples\": [").expect("samples").1;
        let lines: Vec<&str> = body.lines().filter(|l| l.starts_with('[')).collect();
        assert_eq!(lines.len(), rows.len());
        for (line, row) in lines.iter().zip(&rows) {
            let cells: Vec<&str> = line
                .trim_end_matches(',')
                .trim_start_matches('[')
                .trim_end_matches(']')
                .split(',')
                .collect();
            assert_eq!(cells[0], row[0]);
            for (a, b) in cells.iter().zip(row).skip(1) {
                assert_eq!(bits(a), bits(b));
            }
        }

        // --out writes the same bytes, and leaves no temporary file behind.
        let file = s.dir().join(format!("run-{run}.csv"));
        let mut c = s.cmd("export", &[&run.to_string(), "--out"]);
        c.arg(&file);
        ok(c);
        assert_eq!(std::fs::read_to_string(&file).expect("out"), csv);
        let stray = std::fs::read_dir(s.dir())
            .expect("ls")
            .flatten()
            .any(|e| e.file_name().to_string_lossy().contains(".tmp-"));
        assert!(!stray, "temporary export file left");
    }

    // `| head -1`: the reader goes away after one line of about a megabyte of output.
    for format in ["csv", "json"] {
        let mut child = s
            .cmd("export", &["1", "--format", format])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn");
        let mut first = String::new();
        std::io::BufReader::new(child.stdout.take().expect("stdout"))
            .read_line(&mut first)
            .expect("read");
        assert!(!first.is_empty());
        let out = child.wait_with_output().expect("wait");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.success(),
            "{format}: export failed on a closed pipe: {err}"
        );
        assert!(
            !err.contains("panicked") && !err.contains("error:"),
            "{err}"
        );
    }
}
