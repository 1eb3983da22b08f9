//! Helpers of the runner's integration tests: the real binary on the smoke job in a scratch
//! folder, queries through `polydem query`, reference runs and their comparison.
#![allow(dead_code)] // each test file uses its own subset

pub mod records;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

pub fn polydem() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_polydem"));
    c.env("RUST_LOG", "info")
        .env_remove("POLYDEM_DB")
        .env_remove("POLYDEM_FAULT_PANIC_AT_STEP")
        .env_remove("POLYDEM_BUILD")
        .env_remove("POLYDEM_ALLOW_BUILD_CHANGE");
    c
}

/// A scratch folder holding `jobs/<name>.toml` (the smoke sweep with `steps` steps).
pub struct Scratch {
    pub dir: tempfile::TempDir,
}

impl Scratch {
    pub fn new(steps: u64) -> Self {
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::create_dir_all(dir.path().join("jobs")).expect("mkdir");
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/jobs/smoke-sweep.toml"
        ))
        .expect("smoke job")
        .replace("steps = 6000", &format!("steps = {steps}"));
        std::fs::write(dir.path().join("jobs/smoke.toml"), text).expect("write job");
        Self { dir }
    }

    pub fn job(&self) -> PathBuf {
        self.dir.path().join("jobs/smoke.toml")
    }

    pub fn db(&self, name: &str) -> PathBuf {
        self.dir.path().join(format!("{name}.db"))
    }

    pub fn run(&self, db: &Path) -> Command {
        let mut c = polydem();
        c.arg("run")
            .arg(self.job())
            .arg("--db")
            .arg(db)
            .arg("--workers")
            .arg("2");
        c
    }
}

/// Start `c` in the background, its output discarded.
pub fn background(mut c: Command) -> Child {
    c.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn")
}

/// The single integer a counting query returns (0 when there is none).
pub fn count(db: &Path, sql: &str) -> i64 {
    query(db, sql)
        .lines()
        .nth(1)
        .and_then(|l| l.trim().parse().ok())
        .unwrap_or(0)
}

pub fn output(mut c: Command) -> Output {
    c.stdin(Stdio::null()).output().expect("run polydem")
}

pub fn ok(c: Command) -> Output {
    let out = output(c);
    assert!(
        out.status.success(),
        "polydem failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `polydem query --db DB --format csv SQL`, not yet run.
pub fn query_command(db: &Path, sql: &str) -> Command {
    let mut c = polydem();
    c.arg("query")
        .arg("--db")
        .arg(db)
        .arg("--format")
        .arg("csv")
        .arg(sql);
    c
}

pub fn query(db: &Path, sql: &str) -> String {
    String::from_utf8(ok(query_command(db, sql)).stdout).expect("utf8")
}

pub fn samples(db: &Path) -> String {
    query(db, "SELECT * FROM samples ORDER BY run_id, step")
}

/// State hash of each run's final checkpoint, by run id.
pub fn final_states(db: &Path) -> Vec<(i64, u64, u64)> {
    let csv = query(
        db,
        "SELECT c.run_id, c.step, c.path FROM checkpoints c JOIN runs r ON r.id = c.run_id \
         WHERE c.step = r.total_steps ORDER BY c.run_id",
    );
    csv.lines()
        .skip(1)
        .map(|l| {
            let mut f = l.splitn(3, ',');
            let id: i64 = f.next().and_then(|x| x.parse().ok()).expect("run id");
            let step: u64 = f.next().and_then(|x| x.parse().ok()).expect("step");
            let path = polydem::checkpoint::run_dir(db, id)
                .join(f.next().expect("path").trim_matches('"'));
            let w = polydem::checkpoint::read(&path)
                .expect("final checkpoint reads")
                .world;
            (
                id,
                step,
                polydem_engine::snapshot::state_hash(&w).expect("hash"),
            )
        })
        .collect()
}

/// The checkpoint file of an `id,name` row of `checkpoints`.
pub fn checkpoint_path(db: &Path, line: &str) -> PathBuf {
    let (id, name) = line.split_once(',').expect("row");
    polydem::checkpoint::run_dir(db, id.parse().expect("run id")).join(name.trim_matches('"'))
}

pub fn statuses(db: &Path) -> Vec<(i64, String, u64)> {
    let csv = query(db, "SELECT id, status, step FROM runs ORDER BY id");
    csv.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].parse().expect("id"),
                f[1].to_string(),
                f[2].parse().expect("step"),
            )
        })
        .collect()
}

