//! The Chapter 6 two-particle relaxation test through the runner: the envelope table, the runs
//! ending by themselves once relaxed, `polydem analyze relaxation` against the closed-form
//! limit, a crash and a retry that change nothing, and bad keys refused with their place.

use crate::common;
use crate::common::*;
use serde_json::Value;
use std::path::Path;

const JOB: &str = r#"
[job]
description = "relaxation, tiny"
max_attempts = 2

[scene]
kind = "relaxation"
radius = 0.005
decay = 9.0

[material]
kn = 1.0e5
kt_over_kn = 0.3333333333333333
mu = 500.0
eps_n = 0.9875
nu_t_over_nu_n = 0.3333333333333333
density = 1000.0
thickness = 0.01

[numerics]
dt_over_tc = 0.01

[run]
time_over_tc = 3000.0
sample_every_tc = 50.0
checkpoint_every = 20000

[sweep]
"numerics.dt_over_tc" = [0.03, 0.003]
"numerics.tangential" = ["cundall", "geometric"]
"#;

fn analyze(db: &Path, extra: &[&str]) -> Vec<Value> {
    let mut c = polydem();
    c.args(["analyze", "relaxation", "--db"])
        .arg(db)
        .args(["--format", "json"])
        .args(extra);
    serde_json::from_slice(&ok(c).stdout).expect("json")
}

fn run_row<'a>(fits: &'a [Value], tangential: &str, dt: f64) -> &'a Value {
    fits.iter()
        .find(|f| {
            f["run"].is_i64()
                && f["tangential"] == tangential
                && (f["dt_over_tc"].as_f64().unwrap_or(0.0) / dt - 1.0).abs() < 1e-9
        })
        .unwrap_or_else(|| panic!("no {tangential} run at {dt}: {fits:?}"))
}

fn output(db: &Path) -> String {
    [
        "SELECT * FROM samples ORDER BY run_id, step",
        "SELECT * FROM envelope ORDER BY run_id, step",
    ]
    .iter()
    .map(|sql| query(db, sql))
    .collect::<Vec<_>>()
    .join("\n")
}

#[test]
fn the_time_step_study_runs_fits_and_survives_a_crash() {
    let dir = tempfile::tempdir().expect("tempdir");
    let job = write_job(dir.path(), "relax", JOB);
    let db = dir.path().join("r.db");
    ok(run_job(&job, &db));
    let st = statuses(&db);
    assert!(st.iter().all(|(_, s, _)| s == "done"), "{st:?}");
    // Every run ended by itself once relaxed by 9 e-folds, long before 3000 t_c.
    assert_eq!(
        count(&db, "SELECT count(*) FROM runs WHERE step >= total_steps"),
        0
    );
    assert!(
        count(
            &db,
            "SELECT min(n) FROM (SELECT count(*) AS n FROM envelope GROUP BY run_id)"
        ) > 50
    );
    // Samples every 50 t_c whatever Δt: the same number of rows within one for each model.
    let rows = query(&db, "SELECT count(*) FROM samples s JOIN relaxation_runs v USING (run_id) WHERE v.tangential = 'geometric' GROUP BY run_id ORDER BY run_id");
    let n: Vec<i64> = rows
        .lines()
        .skip(1)
        .filter_map(|l| l.parse().ok())
        .collect();
    assert_eq!(n.len(), 2);
    assert!((n[0] - n[1]).abs() <= 1, "{n:?}");

    let fits = analyze(&db, &[]);
    // The chart of the same analysis: t_R against Δt per spring, one legend entry each.
    let chart = dir.path().join("relaxation.svg");
    analyze(&db, &["--plot", chart.to_str().expect("utf-8 path")]);
    let svg = std::fs::read_to_string(&chart).expect("the chart is written");
    let doc = roxmltree::Document::parse(&svg).expect("the chart is valid SVG");
    let legend: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .collect();
    for spring in ["cundall:", "geometric:"] {
        assert_eq!(
            legend.iter().filter(|t| t.starts_with(spring)).count(),
            1,
            "{spring} {legend:?}"
        );
    }
    // The geometric spring gives the Δt → 0 limit t_R = m/(m_r ν_t) at both steps; the Cundall
    // spring is ~100 Δt/t_c too fast (its increment adds a damping k_t Δt/2).
    for dt in [0.03, 0.003] {
        let g = run_row(&fits, "geometric", dt);
        let err = g["error_vs_limit"].as_f64().expect("error");
        assert!(err.abs() < 1e-4, "geometric at {dt}: {g}");
        let c = run_row(&fits, "cundall", dt);
        let err = c["error_vs_limit"].as_f64().expect("error");
        let expected = -97.0 * dt;
        assert!(
            err < 0.0 && (err.max(-0.9) / expected.max(-0.9) - 1.0).abs() < 0.35,
            "cundall at {dt}: {c}"
        );
    }
    // Per model: the geometric spring admits the largest step run, Cundall neither at 1 %.
    let model = |t: &str| {
        fits.iter()
            .find(|f| f["run"].is_null() && f["tangential"] == t)
            .unwrap_or_else(|| panic!("no {t} model row: {fits:?}"))
    };
    assert_eq!(model("geometric")["admissible_dt_over_tc"], 0.03);
    assert!(model("cundall")["admissible_dt_over_tc"].is_null());
    // With a 30 % tolerance Cundall admits 0.003: the ratio is then 10, a lower bound.
    let loose = analyze(&db, &["--tolerance", "0.3"]);
    let ratio = loose
        .iter()
        .find(|f| f.get("ratio").is_some())
        .expect("ratio row");
    assert_eq!(ratio["ratio"], 10.0);
    assert_eq!(ratio["ratio_is_lower_bound"], true);
    assert!(
        count(
            &db,
            "SELECT count(*) FROM fits WHERE analysis = 'relaxation'"
        ) >= 2 * 6
    );

    // A worker crash mid-run (after a checkpoint) and its retry: the same rows, once each.
    let crashed = dir.path().join("crashed.db");
    let mut c = run_job(&job, &crashed);
    c.env("POLYDEM_FAULT_PANIC_AT_STEP", "50000")
        .env("POLYDEM_FAULT_ATTEMPTS", "1");
    ok(c);
    assert!(
        count(&crashed, "SELECT max(attempts) FROM runs") >= 2,
        "the fault did not fire"
    );
    assert_eq!(output(&crashed), output(&db));
    assert_eq!(final_states(&crashed), final_states(&db));
}

