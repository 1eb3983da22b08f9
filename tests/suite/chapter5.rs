//! The Chapter 5 study end to end: `jobs/chapter5-small.toml` run by the real binary and
//! reported by `polydem report chapter5`; the catalogue rebuilt from the recorded signal against
//! the online one; SQL that log-bins E_r against the same binning in Rust; and a kill/resume of
//! the thesis-rate job (`jobs/chapter5.toml`) that leaves its catalogue identical.

use crate::common::*;
use std::path::Path;

fn energies(db: &Path, run: i64) -> Vec<f64> {
    query(
        db,
        &format!("SELECT released_energy FROM avalanches WHERE run_id = {run} ORDER BY start_step"),
    )
    .lines()
    .skip(1)
    .map(|l| l.trim().parse().expect("energy"))
    .collect()
}

#[test]
fn the_small_study_gives_the_whole_chapter_5_report() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("ch5.db");
    let job = concat!(env!("CARGO_MANIFEST_DIR"), "/jobs/chapter5-small.toml");
    ok(run_job(Path::new(job), &db));
    let out = dir.path().join("report");
    let mut c = polydem();
    c.args(["report", "chapter5", "--level", "median", "--db"])
        .arg(&db)
        .arg("--out")
        .arg(&out);
    ok(c);
    let page = std::fs::read_to_string(out.join("chapter5.md")).expect("chapter5.md");
    // Both runs: the online catalogue is rebuilt exactly from the samples at the readings.
    for label in [
        "λ = 1, μ = 0.5, seed 1, 40× γ̇",
        "λ = 2.3 H, μ = 0.5, seed 1, 40× γ̇",
    ] {
        let line = page
            .lines()
            .find(|l| l.starts_with(&format!("| {label} | online catalogue")))
            .unwrap_or_else(|| panic!("no online check for {label}:\n{page}"));
        assert!(line.contains("identical E_r and times"), "{line}");
        assert!(
            line.contains("the median rule gives the online E_k⁰"),
            "{line}"
        );
        let online: usize = line
            .split('|')
            .nth(5)
            .and_then(|f| f.trim().parse().ok())
            .expect("event count");
        assert!(online >= 20, "only {online} events: {line}");
        assert!(line.contains(&format!("rebuilt from the samples: {online} events")));
    }
    for section in [
        "## Thesis against polydem",
        "## E_k⁰: the three definitions",
        "## The reading interval",
        "## Convergence with the strain window",
        "## Weakening and stability",
    ] {
        assert!(page.contains(section), "missing {section}");
    }
    for fig in [
        "fig5-5-kinetic-energy.png",
        "fig5-7-gutenberg-richter.png",
        "fig5-9-omori.png",
        "fig5-10-weakening.png",
        "fig5-11-shear-force.png",
        "fig5-12-stiffness.png",
        "fig5-13-force-ratio.png",
        "fig5-14-failure.png",
    ] {
        let bytes = std::fs::read(out.join(fig)).unwrap_or_else(|_| panic!("no {fig}"));
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{fig} is not a PNG");
        assert!(page.contains(&format!("]({fig})")), "{fig} not on the page");
    }

    // SQL can log-bin: counts per decade of E_r from the database's own log10 and floor,
    // against the decades of the same energies binned in Rust.
    let e = energies(&db, 1);
    let bins = polydem::analysis::power_law::log_binned(&e, 1);
    let expected: Vec<(i64, usize)> = bins
        .iter()
        .filter(|b| b.count > 0)
        .map(|b| (b.lo.log10().round() as i64, b.count))
        .collect();
    let sql = query(
        &db,
        "SELECT CAST(floor(log10(released_energy)) AS INTEGER) AS decade, count(*) AS events \
         FROM avalanches WHERE run_id = 1 GROUP BY decade ORDER BY decade",
    );
    let got: Vec<(i64, usize)> = sql
        .lines()
        .skip(1)
        .map(|l| {
            let (d, n) = l.split_once(',').expect("two columns");
            (d.parse().expect("decade"), n.parse().expect("count"))
        })
        .collect();
    assert_eq!(got, expected, "{sql}");
    // The math functions work in a --where selection too.
    let mut c = polydem();
    c.args(["analyze", "gutenberg-richter", "--format", "json", "--db"])
        .arg(&db)
        .args(["--where", "log10(released_energy) > -5.5 AND run_id = 1"]);
    let out = String::from_utf8(ok(c).stdout).expect("utf8");
    let above = e.iter().filter(|x| x.log10() > -5.5).count();
    assert!(
        out.contains(&format!("\"events\": {above}"))
            || out.contains(&format!("\"events\":{above}")),
        "{out}"
    );
}

/// A thesis-rate run (the study's first point, cut to γ = 0.002 and detecting from the start
/// at a given level) killed twice by SIGKILL and resumed ends with the uninterrupted run's
/// catalogue and samples, bit for bit.
#[test]
fn a_thesis_rate_run_survives_kills_with_its_catalogue() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/jobs/chapter5.toml"))
        .expect("job");
    let zip = text.find("[[sweep.zip]]").expect("the study's sweep");
    let text = text[..zip]
        .replace("strain = 1.0\n", "strain = 0.002\n")
        .replace("checkpoint_minutes = 5.0", "checkpoint_every = 3000")
        .replace("frames_every = 80000", "frames_every = 10000")
        .replace(
            "discard_strain = 0.2",
            "discard_strain = 0.0\nthreshold = 1.2e-10",
        );
    let job = write_job(dir.path(), "chapter5-kill", &text);
    let catalogue = |db: &Path| query(db, "SELECT * FROM avalanches ORDER BY run_id, start_step");
    let reference_db = dir.path().join("reference.db");
    ok(run_job(&job, &reference_db));
    let reference = catalogue(&reference_db);
    let events = reference.lines().count() - 1;
    assert!(events >= 10, "only {events} events: {reference}");
    let db = dir.path().join("killed.db");
    kill_repeatedly(|| run_job(&job, &db), &db, 2, 1000..4000, 5);
    ok(run_job(&job, &db));
    assert_eq!(catalogue(&db), reference, "the catalogue differs");
    assert_eq!(samples(&db), samples(&reference_db), "the samples differ");
}