/// An uninterrupted reference run of the scratch job.
pub fn reference(s: &Scratch) -> (String, Vec<(i64, u64, u64)>) {
    let db = s.db("reference");
    ok(s.run(&db));
    let st = statuses(&db);
    assert!(st.iter().all(|(_, status, _)| status == "done"), "{st:?}");
    (samples(&db), final_states(&db))
}

pub fn assert_same_as_reference(db: &Path, reference: &(String, Vec<(i64, u64, u64)>)) {
    let st = statuses(db);
    assert!(
        st.iter().all(|(_, status, _)| status == "done"),
        "not all done: {st:?}"
    );
    let got = samples(db);
    assert_eq!(
        got.lines().count(),
        reference.0.lines().count(),
        "different number of sample rows"
    );
    assert!(
        got == reference.0,
        "samples differ from the uninterrupted run"
    );
    assert_eq!(
        final_states(db),
        reference.1,
        "final states differ from the uninterrupted run"
    );
}

/// Wait until some run of `db` has made progress (or `limit` passes).
pub fn wait_for_progress(db: &Path, child: &mut Child, limit: Duration) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if child.try_wait().ok().flatten().is_some() {
            return false;
        }
        if db.exists() {
            let mut c = query_command(
                db,
                "SELECT count(*) FROM runs WHERE status = 'running' AND step > 0",
            );
            if let Ok(out) = c.output() {
                let n: i64 = String::from_utf8_lossy(&out.stdout)
                    .lines()
                    .nth(1)
                    .and_then(|l| l.trim().parse().ok())
                    .unwrap_or(0);
                if n > 0 {
                    return true;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

pub fn signal(pid: u32, sig: nix::sys::signal::Signal) {
    let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid as i32), sig);
}

/// Worker processes of a scheduler (its children).
pub fn children(pid: u32) -> Vec<u32> {
    let path = format!("/proc/{pid}/task/{pid}/children");
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .split_whitespace()
        .filter_map(|p| p.parse().ok())
        .collect()
}

/// Stop a run gracefully after some progress, so that at least two checkpoints exist.
pub fn interrupted_job(s: &Scratch, db: &Path) {
    let mut child = background(s.run(db));
    assert!(wait_for_progress(db, &mut child, Duration::from_secs(60)));
    loop {
        let n: i64 = count(
            db,
            "SELECT min(n) FROM (SELECT count(*) AS n FROM checkpoints GROUP BY run_id)",
        );
        if n >= 2 || child.try_wait().ok().flatten().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(child.id(), nix::sys::signal::Signal::SIGTERM);
    let _ = child.wait();
}

pub fn rejected(s: &Scratch, name: &str, from: &str, to: &str, expect: &[&str]) {
    let text = std::fs::read_to_string(s.job())
        .expect("job")
        .replace(from, to);
    assert_ne!(
        text,
        std::fs::read_to_string(s.job()).expect("job"),
        "{name}: edit did not apply"
    );
    let path = s.dir.path().join(format!("jobs/{name}.toml"));
    std::fs::write(&path, text).expect("write");
    let db = s.db(name);
    let mut c = polydem();
    c.arg("run").arg(&path).arg("--db").arg(&db);
    let out = output(c);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{name}: accepted");
    for e in expect {
        assert!(
            err.contains(e),
            "{name}: error does not mention {e:?}:\n{err}"
        );
    }
    assert!(
        !db.exists(),
        "{name}: a database was created for a rejected job"
    );
}

/// Write `text` as `DIR/NAME.toml`.
pub fn write_job(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).expect("write job");
    path
}

/// `polydem run JOB --db DB --workers 2 --yes`, not yet run.
pub fn run_job(job: &Path, db: &Path) -> Command {
    let mut c = polydem();
    c.arg("run")
        .arg(job)
        .arg("--db")
        .arg(db)
        .arg("--workers")
        .arg("2")
        .arg("--yes");
    c
}

/// Run `run()` in the background `times` times, each killed (SIGKILL, the scheduler and its
/// workers) at a random moment `delay_ms` after it has made progress.
pub fn kill_repeatedly(
    run: impl Fn() -> Command,
    db: &Path,
    times: usize,
    delay_ms: std::ops::Range<u64>,
    seed: u64,
) {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..times {
        let mut child = background(run());
        if !wait_for_progress(db, &mut child, Duration::from_secs(60)) {
            let _ = child.wait();
            break;
        }
        std::thread::sleep(Duration::from_millis(rng.random_range(delay_ms.clone())));
        let workers = children(child.id());
        signal(child.id(), nix::sys::signal::Signal::SIGKILL);
        for w in workers {
            signal(w, nix::sys::signal::Signal::SIGKILL);
        }
        let _ = child.wait();
    }
}
