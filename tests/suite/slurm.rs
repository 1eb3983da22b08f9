//! The Slurm launcher against a real single-node Slurm cluster, started by the test itself with
//! `scripts/slurm-up.sh` (root, Debian's slurmctld/slurmd/munge): a sweep through Slurm gives
//! the rows and final states of a local run; `scancel` of a running job leaves the run
//! interrupted and a resume finishes it identically; a time limit splits a run over several
//! allocations without changing a bit; a worker SIGKILLed on the node is retried; options
//! Slurm refuses are reported before anything is recorded.
//!
//! The cluster has two cores, so the tests take turns.

use crate::common::*;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Whether the private cluster's slurmctld is running now (its pid file names a live
/// slurmctld).
fn slurmctld_alive() -> bool {
    let dir = std::env::var("POLYDEM_SLURM_DIR").unwrap_or_else(|_| "/tmp/polydem-slurm".into());
    std::fs::read_to_string(Path::new(&dir).join("run/slurmctld.pid"))
        .ok()
        .and_then(|pid| std::fs::read_to_string(format!("/proc/{}/comm", pid.trim())).ok())
        .is_some_and(|comm| comm.trim() == "slurmctld")
}

/// `SLURM_CONF` of the cluster, started once per test process.
///
/// A cluster this process started is stopped once no test process uses it any more, so that
/// the tests share one cluster whether they run in one process (`cargo test`) or one process
/// each (`cargo nextest`, which runs them one at a time in the `slurm-cluster` group of
/// `.config/nextest.toml`). Each process holds a shared `flock` on `<dir>.users` for its life;
/// the starter's watcher, in its own session, waits for its process to end and then tears the
/// cluster down under the exclusive lock, retrying while another process holds the shared one.
/// A process that finds a teardown under way waits for it and starts the cluster afresh. A
/// cluster that was up before any test started it is someone's, and stays.
fn cluster() -> &'static str {
    static CONF: OnceLock<(String, std::fs::File)> = OnceLock::new();
    let (conf, _users) = CONF.get_or_init(|| {
        let dir =
            std::env::var("POLYDEM_SLURM_DIR").unwrap_or_else(|_| "/tmp/polydem-slurm".into());
        let lock = format!("{dir}.users");
        let users = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock)
            .unwrap_or_else(|e| panic!("{lock}: {e}"));
        // SAFETY: flock on a descriptor this function owns; the lock lasts as long as `users`.
        let locked = unsafe { libc::flock(std::os::fd::AsRawFd::as_raw_fd(&users), libc::LOCK_SH) };
        assert_eq!(
            locked,
            0,
            "shared lock on {lock}: {}",
            std::io::Error::last_os_error()
        );
        let was_up = slurmctld_alive();
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/slurm-up.sh");
        if !was_up {
            let down = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/slurm-down.sh");
            // flock exits 75 while another test process holds its shared lock.
            let watch = format!(
                "while kill -0 {} 2>/dev/null; do sleep 0.5; done; \
                 while :; do sleep 2; flock -x -n -E 75 '{lock}' bash {down}; \
                 [ $? -ne 75 ] && break; done",
                std::process::id()
            );
            // `setsid -f` forks the watcher into its own session and returns at once.
            let started = Command::new("setsid")
                .args(["-f", "bash", "-c", &watch])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .expect("setsid runs");
            assert!(started.success(), "the watcher did not start: {started}");
        }
        let out = Command::new("bash")
            .arg(script)
            .stderr(Stdio::inherit())
            .output()
            .expect("bash runs");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "scripts/slurm-up.sh failed ({}): {stdout}",
            out.status
        );
        let conf = stdout
            .lines()
            .last()
            .and_then(|l| l.strip_prefix("export SLURM_CONF="))
            .map(|c| c.trim_matches(|ch| ch == '"' || ch == '\'').to_string())
            .unwrap_or_else(|| panic!("no SLURM_CONF in the script's output: {stdout}"));
        (conf, users)
    });
    conf
}

