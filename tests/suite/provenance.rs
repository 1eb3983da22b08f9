//! Build provenance through the real binary: every attempt records the build and machine that
//! ran it; a worker of another build than its scheduler refuses to run and the scheduler starts
//! no more; a checkpoint of another build is resumed only with `--allow-build-change`, which
//! the attempt records.

use crate::common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn sha256(path: &Path) -> String {
    let out = Command::new("sha256sum")
        .arg(path)
        .output()
        .expect("sha256sum");
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .next()
        .expect("a hash")
        .to_owned()
}

/// A copy of the binary at `dir/name`, with `extra` bytes appended: another build as far as
/// its hash goes (an ELF file runs the same with bytes after its end).
fn copy_of_binary(dir: &Path, name: &str, extra: &[u8]) -> PathBuf {
    let path = dir.join(name);
    let mut bytes = std::fs::read(env!("CARGO_BIN_EXE_polydem")).expect("read binary");
    bytes.extend_from_slice(extra);
    std::fs::write(&path, bytes).expect("write copy");
    let mut perms = std::fs::metadata(&path).expect("meta").permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perms, 0o755);
    std::fs::set_permissions(&path, perms).expect("chmod");
    path
}

fn run_with(binary: &Path, s: &Scratch, db: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(binary);
    c.env("RUST_LOG", "info")
        .env_remove("POLYDEM_DB")
        .args(["run", "--workers", "1", "--db"])
        .arg(db)
        .arg(s.job())
        .args(extra);
    c
}

/// `attempts` rows as `run_id,attempt,start_step,version,git_commit,exe_sha256,isa,threads,host,resumed_other_build`.
fn attempts(db: &Path) -> Vec<Vec<String>> {
    query(
        db,
        "SELECT run_id, attempt, start_step, version, coalesce(git_commit, '-'), exe_sha256, isa, \
         threads, host, coalesce(resumed_other_build, '-') FROM attempts ORDER BY run_id, attempt",
    )
    .lines()
    .skip(1)
    .map(|l| l.split(',').map(str::to_owned).collect())
    .collect()
}

#[test]
fn every_attempt_records_its_build_and_a_checkpoint_of_another_build_needs_leave() {
    let s = Scratch::new(12_000);
    let reference = reference(&s);
    let db = s.db("p");
    let this = sha256(Path::new(env!("CARGO_BIN_EXE_polydem")));
    interrupted_job(&s, &db);
    let first = attempts(&db);
    assert_eq!(first.len(), 2, "{first:?}");
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").expect("hostname");
    let commit = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned());
    for a in &first {
        assert_eq!((a[1].as_str(), a[2].as_str()), ("1", "0"), "{a:?}");
        assert_eq!(a[3], env!("CARGO_PKG_VERSION"));
        if let Some(commit) = &commit {
            assert_eq!(&a[4], commit, "the commit built from");
        }
        assert_eq!(a[5], this, "the executable's hash");
        assert!(a[6] == "avx2" || a[6] == "baseline", "{a:?}");
        assert_eq!(a[7], "1");
        assert_eq!(a[8], host.trim());
        assert_eq!(a[9], "-");
    }
    assert_eq!(
        count(
            &db,
            &format!("SELECT count(*) FROM checkpoints WHERE build IS NOT '{this}'")
        ),
        0,
        "every checkpoint names the build that wrote it"
    );

    // Another build refuses the checkpoints and changes nothing.
    let other = copy_of_binary(s.dir.path(), "polydem-other", b"other build");
    let other_hash = sha256(&other);
    let rows = samples(&db);
    let out = run_with(&other, &s, &db, &[]).output().expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("--allow-build-change") && err.contains(&this[..12]),
        "{err}"
    );
    assert_eq!(samples(&db), rows, "the refusal changed rows");
    assert_eq!(attempts(&db), first, "a refused attempt was recorded");
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM runs WHERE attempts <> 1 AND status <> 'done'"
        ),
        0,
        "a refused attempt was counted: {}",
        query(&db, "SELECT id, status, attempts FROM runs")
    );

    // With leave, it continues them, to the same result, and says so in the attempt.
    let out = run_with(&other, &s, &db, &["--allow-build-change"])
        .output()
        .expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_same_as_reference(&db, &reference);
    let all = attempts(&db);
    let resumed: Vec<&Vec<String>> = all.iter().filter(|a| a[1] == "2").collect();
    assert!(!resumed.is_empty(), "{all:?}");
    for a in resumed {
        assert_eq!(a[5], other_hash);
        assert_eq!(a[9], this, "the build whose checkpoint it continued");
        assert_ne!(a[2], "0", "it started from a checkpoint");
    }

    // `status --run` and `export` show them.
    let mut c = polydem();
    c.args(["status", "--run", "1", "--db"]).arg(&db);
    let text = String::from_utf8(ok(c).stdout).expect("utf8");
    assert!(text.contains("attempts of run 1:"), "{text}");
    assert!(
        text.contains(&format!("executable sha256 {}", &this[..12])),
        "{text}"
    );
    let mut c = polydem();
    c.args(["export", "1", "--db"]).arg(&db);
    let csv = String::from_utf8(ok(c).stdout).expect("utf8");
    assert!(csv.contains("# attempt.1 = "), "{csv}");
    let mut c = polydem();
    c.args(["export", "1", "--format", "json", "--db"]).arg(&db);
    let json: serde_json::Value = serde_json::from_slice(&ok(c).stdout).expect("json");
    assert_eq!(json["attempts"][0]["build"]["exe_sha256"], this.as_str());
}

