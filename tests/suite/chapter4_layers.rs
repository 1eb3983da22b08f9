//! `polydem report chapter4` reads each shear cell's last state from its run folder and gives
//! θ_I layer by layer (thesis Sec. 4.3.3): the grains next to the driven layers keep those
//! layers' orientation, so the cell's θ_I is not the shear zone's. The layers must hold every
//! free grain, agree with θ_I computed here from the checkpoint by the test's own binning, and a
//! damaged state must stop the report with the run and step named, while a missing one only
//! leaves the layers out.

use crate::common;
use crate::common::{ok, polydem, run_job, write_job};
use polydem_engine::measure::{particle_inertia, Tensor2};
use serde_json::Value;
use std::path::Path;

const JOB: &str = r#"
[job]
description = "a small shear cell of stretched grains"

[scene]
kind = "shear_cell"
shear_rate = 2.0

[scene.prepare]
nx = 12
ny = 6
pressure = 16.0e3
protocol = "dense"
lambda = 2.3
axis = "V"
seed = 1

[material]
kn = 1.6e6
kt_over_kn = 0.33
mu = 0.5
eps_n = 0.8
eps_t = 0.88
density = 1000.0
thickness = 0.01
background_damping = 12.0

[numerics]
dt_over_tc = 0.02

[run]
strain = 0.3
sample_every = 4000
checkpoint_minutes = 10.0
"#;

fn report(db: &Path, out: &Path) -> std::process::Output {
    let mut c = polydem();
    c.args(["report", "chapter4", "--db"])
        .arg(db)
        .arg("--out")
        .arg(out)
        .arg("--json");
    c.output().expect("polydem report")
}

fn summary(out: &std::process::Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout.clone()).expect("utf8");
    let (_, json) = stdout.split_once('\n').expect("the page's path, then JSON");
    serde_json::from_str(json).expect("JSON summary")
}

/// θ_I (degrees on [0°, 180°)) of a summed inertia tensor: its axis of least moment.
fn long_axis(t: &Tensor2) -> f64 {
    let angle = 0.5 * (2.0 * t.xy).atan2(t.xx - t.yy).to_degrees();
    // The major principal direction of I is across the long axis.
    (angle + 90.0).rem_euclid(180.0)
}

#[test]
fn the_cells_last_state_gives_its_orientation_layer_by_layer() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("cell.db");
    ok(run_job(&write_job(dir.path(), "cell", JOB), &db));
    let s = summary(&report(&db, &dir.path().join("page")));
    let cell = &s["shear"][0];
    let layers = &cell["layers"];
    let profile = layers["profile"].as_array().expect("a profile");
    assert_eq!(profile.len(), 6, "{layers}");
    let step = layers["step"].as_u64().unwrap();

    // The same from the checkpoint, binned here by the free grains' centroid heights.
    let folder = dir.path().join("cell.runs/run-1");
    let file = std::fs::read_dir(&folder)
        .expect("run folder")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "bin"))
        .max()
        .expect("a checkpoint");
    let world = polydem::checkpoint::read(&file).expect("checkpoint").world;
    assert_eq!(world.step_count(), step, "{}", file.display());
    let b = world.bodies();
    let free: Vec<usize> = (0..b.len()).filter(|&k| !b.is_driven(k)).collect();
    assert!(free.len() < b.len(), "the cell has driven grains");
    let ys: Vec<f64> = free.iter().map(|&k| b.position(k).y).collect();
    let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut sums = vec![(Tensor2::default(), 0usize); 6];
    for (&k, &y) in free.iter().zip(&ys) {
        let layer = (((y - lo) / (hi - lo) * 6.0) as usize).min(5);
        sums[layer].0 += particle_inertia(&world, k);
        sums[layer].1 += 1;
    }
    let mut counted = 0;
    for (k, (tensor, n)) in sums.iter().enumerate() {
        let reported = &profile[k];
        assert_eq!(reported[1].as_u64().unwrap() as usize, *n, "layer {k}");
        counted += n;
        if *n > 0 {
            let theta = reported[0].as_f64().expect("θ_I of a full layer");
            let diff = (theta - long_axis(tensor)).rem_euclid(180.0);
            assert!(
                diff.min(180.0 - diff) < 1e-6,
                "layer {k}: {theta} against {}",
                long_axis(tensor)
            );
        }
    }
    assert_eq!(counted, free.len(), "every free grain in one layer");
    let page = std::fs::read_to_string(dir.path().join("page/chapter4.md")).expect("page");
    assert!(
        page.contains("θ_I of the free grains layer by layer"),
        "{page}"
    );

    // A damaged last state stops the report with the run and step named.
    let rows = common::query(
        &db,
        "SELECT path FROM checkpoints WHERE run_id = 1 ORDER BY step DESC LIMIT 1",
    );
    let last = folder.join(rows.lines().last().expect("a checkpoint row").trim());
    let good = std::fs::read(&last).expect("read");
    let mut bad = good.clone();
    let middle = bad.len() / 2;
    bad[middle] ^= 0x40;
    std::fs::write(&last, &bad).expect("write");
    let out = report(&db, &dir.path().join("page2"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a damaged state was read");
    assert!(
        err.contains("run 1") && err.contains(&format!("step {step}")),
        "{err}"
    );

    // Without the file the page is written, without the layers.
    std::fs::remove_file(&last).expect("remove");
    let s = summary(&report(&db, &dir.path().join("page3")));
    assert!(s["shear"][0]["layers"].is_null(), "{}", s["shear"][0]);
}
