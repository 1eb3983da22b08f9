//! `polydem bench --json`, run as the real binary: the output is JSON that a machine can read,
//! one row per selected scene with the numbers as numbers. Speed itself is never asserted here.

use serde_json::Value;
use std::process::Command;

/// `polydem bench` with `args` and `--json`, which must succeed: its report.
fn bench_json(args: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_polydem"))
        .arg("bench")
        .args(args)
        .arg("--json")
        .env_remove("RUST_LOG")
        .output()
        .expect("cannot start the polydem binary");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "bench failed: {stderr}");
    serde_json::from_slice(&out.stdout).expect("stdout is not JSON")
}

#[test]
fn bench_json_has_one_row_per_selected_scene() {
    let report = bench_json(&["--only", "discs-4096", "--steps", "20"]);
    assert_eq!(report["version"], env!("CARGO_PKG_VERSION"));
    assert!(report["cores"].as_u64().is_some_and(|c| c >= 1));
    assert!(report["date"].as_str().is_some_and(|d| d.ends_with('Z')));
    assert_eq!(report["steps"], 20);
    let rows = report["scenes"].as_array().expect("scenes is an array");
    assert_eq!(rows.len(), 1, "one disc scene is selected: {rows:?}");
    let row = &rows[0];
    assert!(row["scene"].as_str().is_some_and(|s| s.contains("discs")));
    assert_eq!(row["n"], 4096);
    let speed = row["particle_steps_per_s"].as_f64().expect("a number");
    assert!(speed > 0.0 && speed.is_finite(), "particle-steps/s {speed}");
    for key in ["pairs_per_particle", "contacts_per_particle", "check_steps"] {
        assert!(
            row[key].as_f64().is_some_and(f64::is_finite),
            "{key}: {}",
            row[key]
        );
    }
}

#[test]
fn bench_threads_list_gives_a_row_per_count_with_the_speedup() {
    let out = Command::new(env!("CARGO_BIN_EXE_polydem"))
        .args([
            "bench",
            "--only",
            "discs-4096",
            "--steps",
            "20",
            "--json",
            "--threads",
            "1,2",
        ])
        .env_remove("RUST_LOG")
        .output()
        .expect("cannot start the polydem binary");
    assert!(
        out.status.success(),
        "bench failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_slice(&out.stdout).expect("stdout is not JSON");
    let rows = report["scenes"].as_array().expect("scenes is an array");
    assert_eq!(rows.len(), 2, "one row per thread count: {rows:?}");
    assert_eq!(rows[0]["threads"], 1);
    assert_eq!(rows[1]["threads"], 2);
    assert_eq!(rows[0]["speedup"].as_f64(), Some(1.0));
    assert!(rows[1]["speedup"]
        .as_f64()
        .is_some_and(|s| s > 0.0 && s.is_finite()));
    assert_eq!(rows[0]["scene"], rows[1]["scene"]);
}

/// `--isa` names the instruction sets of the rows, one row per set; an unknown name is refused
/// with the names that exist, and a set the CPU lacks with the one to use instead.
#[test]
fn bench_isa_list_gives_a_row_per_set_and_refuses_unknown_names() {
    let run = |isa: &str| {
        Command::new(env!("CARGO_BIN_EXE_polydem"))
            .args(["bench", "--only", "discs-4096", "--steps", "10", "--json"])
            .args(["--isa", isa])
            .env_remove("RUST_LOG")
            .output()
            .expect("cannot start the polydem binary")
    };
    let avx2 = polydem_engine::isa::InstructionSet::Avx2.is_available();
    let out = run("baseline,avx2");
    let stderr = String::from_utf8_lossy(&out.stderr);
    if avx2 {
        assert!(out.status.success(), "bench failed: {stderr}");
        let report: Value = serde_json::from_slice(&out.stdout).expect("stdout is not JSON");
        let rows = report["scenes"].as_array().expect("scenes is an array");
        assert_eq!(rows.len(), 2, "one row per set: {rows:?}");
        assert_eq!(rows[0]["isa"], "baseline");
        assert_eq!(rows[1]["isa"], "avx2");
        assert_eq!(rows[0]["speedup"].as_f64(), Some(1.0));
    } else {
        assert!(!out.status.success());
        assert!(stderr.contains("does not run avx2"), "{stderr}");
    }
    let out = run("sse9");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("sse9") && stderr.contains("baseline or avx2"),
        "{stderr}"
    );
}

/// A scaling scene named exactly is run alone (not the larger sizes its name is a prefix of),
/// and reports its memory per particle and its checkpoint: size, write time and the time to
/// read it back, which also proves the file decodes to the state that was written.
#[test]
fn bench_scale_scene_reports_memory_and_its_checkpoint_read_back() {
    let report = bench_json(&["--only", "scale-polygons-1000", "--steps", "10"]);
    let rows = report["scenes"].as_array().expect("scenes is an array");
    assert_eq!(rows.len(), 1, "only the 10³ scene: {rows:?}");
    let row = &rows[0];
    assert_eq!(row["scene"], "scale-polygons-1000");
    let per_particle = row["bytes_per_particle"].as_f64().expect("a number");
    // Gear's six derivatives of (x, y, θ) alone are 144 B per particle.
    assert!(per_particle > 144.0, "{per_particle} B per particle");
    let bytes = row["checkpoint_bytes"].as_f64().expect("a number");
    assert!(bytes > 144.0 * 1000.0, "checkpoint of {bytes} B");
    for key in ["checkpoint_write_s", "checkpoint_read_s"] {
        assert!(
            row[key].as_f64().is_some_and(|s| s > 0.0 && s.is_finite()),
            "{key}: {}",
            row[key]
        );
    }
}