#[test]
fn a_binary_replaced_while_the_scheduler_runs_is_refused_and_nothing_more_starts() {
    let s = Scratch::new(12_000);
    let reference = reference(&s);
    let db = s.db("swap");
    let bin = s.dir.path().join("bin");
    std::fs::create_dir_all(&bin).expect("mkdir");
    let first = copy_of_binary(&bin, "polydem", b"");
    let mut child = run_with(&first, &s, &db, &[])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    assert!(wait_for_progress(&db, &mut child, Duration::from_secs(60)));
    // A rebuild: a new file under the same name while the first run is running.
    let staged = copy_of_binary(s.dir.path(), "polydem-new", b"rebuilt");
    std::fs::rename(&staged, &first).expect("replace");
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("the binary was replaced") && err.contains("no further run was started"),
        "{err}"
    );
    let st = statuses(&db);
    assert_eq!(st[0].1, "done", "{st:?}");
    assert_eq!(st[1].1, "interrupted", "{st:?}");
    assert_eq!(
        query(&db, "SELECT attempts FROM runs WHERE id = 2"),
        "attempts\n0\n",
        "the refused attempt was counted"
    );
    // The new build, started anew, runs what is left.
    let out = run_with(&first, &s, &db, &[]).output().expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_same_as_reference(&db, &reference);
}

/// Each attempt records where its wall time went: the shares add up to the whole, every step
/// is counted, one in 64 is timed part by part, and `status --run` and `export` show it.
#[test]
fn every_attempt_accounts_for_its_wall_time() {
    let s = Scratch::new(4_000);
    let db = s.db("time");
    ok(s.run(&db));
    let rows = query(
        &db,
        "SELECT run_id, start_step, time_use FROM attempts ORDER BY run_id",
    );
    let mut seen = 0;
    for line in rows.lines().skip(1) {
        let json = &line[line.find('{').expect("a time report")..line.rfind('}').expect("}") + 1]
            .replace("\"\"", "\"");
        let t: polydem::time_use::TimeReport = serde_json::from_str(json).expect("JSON");
        assert_eq!(t.steps, 4_000, "{t:?}");
        // Steps 0, 64, …, 3968 are timed.
        assert_eq!(t.profiled_steps, 63, "{t:?}");
        let parts = [
            t.contacts,
            t.neighbors,
            t.integration,
            t.boundaries,
            t.protocol,
            t.observers,
            t.loop_overhead,
            t.sampling,
            t.health,
            t.checkpoint_files,
            t.commits,
        ];
        assert!(parts.iter().all(|&x| (0.0..=1.0).contains(&x)), "{t:?}");
        let sum: f64 = parts.iter().sum();
        assert!((sum - 1.0).abs() < 1e-9, "shares add to {sum}: {t:?}");
        assert!(t.contacts > t.boundaries && t.engine() > 0.5, "{t:?}");
        assert!(
            t.sampling > 0.0 && t.checkpoint_files > 0.0 && t.commits > 0.0,
            "{t:?}"
        );
        assert_eq!(t.loop_overhead, 0.0);
        seen += 1;
    }
    assert_eq!(seen, 2, "{rows}");
    let mut c = polydem();
    c.args(["status", "--db"]).arg(&db).args(["--run", "1"]);
    let out = String::from_utf8_lossy(&ok(c).stdout).to_string();
    assert!(
        out.contains("time: ") && out.contains("over 4000 steps: engine"),
        "{out}"
    );
}
