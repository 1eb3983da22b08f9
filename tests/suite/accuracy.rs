//! `polydem accuracy`: a tiny slow-shear cell at a ladder of Δt for each integrator × model;
//! the report's errors, the chosen setting, what is recorded, and bad options.

use crate::common;
use crate::common::{ok, output, polydem, query};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const JOB: &str = r#"
[job]
description = "accuracy test: 8x8 slow shear"

[scene]
kind = "slow_shear"
nx = 8
ny = 8
cell = 0.01
disorder = 1.0
seed = 3
shear_rate = 5.0e-4

[material]
kn = 400.0
kt_over_kn = 0.3333333333333333
mu = 0.5
eps_n = 0.9875
nu_t_over_nu_n = 0.3333333333333333
density = 3.0e6
thickness = 0.01

[numerics]
dt = 0.005

[run]
steps = 200
sample_every = 50
checkpoint_every = 100

[sweep]
material.mu = [0.5, 5.0]
"#;

const LADDER: [f64; 4] = [0.1, 0.05, 0.02, 0.01];
const OBSERVABLES: usize = 7;

struct Scene {
    dir: tempfile::TempDir,
}

impl Scene {
    fn new() -> Self {
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::write(dir.path().join("tiny.toml"), JOB).expect("job");
        Self { dir }
    }

    fn job(&self) -> PathBuf {
        self.dir.path().join("tiny.toml")
    }

    fn db(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn accuracy(&self, db: &Path, extra: &[&str]) -> std::process::Command {
        let mut c = polydem();
        c.arg("accuracy")
            .arg(self.job())
            .arg("--db")
            .arg(db)
            .args(["--select", "mu=5.0", "--horizon-tc", "10", "--dt-over-tc"])
            .arg(
                LADDER
                    .iter()
                    .map(|f| f.to_string())
                    .collect::<Vec<_>>()
                    .join(","),
            )
            .args(extra);
        c
    }
}

/// (integrator, model, dt_over_tc) → observable → (error, error_self, wall_seconds).
type Rows = BTreeMap<(String, String, String), BTreeMap<String, (Option<f64>, Option<f64>, f64)>>;

fn rows(db: &Path, report: i64) -> Rows {
    let csv = query(
        db,
        &format!(
            "SELECT integrator, model, dt_over_tc, observable, error, error_self, wall_seconds \
             FROM accuracy_rows WHERE report_id = {report} ORDER BY integrator, model, dt_over_tc DESC, observable"
        ),
    );
    let mut out = Rows::new();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').map(|x| x.trim_matches('"')).collect();
        let num = |s: &str| s.parse::<f64>().ok();
        out.entry((f[0].into(), f[1].into(), f[2].into()))
            .or_default()
            .insert(
                f[3].into(),
                (num(f[4]), num(f[5]), num(f[6]).expect("wall seconds")),
            );
    }
    out
}

#[test]
fn the_ladder_converges_the_choice_is_the_fastest_within_tol_and_reruns_agree() {
    let s = Scene::new();
    let db = s.db("acc.db");
    // A job already run in the database: its rows must not change.
    let mut run = polydem();
    run.arg("run")
        .arg(s.job())
        .arg("--db")
        .arg(&db)
        .args(["--workers", "1"]);
    ok(run);
    let samples = query(&db, "SELECT * FROM samples ORDER BY run_id, step");
    let runs = query(&db, "SELECT id, status, step, params FROM runs ORDER BY id");

    let csv = s.dir.path().join("acc.csv");
    let out = ok(s.accuracy(&db, &["--csv", csv.to_str().expect("path")]));
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(text.contains("fastest within tol"), "{text}");
    // Gear at 0.1 t_c is above its step limit in this λ = 1 cell (0.075 t_c* ≈ 0.065 t_c):
    // shown with its Δt/t_c*, marked, and never chosen; Verlet's 0.1 t_c is within its own.
    let marked: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with('!') && l.contains('+'))
        .collect();
    assert!(
        marked.len() == 2
            && marked
                .iter()
                .all(|l| l.contains("gear5") && l.contains(" 0.1000 ")),
        "{text}"
    );
    assert!(
        text.contains("dt/tc*") && text.contains("which polydem run refuses"),
        "{text}"
    );
    ok(s.accuracy(&db, &[]));

    assert_eq!(
        query(&db, "SELECT * FROM samples ORDER BY run_id, step"),
        samples
    );
    assert_eq!(
        query(&db, "SELECT id, status, step, params FROM runs ORDER BY id"),
        runs
    );

    let settings = 2 * 2 * LADDER.len();
    assert_eq!(
        common::count(
            &db,
            "SELECT count(*) FROM accuracy_rows WHERE report_id = 1"
        ),
        (settings * OBSERVABLES) as i64
    );
    assert_eq!(
        common::count(&db, "SELECT run_index FROM accuracy_reports WHERE id = 1"),
        2,
        "--select mu=5.0 is the second run of the sweep"
    );
    assert_eq!(
        std::fs::read_to_string(&csv).expect("csv").lines().count(),
        1 + settings * OBSERVABLES
    );

    let first = rows(&db, 1);
    let second = rows(&db, 2);
    assert_eq!(first.len(), settings);
    let errors = |r: &Rows| -> Vec<(Option<f64>, Option<f64>)> {
        r.values()
            .flat_map(|o| o.values().map(|(e, s, _)| (*e, *s)))
            .collect()
    };
    assert_eq!(
        errors(&first),
        errors(&second),
        "the measurement is deterministic"
    );

    let smallest = LADDER[LADDER.len() - 1].to_string();
    for ((integrator, model, f), obs) in &first {
        if *f == smallest {
            for (name, (e, own, _)) in obs {
                assert_eq!(
                    *own,
                    Some(0.0),
                    "{integrator}+{model} {name}: own reference"
                );
                if integrator == "gear5" && model == "geometric" {
                    assert_eq!(*e, Some(0.0), "global reference {name}");
                }
            }
        }
    }
    // Convergent observables: the errors of the geometric spring shrink with Δt.
    for integrator in ["gear5", "velocity_verlet"] {
        for observable in ["trajectory", "mean_stress"] {
            let ladder: Vec<f64> = LADDER
                .iter()
                .map(|f| {
                    first[&(integrator.into(), "geometric".into(), f.to_string())][observable]
                        .1
                        .expect("finite")
                })
                .collect();
            assert!(
                ladder.windows(2).all(|w| w[1] < w[0]),
                "{integrator}+geometric {observable}: {ladder:?}"
            );
        }
    }

    let chosen = query(
        &db,
        "SELECT chosen_integrator, chosen_model, chosen_dt_over_tc, tol FROM accuracy_reports WHERE id = 1",
    );
    let line = chosen.lines().nth(1).expect("report row");
    let f: Vec<&str> = line.split(',').map(|x| x.trim_matches('"')).collect();
    let tol: f64 = f[3].parse().expect("tol");
    let key = (f[0].to_string(), f[1].to_string(), f[2].to_string());
    let max_error = |obs: &BTreeMap<String, (Option<f64>, Option<f64>, f64)>| {
        obs.values()
            .map(|(e, _, _)| e.unwrap_or(f64::INFINITY))
            .fold(0.0, f64::max)
    };
    let wall = |obs: &BTreeMap<String, (Option<f64>, Option<f64>, f64)>| {
        obs.values().next().map_or(f64::INFINITY, |v| v.2)
    };
    let picked = first.get(&key).expect("the chosen setting is a row");
    assert!(max_error(picked) <= tol, "{key:?} meets the tolerance");
    let reference = ("gear5".to_string(), "geometric".to_string(), smallest);
    let above = |k: &(String, String, String)| k.0 == "gear5" && k.2 == "0.1";
    assert!(!above(&key), "a setting above the step limit was chosen");
    for (k, obs) in &first {
        if *k != reference && !above(k) && max_error(obs) <= tol {
            assert!(
                wall(picked) <= wall(obs),
                "{key:?} is not faster than {k:?}"
            );
        }
    }
}