/// One test at a time on the cluster's two cores.
fn turn() -> std::sync::MutexGuard<'static, ()> {
    static TURN: Mutex<()> = Mutex::new(());
    TURN.lock().unwrap_or_else(|p| p.into_inner())
}

fn with_slurm(mut c: Command) -> Command {
    c.env("SLURM_CONF", cluster());
    c
}

/// `polydem run JOB --db DB --launcher slurm --yes`.
fn slurm_run(job: &Path, db: &Path) -> Command {
    let mut c = polydem();
    c.arg("run")
        .arg(job)
        .arg("--db")
        .arg(db)
        .arg("--launcher")
        .arg("slurm")
        .arg("--yes");
    with_slurm(c)
}

/// Run `c` to its end, killing it after `limit`.
fn finish(c: Command, limit: Duration) -> std::process::Output {
    let mut child = spawn_logged(c);
    wait_until_exit(&mut child, limit);
    child.wait_with_output().expect("output")
}

fn spawn_logged(mut c: Command) -> Child {
    c.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("polydem starts")
}

fn wait_until_exit(child: &mut Child, limit: Duration) {
    let t0 = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("polydem did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// A scratch copy of the smoke sweep with `steps` steps, `runs` values of μ and the given
/// `[launcher]` table.
fn job(steps: u64, runs: usize, launcher: &str) -> Scratch {
    let s = Scratch::new(steps);
    let mu = if runs == 1 {
        "material.mu = [0.5]"
    } else {
        "material.mu = [0.5, 5.0]"
    };
    let text = std::fs::read_to_string(s.job())
        .expect("job")
        .replace("material.mu = [0.5, 5.0]", mu);
    std::fs::write(s.job(), format!("{text}\n{launcher}\n")).expect("job");
    s
}

/// Nothing of the exchange is left in the run folders once every run is done.
fn assert_no_bundles_left(db: &Path) {
    let runs = db.with_extension("runs");
    for entry in std::fs::read_dir(&runs).expect("run folders").flatten() {
        if !entry.path().is_dir() {
            continue; // the job arrays' scripts
        }
        for f in std::fs::read_dir(entry.path())
            .expect("run folder")
            .flatten()
        {
            let name = f.file_name().to_string_lossy().into_owned();
            assert!(
                !name.starts_with("bundle-"),
                "{name} left in {}",
                entry.path().display()
            );
        }
    }
}

fn launcher_jobs(db: &Path) -> Vec<String> {
    query(db, "SELECT launcher_job FROM runs ORDER BY id")
        .lines()
        .skip(1)
        .map(str::to_string)
        .collect()
}

#[test]
fn a_sweep_through_slurm_gives_the_rows_of_a_local_run() {
    let _turn = turn();
    let s = job(6000, 2, "");
    let want = reference(&s);
    let db = s.db("slurm");
    let out = finish(slurm_run(&s.job(), &db), Duration::from_secs(240));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_same_as_reference(&db, &want);
    assert_no_bundles_left(&db);
    // Launched together, the two runs went as one job array.
    let jobs = launcher_jobs(&db);
    assert_eq!(jobs.len(), 2);
    let array = jobs[0]
        .trim_matches('"')
        .strip_prefix("slurm:")
        .and_then(|j| j.strip_suffix("_0"))
        .unwrap_or_else(|| panic!("{jobs:?}"))
        .to_string();
    assert_eq!(
        jobs[1].trim_matches('"'),
        format!("slurm:{array}_1"),
        "{jobs:?}"
    );
    // The ingested checkpoints are pruned as a local run prunes them.
    assert_eq!(
        query(&db, "SELECT count(*) AS n FROM checkpoints"),
        query(&s.db("reference"), "SELECT count(*) AS n FROM checkpoints")
    );
    let mut st = polydem();
    st.args(["status", "--db"]).arg(&db);
    let status = String::from_utf8_lossy(&ok(with_slurm(st)).stdout).into_owned();
    assert!(status.contains("done (slurm "), "{status}");
}

#[test]
fn options_slurm_refuses_are_reported_before_anything_is_recorded() {
    let _turn = turn();
    for (launcher, expect) in [
        ("[launcher]\npartition = \"nope\"", "invalid partition"),
        (
            "[launcher]\nsbatch_options = [\"--no-such-option\"]",
            "unrecognized option",
        ),
        ("[launcher]\ntime_limit = \"soon\"", "Invalid --time"),
    ] {
        let s = job(1000, 1, launcher);
        let db = s.db("refused");
        let out = finish(slurm_run(&s.job(), &db), Duration::from_secs(60));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{launcher}: accepted");
        assert!(err.contains(expect), "{launcher}: {err}");
        assert!(err.contains("[launcher]"), "{launcher}: {err}");
        assert!(err.contains("nothing was recorded"), "{launcher}: {err}");
        assert!(!db.exists(), "{launcher}: a database was created");
    }
    // An unknown key of the table is a job-file error with its place.
    let s = job(1000, 1, "[launcher]\npartitoin = \"debug\"");
    let out = finish(slurm_run(&s.job(), &s.db("typo")), Duration::from_secs(60));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("partitoin"), "{err}");
}

/// Wait until run 1 of `db` is running on a node with progress; its Slurm job id.
fn running_job(db: &Path, child: &mut Child) -> String {
    let t0 = Instant::now();
    loop {
        assert!(
            child.try_wait().expect("wait").is_none(),
            "polydem ended before the run got going"
        );
        assert!(t0.elapsed() < Duration::from_secs(120), "no progress");
        // The runner may still be creating the database and migrating it (a query then fails
        // on a missing table or column): only a successful query counts.
        let out = db.exists().then(|| {
            output(query_command(
                db,
                "SELECT launcher_job, step FROM runs WHERE id = 1 AND status = 'running'",
            ))
        });
        if let Some(out) = out.filter(|o| o.status.success()) {
            let rows = String::from_utf8_lossy(&out.stdout);
            if let Some(line) = rows.lines().nth(1) {
                let (job, step) = line.split_once(',').expect("two columns");
                if step.parse::<u64>().unwrap_or(0) > 0 {
                    if let Some(id) = job.trim_matches('"').strip_prefix("slurm:") {
                        return id.to_string();
                    }
                }
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn scancel_interrupts_a_run_and_a_resume_finishes_it_identically() {
    let _turn = turn();
    let s = job(40000, 1, "");
    let want = reference(&s);
    let db = s.db("cancelled");
    let mut child = spawn_logged(slurm_run(&s.job(), &db));
    let slurm_job = running_job(&db, &mut child);
    let mut scancel = with_slurm(Command::new("scancel"));
    scancel.arg(&slurm_job);
    ok(scancel);
    wait_until_exit(&mut child, Duration::from_secs(60));
    let out = child.wait_with_output().expect("output");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "a cancelled run is not a success: {err}"
    );
    assert!(err.contains("interrupted"), "{err}");
    let st = statuses(&db);
    assert_eq!(st[0].1, "interrupted", "{st:?}");
    assert!(st[0].2 > 0 && st[0].2 < 40000, "stopped part way: {st:?}");
    assert!(
        err.contains("continue with: polydem run") && err.contains("--launcher slurm"),
        "{err}"
    );
    // What it committed before the cancel is kept; `resume` on Slurm continues from it, with
    // the recorded job's [launcher] options.
    let mut resume = polydem();
    resume
        .args(["resume", "--launcher", "slurm", "--db"])
        .arg(&db);
    let out = finish(with_slurm(resume), Duration::from_secs(240));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let jobs = launcher_jobs(&db);
    assert!(
        jobs[0].starts_with("slurm:") && jobs[0] != format!("slurm:{slurm_job}"),
        "resumed as a new Slurm job: {jobs:?}"
    );
    assert_same_as_reference(&db, &want);
    assert_no_bundles_left(&db);
}

/// The pid of the worker of run 1 of `db` (a process on this node, as Slurm started it).
fn worker_pid(db: &Path) -> Option<u32> {
    let db = std::path::absolute(db).ok()?;
    let needle = format!("worker --remote --db {} --run 1", db.display());
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.contains(&needle) && !cmd.starts_with("/bin/bash") {
            return Some(pid);
        }
    }
    None
}

#[test]
fn a_worker_killed_on_the_node_is_retried_with_identical_results() {
    let _turn = turn();
    let s = job(40000, 1, "");
    let want = reference(&s);
    let db = s.db("killed");
    let mut child = spawn_logged(slurm_run(&s.job(), &db));
    running_job(&db, &mut child);
    let pid = worker_pid(&db).expect("the worker runs on this node");
    signal(pid, nix::sys::signal::Signal::SIGKILL);
    wait_until_exit(&mut child, Duration::from_secs(240));
    let out = child.wait_with_output().expect("output");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("SIGKILL"), "the kill is reported: {err}");
    assert_same_as_reference(&db, &want);
    let attempts = query(&db, "SELECT attempts FROM runs WHERE id = 1");
    assert_eq!(attempts.lines().nth(1), Some("2"), "{attempts}");
}

#[test]
fn a_time_limit_splits_a_run_over_allocations_without_changing_a_bit() {
    let _turn = turn();
    // Slurm checks time limits about every 30 s: with a one-minute limit and a 59 s warning
    // the worker is told to stop within 30 s of its start, so a run of some 50 s of stepping
    // on one thread (on this machine class; longer on a slower one) needs at least two
    // allocations. Pinned to one thread: on both cores it took 27 s and fit in one.
    let s = job(400_000, 1, "[launcher]\ntime_limit = \"1\"\ngrace = 59");
    let text = std::fs::read_to_string(s.job()).expect("job");
    std::fs::write(s.job(), text.replace("[run]\n", "[run]\nthreads = 1\n")).expect("job");
    let want = reference(&s);
    let db = s.db("limited");
    let out = finish(slurm_run(&s.job(), &db), Duration::from_secs(600));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("time limit: continuing in allocation 2"),
        "{err}"
    );
    assert_same_as_reference(&db, &want);
    let outputs = std::fs::read_dir(polydem::checkpoint::run_dir(&db, 1))
        .expect("run folder")
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("slurm-"))
        .filter(|e| e.file_name().to_string_lossy().ends_with(".out"))
        .count();
    assert!(outputs >= 2, "{outputs} allocation(s)");
    assert_no_bundles_left(&db);
}