#[test]
fn bad_relaxation_keys_are_refused_with_their_place() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, from, to, expect) in [
        (
            "rolling",
            "decay = 9.0",
            "decay = 9.0\nrotation = true",
            &["scene.loading", "central"][..],
        ),
        (
            "sides",
            "decay = 9.0",
            "decay = 9.0\nshape = \"polygon\"\nsides = 7",
            &["scene.sides", "even"][..],
        ),
        (
            "two-intervals",
            "sample_every_tc = 50.0",
            "sample_every_tc = 50.0\nsample_every = 10",
            &["sample_every"][..],
        ),
        (
            "negative-interval",
            "sample_every_tc = 50.0",
            "sample_every_tc = -1.0",
            &["run.sample_every_tc", "> 0"][..],
        ),
    ] {
        let text = JOB.replace(from, to);
        assert_ne!(text, JOB, "{name}: edit did not apply");
        let job = write_job(dir.path(), name, &text);
        let db = dir.path().join(format!("{name}.db"));
        let out = common::output(run_job(&job, &db));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name}: accepted");
        for e in expect {
            assert!(err.contains(e), "{name}: error lacks {e:?}:\n{err}");
        }
        assert!(
            err.contains(&format!("{name}.toml")),
            "{name}: no file in {err}"
        );
        assert!(!db.exists(), "{name}: a database was written");
    }
}

/// Run the job `text` in `dir`, then `polydem report chapter6 --json EXTRA` on it: the
/// database, the page's folder, the page's path and the JSON summary.
fn chapter6_page(
    dir: &Path,
    text: &str,
    extra: &[&str],
) -> (std::path::PathBuf, std::path::PathBuf, String, Value) {
    let job = write_job(dir, "report6", text);
    let db = dir.join("r6.db");
    ok(run_job(&job, &db));
    let out = dir.join("page");
    let mut c = polydem();
    c.args(["report", "chapter6", "--json"])
        .args(extra)
        .arg("--db")
        .arg(&db)
        .arg("--out")
        .arg(&out);
    let stdout = String::from_utf8(ok(c).stdout).expect("utf-8");
    let (path, json) = stdout
        .split_once('\n')
        .expect("the page's path, then the JSON");
    let summary: Value = serde_json::from_str(json).expect("json");
    (db, out, path.to_string(), summary)
}