#[test]
fn the_step_check_column_is_one_where_the_step_has_converged() {
    // Gear on the tiny cell over 500 t_c: measured 1.0084 at 0.12 t_c, 1.0028 at 0.1 t_c and
    // 1.0000 from 0.05 t_c down; each setting's Δt check is recorded as an observable row.
    let s = Scene::new();
    let db = s.db("check.db");
    let mut c = polydem();
    c.arg("accuracy")
        .arg(s.job())
        .arg("--db")
        .arg(&db)
        .args([
            "--select",
            "mu=5.0",
            "--horizon-tc",
            "500",
            "--samples",
            "5",
        ])
        .args(["--dt-over-tc", "0.12,0.05,0.02,0.01"])
        .args(["--integrator", "gear5", "--model", "geometric"])
        .args(["--step-check", "200"]);
    let out = ok(c);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(text.contains("dt_check"), "{text}");
    let csv = query(
        &db,
        "SELECT dt_over_tc, value FROM accuracy_rows WHERE observable = 'dt_check' \
         ORDER BY dt_over_tc DESC",
    );
    let ratios: Vec<(f64, f64)> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
            (f[0], f[1])
        })
        .collect();
    assert_eq!(ratios.len(), 4, "{csv}");
    let departure = |r: f64| r.ln().abs();
    for &(f, r) in &ratios[1..] {
        assert!(departure(r) < 1e-3, "Δt = {f} t_c: ratio {r}");
    }
    let (f, r) = ratios[0];
    assert!(
        departure(r) > 10.0 * departure(ratios[2].1).max(1e-5),
        "Δt = {f} t_c departs more than the converged steps: {ratios:?}"
    );
}

#[test]
fn bad_options_are_named_and_nothing_is_written() {
    let s = Scene::new();
    let cases: [(&[&str], &[&str]); 5] = [
        (
            &["--dt-over-tc=0.1,-0.05"],
            &["--dt-over-tc", "-0.05", "(0, 0.2]"],
        ),
        (
            &["--observable", "nonsense"],
            &["--observable nonsense", "unknown observable", "mean_stress"],
        ),
        (
            &["--observable", "sigma_1"],
            &["sigma_1", "does not sample"],
        ),
        (
            &["--select", "lambda=2"],
            &["--select", "lambda is not swept"],
        ),
        (&["--step-check", "0"], &["--step-check", "at least 1"]),
    ];
    for (k, (args, wanted)) in cases.iter().enumerate() {
        let db = s.db(&format!("bad{k}.db"));
        let mut c = polydem();
        c.arg("accuracy")
            .arg(s.job())
            .arg("--db")
            .arg(&db)
            .args(*args);
        let out = output(c);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} was accepted");
        for w in *wanted {
            assert!(err.contains(w), "{args:?}: {w:?} not in {err}");
        }
        assert!(!db.exists(), "{args:?}: the database was created");
    }
}
