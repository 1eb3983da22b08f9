//! `polydem inspect contact FILE.json`, run as the real binary on files in a temporary
//! directory: the printed contact construction against hand-computed overlaps, and every kind
//! of bad input rejected with a non-zero exit and a one-line error naming the problem.

use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// What one run of the binary produced.
#[derive(Debug)]
struct Run {
    success: bool,
    stdout: String,
    stderr: String,
}

fn run_file(path: &Path) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_polydem"))
        .args(["inspect", "contact"])
        .arg(path)
        .env_remove("RUST_LOG")
        .output()
        .expect("cannot start the polydem binary");
    Run {
        success: out.status.success(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Write `json` to a fresh temporary file and run `inspect contact` on it.
fn run_json(json: &str) -> Run {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("contact.json");
    std::fs::write(&path, json).expect("write input");
    run_file(&path)
}

/// A successful run's stdout as JSON.
fn ok(run: &Run) -> Value {
    assert!(run.success, "expected success, got {run:?}");
    serde_json::from_str(&run.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {run:?}"))
}

/// A failed run's single stderr line; asserts non-zero exit, nothing on stdout, one line that
/// starts with `error:` and contains every one of `words`.
fn error_line(json: &str, words: &[&str]) -> String {
    check_error(&run_json(json), words)
}

fn check_error(run: &Run, words: &[&str]) -> String {
    assert!(!run.success, "expected failure, got {run:?}");
    assert!(run.stdout.trim().is_empty(), "stdout on error: {run:?}");
    let lines: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| !l.trim().is_empty())
        .collect();
    assert_eq!(lines.len(), 1, "error must be one line: {:?}", run.stderr);
    let line = lines[0];
    assert!(line.starts_with("error:"), "{line}");
    for w in words {
        assert!(line.contains(w), "error {line:?} does not mention {w:?}");
    }
    line.to_string()
}

fn input(pi: &[[f64; 2]], pj: &[[f64; 2]], kn: f64) -> String {
    serde_json::json!({ "polygon_i": pi, "polygon_j": pj, "kn": kn }).to_string()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` missing or not a number in {v}"))
}

fn vec2(v: &Value, key: &str) -> [f64; 2] {
    let a = v[key]
        .as_array()
        .unwrap_or_else(|| panic!("`{key}` missing or not an array in {v}"));
    assert_eq!(a.len(), 2, "`{key}` is not a 2-vector: {v}");
    [num_at(&a[0]), num_at(&a[1])]
}

fn num_at(x: &Value) -> f64 {
    x.as_f64().unwrap_or_else(|| panic!("not a number: {x}"))
}

fn points(v: &Value, key: &str) -> Vec<[f64; 2]> {
    v[key]
        .as_array()
        .unwrap_or_else(|| panic!("`{key}` missing or not an array in {v}"))
        .iter()
        .map(|p| {
            let p = p.as_array().expect("point is an array");
            assert_eq!(p.len(), 2);
            [num_at(&p[0]), num_at(&p[1])]
        })
        .collect()
}

fn close(a: [f64; 2], b: [f64; 2], tol: f64) -> bool {
    (a[0] - b[0]).abs() <= tol && (a[1] - b[1]).abs() <= tol
}

/// Whether the two point sets are equal (in any order) within `tol`.
fn same_points(got: &[[f64; 2]], want: &[[f64; 2]], tol: f64) -> bool {
    got.len() == want.len() && want.iter().all(|w| got.iter().any(|g| close(*g, *w, tol)))
}

fn shoelace(v: &[[f64; 2]]) -> f64 {
    let n = v.len();
    0.5 * (0..n)
        .map(|k| v[k][0] * v[(k + 1) % n][1] - v[(k + 1) % n][0] * v[k][1])
        .sum::<f64>()
}

/// l_c = c_i + c_j with c = sqrt(A/π) (Eq. 2.3).
fn lc(ai: f64, aj: f64) -> f64 {
    (ai / std::f64::consts::PI).sqrt() + (aj / std::f64::consts::PI).sqrt()
}

const SQ_I: [[f64; 2]; 4] = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
const SQ_J: [[f64; 2]; 4] = [[1.0, 0.5], [3.0, 0.5], [3.0, 2.5], [1.0, 2.5]];
const KN: f64 = 400.0;

/// Squares [0,2]² and [1,3]×[0.5,2.5] overlap in [1,2]×[0.5,2]: area 1.5, centroid
/// (1.5, 1.25); the boundaries cross at (1,2) and (2,0.5), so S = (1,−1.5), t̂ = S/|S|,
/// n̂ = (1.5, 1)/|S| (from i to j, up and right); l_c = 2 sqrt(4/π), f_n = k_n A / l_c; the
/// branch vectors run from each centroid to (1.5, 1.25).
#[test]
fn overlapping_squares_print_the_hand_computed_contact() {
    let v = ok(&run_json(&input(&SQ_I, &SQ_J, KN)));
    let tol = 1e-12;
    assert_eq!(v["contact"], Value::Bool(true), "{v}");
    assert!((num(&v, "area") - 1.5).abs() < tol);
    assert!(close(vec2(&v, "centroid"), [1.5, 1.25], tol));
    let pts = points(&v, "intersections");
    assert!(same_points(&pts, &[[1.0, 2.0], [2.0, 0.5]], tol), "{pts:?}");
    let s = 3.25f64.sqrt();
    assert!(close(vec2(&v, "normal"), [1.5 / s, 1.0 / s], tol), "{v}");
    assert!(close(vec2(&v, "tangent"), [1.0 / s, -1.5 / s], tol), "{v}");
    assert!(close(vec2(&v, "contact_line"), [1.0, -1.5], tol));
    // The points are printed in the order P1, P2 with P1P2 = S.
    let p1p2 = [pts[1][0] - pts[0][0], pts[1][1] - pts[0][1]];
    assert!(close(p1p2, [1.0, -1.5], tol), "P1P2 = {p1p2:?}");
    let l = 2.0 * (4.0 / std::f64::consts::PI).sqrt();
    assert!((num(&v, "lc") - l).abs() < tol);
    assert!(
        (num(&v, "fn") - KN * 1.5 / l).abs() < 1e-9,
        "fn = {}",
        num(&v, "fn")
    );
    assert!(close(vec2(&v, "branch_i"), [0.5, 0.25], tol));
    assert!(close(vec2(&v, "branch_j"), [-0.5, -0.25], tol));
    assert_eq!(v["fallback"], Value::Bool(false));
    let poly = points(&v, "overlap_polygon");
    assert!(
        (shoelace(&poly) - 1.5).abs() < tol,
        "overlap polygon {poly:?}"
    );
}

/// A bar [−1,3]×[0.5,1] straight through the square [0,2]²: four intersection points
/// (0,0.5), (0,1), (2,0.5), (2,1); the two chords cancel (S = 0), so the documented fallback
/// gives n̂ along the centre line, from (1,1) to (1,0.75): n̂ = (0,−1). Area 1, centroid (1, 0.75).
#[test]
fn bar_through_square_prints_four_intersection_points() {
    let bar = [[-1.0, 0.5], [3.0, 0.5], [3.0, 1.0], [-1.0, 1.0]];
    let v = ok(&run_json(&input(&SQ_I, &bar, KN)));
    let tol = 1e-12;
    assert_eq!(v["contact"], Value::Bool(true));
    let pts = points(&v, "intersections");
    assert!(
        same_points(&pts, &[[0.0, 0.5], [0.0, 1.0], [2.0, 0.5], [2.0, 1.0]], tol),
        "{pts:?}"
    );
    assert!((num(&v, "area") - 1.0).abs() < tol);
    assert!(close(vec2(&v, "centroid"), [1.0, 0.75], tol));
    assert_eq!(v["fallback"], Value::Bool(true));
    assert!(close(vec2(&v, "normal"), [0.0, -1.0], tol), "{v}");
    let l = lc(4.0, 2.0);
    assert!((num(&v, "lc") - l).abs() < tol);
    assert!((num(&v, "fn") - KN / l).abs() < 1e-9);
}

/// Disjoint polygons, and squares that only share an edge (zero area), are no contact:
/// `"contact": false`, area 0, f_n 0, l_c still printed; exit status 0.
#[test]
fn non_overlapping_polygons_print_no_contact() {
    let far = [[5.0, 5.0], [6.0, 5.0], [6.0, 6.0]];
    let touching = [[2.0, 0.0], [4.0, 0.0], [4.0, 2.0], [2.0, 2.0]];
    for (pj, aj) in [(&far[..], 0.5), (&touching[..], 4.0)] {
        let v = ok(&run_json(&input(&SQ_I, pj, KN)));
        assert_eq!(v["contact"], Value::Bool(false), "{v}");
        assert_eq!(num(&v, "area"), 0.0);
        assert_eq!(num(&v, "fn"), 0.0);
        assert!((num(&v, "lc") - lc(4.0, aj)).abs() < 1e-12);
    }
}

/// Clockwise vertices are accepted: a `note:` on stderr names each reoriented polygon, and the
/// contact is the same as for the counter-clockwise order (to 1e-12), whether the clockwise
/// list is the exact reverse or a rotated reverse.
#[test]
fn clockwise_input_is_reoriented_with_a_note_and_gives_the_same_contact() {
    let reference = ok(&run_json(&input(&SQ_I, &SQ_J, KN)));
    let mut cw_i = SQ_I.to_vec();
    cw_i.reverse();
    let mut cw_j = SQ_J.to_vec();
    cw_j.reverse();
    cw_j.rotate_left(1);
    let run = run_json(&input(&cw_i, &cw_j, KN));
    let v = ok(&run);
    for name in ["polygon_i", "polygon_j"] {
        assert!(
            run.stderr
                .lines()
                .any(|l| l.starts_with("note:") && l.contains(name) && l.contains("clockwise")),
            "no note for {name}: {:?}",
            run.stderr
        );
    }
    assert_eq!(v["contact"], Value::Bool(true));
    for key in ["area", "lc", "fn"] {
        assert!((num(&v, key) - num(&reference, key)).abs() < 1e-12, "{key}");
    }
    for key in [
        "centroid",
        "normal",
        "tangent",
        "contact_line",
        "branch_i",
        "branch_j",
    ] {
        assert!(close(vec2(&v, key), vec2(&reference, key), 1e-12), "{key}");
    }
    assert!(same_points(
        &points(&v, "intersections"),
        &points(&reference, "intersections"),
        1e-12
    ));
    // Counter-clockwise input gets no note.
    assert!(run_json(&input(&SQ_I, &SQ_J, KN)).stderr.trim().is_empty());
}

/// Fewer than three vertices: non-zero exit, one line naming the polygon and the count.
#[test]
fn too_few_vertices_is_rejected() {
    error_line(
        &input(&SQ_I, &[[1.0, 1.0], [3.0, 1.0]], KN),
        &["polygon_j", "at least 3 vertices", "got 2"],
    );
    error_line(
        &input(&[], &SQ_J, KN),
        &["polygon_i", "at least 3 vertices", "got 0"],
    );
}

/// More vertices than the kernel's buffers hold (17 > 16) is rejected by name.
#[test]
fn too_many_vertices_is_rejected() {
    let gon: Vec<[f64; 2]> = (0..17)
        .map(|k| {
            let t = 2.0 * std::f64::consts::PI * k as f64 / 17.0;
            [t.cos(), t.sin()]
        })
        .collect();
    error_line(
        &input(&gon, &SQ_J, KN),
        &["polygon_i", "at most 16 vertices", "17"],
    );
}

/// A non-convex polygon (a notch), a repeated vertex and a degenerate (zero-area) one are
/// rejected, naming the polygon and the problem.
#[test]
fn non_convex_or_degenerate_polygon_is_rejected() {
    let notch = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.4], [2.0, 2.0], [0.0, 2.0]];
    error_line(
        &input(&notch, &SQ_J, KN),
        &["polygon_i", "not strictly convex"],
    );
    let repeated = [[1.0, 0.5], [3.0, 0.5], [3.0, 0.5], [3.0, 2.5], [1.0, 2.5]];
    error_line(&input(&SQ_I, &repeated, KN), &["polygon_j", "convex"]);
    let flat = [[1.0, 1.0], [2.0, 1.0], [3.0, 1.0]];
    error_line(&input(&SQ_I, &flat, KN), &["polygon_j", "zero area"]);
}

/// Coordinates that are not finite numbers: a string, a bare `NaN` (not JSON), a number out of
/// f64 range, a vertex with three coordinates. Each is a one-line error that names the file, the
/// expected shape and what was wrong where.
#[test]
fn non_numeric_coordinates_are_rejected() {
    let base = input(&SQ_I, &SQ_J, KN);
    let with = |bad: &str| base.replacen("2.5]", &format!("{bad}]"), 1);
    error_line(
        &with("\"abc\""),
        &["contact.json", "invalid type: string", "expected f64"],
    );
    error_line(
        &with("NaN"),
        &["contact.json", "expected value", "line 1 column"],
    );
    error_line(&with("1e400"), &["contact.json", "number out of range"]);
    error_line(&with("2.5, 7"), &["contact.json", "[x,y]", "line 1 column"]);
    error_line(
        &with("null"),
        &["contact.json", "invalid type: null", "expected f64"],
    );
}

/// Unknown and missing fields are rejected by name.
#[test]
fn unknown_or_missing_fields_are_rejected() {
    let mut v: Value = serde_json::from_str(&input(&SQ_I, &SQ_J, KN)).expect("json");
    v["mu"] = 0.5.into();
    error_line(&v.to_string(), &["unknown field `mu`"]);
    let no_kn = serde_json::json!({ "polygon_i": SQ_I, "polygon_j": SQ_J }).to_string();
    error_line(&no_kn, &["missing field `kn`"]);
    error_line("[1, 2, 3]", &["contact.json", "expected"]);
    error_line("", &["contact.json", "EOF"]);
}

/// k_n must be a positive number: 0, −5 and a string are each a one-line error naming kn.
#[test]
fn non_positive_kn_is_rejected() {
    error_line(
        &input(&SQ_I, &SQ_J, 0.0),
        &["kn", "must be a positive number"],
    );
    error_line(
        &input(&SQ_I, &SQ_J, -5.0),
        &["kn = -5", "must be a positive number"],
    );
    let s = input(&SQ_I, &SQ_J, KN).replace("400.0", "\"400\"");
    error_line(&s, &["invalid type: string \"400\"", "expected f64"]);
}

/// A file that does not exist: non-zero exit, one line naming the path and the reason.
#[test]
fn missing_file_is_rejected() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("no-such-file.json");
    check_error(
        &run_file(&path),
        &["cannot read", "no-such-file.json", "No such file"],
    );
}

/// The example the README points at (`crates/engine/tests/data/contact-example.json`, two
/// overlapping pentagons of ~1 cm) parses and is a contact whose printed numbers are
/// consistent: A = shoelace area of the printed overlap polygon, l_c from the input polygons'
/// areas, f_n = k_n A / l_c, two intersection points on the overlap polygon, n̂ from i to j.
#[test]
fn readme_example_file_is_a_contact() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/engine/tests/data/contact-example.json");
    let text = std::fs::read_to_string(&path).expect("example file exists");
    let input: Value = serde_json::from_str(&text).expect("example is JSON");
    let pi: Vec<[f64; 2]> = points(&input, "polygon_i");
    let pj: Vec<[f64; 2]> = points(&input, "polygon_j");
    assert_eq!((pi.len(), pj.len()), (5, 5), "two pentagons");
    let kn = num(&input, "kn");
    let run = run_file(&path);
    assert!(run.stderr.trim().is_empty(), "{:?}", run.stderr);
    let v = ok(&run);
    assert_eq!(v["contact"], Value::Bool(true), "{v}");
    let area = num(&v, "area");
    let (ai, aj) = (shoelace(&pi), shoelace(&pj));
    assert!(area > 0.0 && area < ai.min(aj));
    let poly = points(&v, "overlap_polygon");
    assert!((shoelace(&poly) - area).abs() <= 1e-12 * area);
    let l = lc(ai, aj);
    assert!((num(&v, "lc") - l).abs() <= 1e-12 * l);
    assert!((num(&v, "fn") - kn * area / l).abs() <= 1e-12 * kn * area / l);
    let pts = points(&v, "intersections");
    assert_eq!(pts.len(), 2, "{pts:?}");
    assert!(pts
        .iter()
        .all(|p| poly.iter().any(|q| close(*p, *q, 1e-15))));
    let centre = |p: &[[f64; 2]]| {
        let n = p.len() as f64;
        [
            p.iter().map(|q| q[0]).sum::<f64>() / n,
            p.iter().map(|q| q[1]).sum::<f64>() / n,
        ]
    };
    let (ci, cj) = (centre(&pi), centre(&pj));
    let n = vec2(&v, "normal");
    assert!(
        n[0] * (cj[0] - ci[0]) + n[1] * (cj[1] - ci[1]) > 0.0,
        "n̂ {n:?} not from i to j"
    );
}