/// `polydem report chapter6` on a small study (one class, three steps, both springs, two
/// stiffnesses): the page's side-by-side table, its figures, and the findings that hold at any
/// size, read from its `--json` numbers.
#[test]
fn the_chapter6_report_states_the_thesis_findings_that_hold() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = JOB
        .replace(
            "\"numerics.dt_over_tc\" = [0.03, 0.003]",
            "\"numerics.dt_over_tc\" = [0.03, 0.003, 3.0e-4]\n\"material.kn\" = [1.0e5, 4.0e8]",
        )
        .replace("checkpoint_every = 20000", "checkpoint_every = 2000000");
    let (db, out, path, summary) = chapter6_page(dir.path(), &text, &["--tolerance", "0.05"]);
    assert_eq!(summary["runs"], 12);
    assert_eq!(summary["fitted"], 12);
    let class = |spring: &str| {
        summary["classes"]
            .as_array()
            .expect("classes")
            .iter()
            .find(|c| c["tangential"] == spring)
            .unwrap_or_else(|| panic!("no {spring} class: {summary}"))
            .clone()
    };
    let (cundall, geometric) = (class("cundall"), class("geometric"));
    // Within 5 %, Cundall's spring admits the smallest step alone, the geometric spring every
    // step run: a ratio of at least 100.
    assert_eq!(cundall["admissible"][0], 3.0e-4, "{cundall}");
    assert_eq!(cundall["above"], 0.003, "{cundall}");
    assert_eq!(geometric["admissible"][0], 0.03, "{geometric}");
    assert!(geometric["worst_error"].as_f64().expect("error") < 1e-3);
    let ratio = &summary["ratios"][0];
    assert_eq!(ratio[1], 100.0, "{summary}");
    assert_eq!(ratio[2], true);
    // Cundall's error is first order, at the slope of the damping k_t Δt/2 it adds.
    let order = cundall["order"].as_f64().expect("order");
    assert!((0.85..1.15).contains(&order), "order {order}");
    let slope = &cundall["slope"];
    let (measured, predicted) = (slope[0].as_f64().expect("m"), slope[1].as_f64().expect("p"));
    assert!(
        predicted < 0.0 && (measured / predicted - 1.0).abs() < 0.1,
        "slope {measured} against {predicted}"
    );
    // t_R/t_c at one Δt/t_c is the same for both stiffnesses (Fig. 6.5b).
    for c in [&cundall, &geometric] {
        assert_eq!(c["models"], 2);
        assert!(c["collapse"].as_f64().expect("collapse") < 1e-6, "{c}");
    }
    let page = std::fs::read_to_string(&path).expect("the page");
    assert!(
        page.contains("| T_t, Cundall, discs without rotation (Fig. 6.6a) | 10⁻⁴ | 3.00·10⁻⁴ (below 3.00·10⁻³) |"),
        "{page}"
    );
    for figure in [
        "fig6-5-relaxation-time.png",
        "fig6-error.png",
        "fig6-speed-error.png",
    ] {
        assert!(
            page.contains(&format!("]({figure})")),
            "{figure} not linked"
        );
        let png = std::fs::read(out.join(figure)).expect("the figure is written");
        assert!(png.starts_with(b"\x89PNG"), "{figure} is not a PNG");
    }
    // Bad input names the option and leaves the page alone.
    let mut c = polydem();
    c.args(["report", "chapter6", "--tolerance", "2", "--db"])
        .arg(&db)
        .arg("--out")
        .arg(&out);
    let bad = common::output(c);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--tolerance 2"));
    assert_eq!(std::fs::read_to_string(&path).expect("the page"), page);
}

/// Figs. 6.6b and 6.7 on a μ sweep: a contact whose friction holds the thesis's loading relaxes
/// at the closed-form limit, one whose friction cannot (μ < tan 45°) slides and is judged
/// against its smallest step, and the page draws t_R and T_t against μ.
#[test]
fn the_chapter6_report_draws_the_friction_sweep_and_names_the_contacts_that_slid() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = JOB
        .replace("kn = 1.0e5", "kn = 4.0e8")
        .replace(
            "\"numerics.dt_over_tc\" = [0.03, 0.003]",
            "\"numerics.dt_over_tc\" = [0.03, 0.003]\n\"material.mu\" = [0.5, 5.0, 50.0]",
        )
        .replace("checkpoint_every = 20000", "checkpoint_every = 2000000");
    let (_, out, path, summary) = chapter6_page(dir.path(), &text, &[]);
    assert_eq!(summary["runs"], 12);
    let slid: Vec<String> = summary["slid"]
        .as_array()
        .expect("slid")
        .iter()
        .map(|s| s[0].as_str().expect("model").to_string())
        .collect();
    assert!(slid.iter().any(|m| m.ends_with("mu=0.5")), "{slid:?}");
    assert!(!slid.iter().any(|m| m.ends_with("mu=50")), "{slid:?}");
    let page = std::fs::read_to_string(&path).expect("the page");
    assert!(page.contains("](fig6-7-friction.png)"), "{page}");
    let png = std::fs::read(out.join("fig6-7-friction.png")).expect("the figure is written");
    assert!(png.starts_with(b"\x89PNG"));
}