#[test]
fn jobs_outlive_a_killed_submitter_and_the_same_command_attaches_to_them() {
    let _turn = turn();
    let s = job(40000, 1, "");
    let want = reference(&s);
    let db = s.db("attached");
    let mut child = spawn_logged(slurm_run(&s.job(), &db));
    let slurm_job = running_job(&db, &mut child);
    // The login session ends: the submitting polydem dies without a word to its jobs.
    signal(child.id(), nix::sys::signal::Signal::SIGKILL);
    let _ = child.wait();
    std::thread::sleep(Duration::from_secs(1));
    let mut squeue = with_slurm(Command::new("squeue"));
    squeue.args(["--noheader", "--format=%i %T", "--jobs", &slurm_job]);
    let listed = String::from_utf8_lossy(&ok(squeue).stdout).into_owned();
    assert!(listed.contains(&format!("{slurm_job} RUNNING")), "{listed}");
    // Running the same command again attaches to the job instead of submitting another, and
    // collects what it committed meanwhile.
    let out = finish(slurm_run(&s.job(), &db), Duration::from_secs(240));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains(&format!("attached to its Slurm job {slurm_job}")),
        "{err}"
    );
    assert!(!err.contains("submitted as Slurm job"), "{err}");
    assert_same_as_reference(&db, &want);
    assert_no_bundles_left(&db);
}
