//! Sweep axes: `[sweep]` lists form a cartesian product; each `[[sweep.zip]]` table is one axis
//! whose equal-length lists advance together.

use super::locate;
use std::collections::BTreeMap;

/// One axis of the product: `points[k][m]` is the k-th value of `paths[m]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Parameter paths, e.g. `scene.lambda`.
    pub paths: Vec<String>,
    /// The axis' points.
    pub points: Vec<Vec<toml::Value>>,
}

type Failure = (usize, String);

/// Read the axes of a `[sweep]` table (none without one).
pub fn axes(sweep: Option<&toml::Table>, text: &str) -> Result<Vec<Axis>, Failure> {
    let Some(sweep) = sweep else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    let mut lists = Vec::new();
    for (k, v) in sweep {
        if k == "zip" {
            continue;
        }
        flatten(k, v, &mut lists, text, true)?;
    }
    for (path, values) in lists {
        out.push(Axis {
            paths: vec![path],
            points: values.into_iter().map(|v| vec![v]).collect(),
        });
    }
    if let Some(zip) = sweep.get("zip") {
        let toml::Value::Array(groups) = zip else {
            return Err((
                locate::key_line(text, "sweep.zip"),
                "sweep.zip must be an array of tables: write [[sweep.zip]]".into(),
            ));
        };
        for (g, group) in groups.iter().enumerate() {
            let toml::Value::Table(t) = group else {
                return Err((
                    locate::key_line(text, "sweep.zip"),
                    format!("sweep.zip entry {} must be a table", g + 1),
                ));
            };
            let mut lists = Vec::new();
            for (k, v) in t {
                flatten(k, v, &mut lists, text, false)?;
            }
            let Some(n) = lists.first().map(|(_, v)| v.len()) else {
                continue;
            };
            if let Some((p, v)) = lists.iter().find(|(_, v)| v.len() != n) {
                return Err((
                    locate::sweep_line(text, p),
                    format!(
                        "sweep.zip lists must have equal lengths: {} has {} values but {} has {n}",
                        p,
                        v.len(),
                        lists[0].0
                    ),
                ));
            }
            let points: Vec<Vec<toml::Value>> = (0..n)
                .map(|k| lists.iter().map(|(_, v)| v[k].clone()).collect())
                .collect();
            if let Some(k) = (0..n).find(|&k| points[..k].contains(&points[k])) {
                return Err((
                    locate::sweep_line(text, &lists[0].0),
                    format!(
                        "sweep.zip entry {}: point {} repeats an earlier one; each point makes one run, so remove the repeat",
                        g + 1,
                        k + 1
                    ),
                ));
            }
            out.push(Axis {
                paths: lists.iter().map(|(p, _)| p.clone()).collect(),
                points,
            });
        }
    }
    let mut seen = BTreeMap::new();
    for p in out.iter().flat_map(|a| a.paths.iter()) {
        if seen.insert(p.clone(), ()).is_some() {
            return Err((
                locate::sweep_line(text, p),
                format!("sweep key {p} is swept twice"),
            ));
        }
        if !changes_a_run(p) {
            return Err((
                locate::sweep_line(text, p),
                format!(
                    "sweep key {p} does not change a run: a run is its physics, without [job], \
                     [launcher] and run.threads (the results are the same for every value), so \
                     its values would all name one run. Set {p} once in its own section"
                ),
            ));
        }
    }
    Ok(out)
}

/// Whether a key is part of a run's identity: `[job]` (description, attempts), `[launcher]`
/// (where it runs) and `run.threads` (the trajectory is bitwise the same on any count) are not.
fn changes_a_run(path: &str) -> bool {
    !(path.starts_with("job.") || path.starts_with("launcher.") || path == "run.threads")
}

/// The lists under a sweep table, by dotted path; with `unique`, a value listed twice is an
/// error (two identical runs).
fn flatten(
    prefix: &str,
    v: &toml::Value,
    out: &mut Vec<(String, Vec<toml::Value>)>,
    text: &str,
    unique: bool,
) -> Result<(), Failure> {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                flatten(&format!("{prefix}.{k}"), v, out, text, unique)?;
            }
            Ok(())
        }
        toml::Value::Array(a) if !a.is_empty() => {
            if let Some((k, v)) = a
                .iter()
                .enumerate()
                .filter(|_| unique)
                .find(|(k, v)| a[..*k].contains(v))
            {
                return Err((
                    locate::sweep_line(text, prefix),
                    format!(
                        "sweep key {prefix} lists {v} twice (value {} of the list); each value makes one run, so remove the repeat",
                        k + 1
                    ),
                ));
            }
            out.push((prefix.to_string(), a.clone()));
            Ok(())
        }
        toml::Value::Array(_) => Err((
            locate::sweep_line(text, prefix),
            format!("sweep key {prefix} has an empty list"),
        )),
        _ => Err((
            locate::sweep_line(text, prefix),
            format!("sweep key {prefix} must be a list of values, e.g. {prefix} = [1.0, 2.3]"),
        )),
    }
}

/// Every point of the product, first axis outermost: the (path, value) pairs to apply.
pub fn combinations(axes: &[Axis]) -> Vec<Vec<(String, toml::Value)>> {
    let mut out: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
    for axis in axes {
        let mut next = Vec::with_capacity(out.len() * axis.points.len());
        for prefix in &out {
            for point in &axis.points {
                let mut c = prefix.clone();
                c.extend(axis.paths.iter().cloned().zip(point.iter().cloned()));
                next.push(c);
            }
        }
        out = next;
    }
    out
}

/// Set `path` (dotted) in `table` to `value`; sections must exist.
pub fn set(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), String> {
    let mut parts: Vec<&str> = path.split('.').collect();
    let Some(leaf) = parts.pop() else {
        return Err(format!("sweep key {path:?} is empty"));
    };
    let mut t = table;
    for p in parts {
        t = match t.get_mut(p) {
            Some(toml::Value::Table(inner)) => inner,
            _ => {
                return Err(format!(
                    "sweep key {path}: there is no section [{p}] to sweep in"
                ))
            }
        };
    }
    t.insert(leaf.to_string(), value);
    Ok(())
}

/// `lambda=2.3 seed=1`-style description of a run's swept values.
pub fn describe(key: &BTreeMap<String, toml::Value>) -> String {
    key.iter()
        .map(|(p, v)| format!("{}={}", p.rsplit('.').next().unwrap_or(p), v))
        .collect::<Vec<_>>()
        .join(" ")
}
