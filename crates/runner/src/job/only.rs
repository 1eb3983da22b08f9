//! A part of a job's sweep (`polydem run --only KEY=VALUE[,VALUE…]`): the runs whose swept
//! values are among those given, so that one seed or one pressure of a study that takes days can
//! be run first. The runs are the job's own (the same parameters, hence the same identity), so
//! running the whole job later continues from them.

use super::Job;
use std::str::FromStr;

/// One `KEY=VALUE[,VALUE…]` condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Only {
    /// A swept key, e.g. `scene.prepare.seed`.
    pub key: String,
    /// The values kept, as TOML values (`1`, `16e3`, `"dense"` or `dense`).
    pub values: Vec<toml::Value>,
}

/// A condition that cannot be applied to the job.
#[derive(Debug, thiserror::Error)]
pub enum OnlyError {
    /// Not of the form KEY=VALUE.
    #[error(
        "--only {arg:?}: write KEY=VALUE or KEY=VALUE,VALUE, e.g. --only scene.prepare.seed=1"
    )]
    Syntax {
        /// The argument.
        arg: String,
    },
    /// The key is not swept by the job.
    #[error("--only {key}: {job} does not sweep this key; its swept keys are {swept}")]
    NotSwept {
        /// The key.
        key: String,
        /// The job file.
        job: String,
        /// Its swept keys.
        swept: String,
    },
    /// A value the sweep does not have.
    #[error("--only {key}={value}: no run of {job} has this value; the sweep has {values}")]
    NoValue {
        /// The key.
        key: String,
        /// The value asked for.
        value: String,
        /// The job file.
        job: String,
        /// The values swept.
        values: String,
    },
}

impl FromStr for Only {
    type Err = OnlyError;

    fn from_str(arg: &str) -> Result<Self, OnlyError> {
        let syntax = || OnlyError::Syntax { arg: arg.into() };
        let (key, values) = arg.split_once('=').ok_or_else(syntax)?;
        let key = key.trim();
        if key.is_empty() || values.trim().is_empty() {
            return Err(syntax());
        }
        let values = values.split(',').map(|v| parse_value(v.trim())).collect();
        Ok(Self {
            key: key.to_string(),
            values,
        })
    }
}

/// A value as TOML reads it (`1`, `1.6e5`, `true`, `"dense"`), else the text as a string
/// (`dense`).
fn parse_value(text: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_string()))
}

/// Whether two swept values are the same value: numbers by value (1 is 1.0), others exactly.
fn same(a: &toml::Value, b: &toml::Value) -> bool {
    let number = |v: &toml::Value| match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    };
    match (number(a), number(b)) {
        (Some(x), Some(y)) => x == y || (x - y).abs() <= 1e-12 * x.abs().max(y.abs()),
        _ => a == b,
    }
}

/// The indices of the job's runs that satisfy every condition.
///
/// # Errors
/// [`OnlyError::NotSwept`] for a key the job does not sweep, [`OnlyError::NoValue`] for a value
/// no run has: both list what the job offers.
pub fn select(job: &Job, only: &[Only]) -> Result<Vec<usize>, OnlyError> {
    for o in only {
        if !job.swept.contains(&o.key) {
            return Err(OnlyError::NotSwept {
                key: o.key.clone(),
                job: job.path.display().to_string(),
                swept: if job.swept.is_empty() {
                    "none".into()
                } else {
                    job.swept.join(", ")
                },
            });
        }
        let mut offered: Vec<&toml::Value> =
            job.runs.iter().filter_map(|r| r.key.get(&o.key)).collect();
        offered.dedup();
        for v in &o.values {
            if !offered.iter().any(|w| same(v, w)) {
                let mut values: Vec<String> = offered.iter().map(|w| w.to_string()).collect();
                values.sort();
                values.dedup();
                return Err(OnlyError::NoValue {
                    key: o.key.clone(),
                    value: v.to_string(),
                    job: job.path.display().to_string(),
                    values: values.join(", "),
                });
            }
        }
    }
    Ok((0..job.runs.len())
        .filter(|&i| {
            only.iter().all(|o| {
                job.runs[i]
                    .key
                    .get(&o.key)
                    .is_some_and(|w| o.values.iter().any(|v| same(v, w)))
            })
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// The shipped critical-state-small job: protocol × seed (1, 2) × p₀ (16, 64, 160, 320 kN/m).
    fn job() -> Job {
        let text = include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../jobs/critical-state-small.toml"
        ));
        super::super::parse(Path::new("jobs/critical-state-small.toml"), text).expect("job")
    }

    #[test]
    fn only_keeps_the_runs_with_the_values_given() {
        let job = job();
        assert_eq!(job.runs.len(), 16);
        let pick = |args: &[&str]| {
            let only: Vec<Only> = args.iter().map(|a| a.parse().expect("parses")).collect();
            select(&job, &only)
        };
        let one_seed = pick(&["scene.prepare.seed=1"]).expect("selects");
        assert_eq!(one_seed.len(), 8);
        let pair =
            pick(&["scene.prepare.seed=1", "scene.prepare.pressure=64000"]).expect("selects");
        assert_eq!(pair.len(), 2, "dense and loose");
        for &i in &pair {
            let key = &job.runs[i].key;
            assert_eq!(key["scene.prepare.seed"], toml::Value::Integer(1));
            assert_eq!(key["scene.prepare.pressure"], toml::Value::Float(64e3));
        }
        let loose = pick(&[
            "scene.prepare.protocol=loose",
            "scene.prepare.pressure=16e3,320e3",
        ])
        .expect("selects");
        assert_eq!(loose.len(), 4, "two seeds at two pressures");
        assert_eq!(
            pick(&["scene.prepare.protocol=\"dense\""])
                .expect("quoted")
                .len(),
            8
        );

        let err = pick(&["material.mu=0.5"]).expect_err("not swept");
        let text = err.to_string();
        assert!(
            text.contains("material.mu") && text.contains("scene.prepare.seed"),
            "{text}"
        );
        let err = pick(&["scene.prepare.seed=4"]).expect_err("no such seed");
        assert!(err.to_string().contains("the sweep has 1, 2"), "{err}");
        assert!("seed".parse::<Only>().is_err());
        assert!("=1".parse::<Only>().is_err());
    }
}
