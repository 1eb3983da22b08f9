//! Job files: a TOML scene description plus optional sweep axes, checked completely before
//! anything runs (every error names the file, line, key and the allowed range) and expanded into
//! runs. Keys are documented in `docs/jobs.md`.

pub mod estimate;
pub mod locate;
pub mod only;
pub mod schema;
pub mod sweep;
pub mod validate;

use schema::RunSpec;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use validate::ExpandedRun;

/// Most runs one job may expand to.
pub const MAX_RUNS: usize = 1_000_000;

/// A job file that could not be accepted.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// The file cannot be read.
    #[error("{}: cannot read the job file: {cause}", path.display())]
    Io {
        /// File.
        path: PathBuf,
        /// Cause (in the message, not as a source: it would be printed twice).
        cause: std::io::Error,
    },
    /// A run's stored parameters do not parse (a database written by another polydem).
    #[error("run {run}: its stored parameters do not parse ({cause}); was the database written by another polydem version?")]
    Stored {
        /// The run.
        run: i64,
        /// Cause (in the message).
        cause: serde_json::Error,
    },
    /// A problem at a place in the file.
    #[error("{}:{line}: {message}", path.display())]
    At {
        /// File.
        path: PathBuf,
        /// 1-based line (0 when the place is unknown).
        line: usize,
        /// What is wrong, naming the key and the fix.
        message: String,
    },
}

/// The whole file as written: the run's sections, typed (so that unknown keys and wrong types
/// are reported with their place in the file), and the sweep as raw TOML.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JobFile {
    #[serde(default)]
    job: schema::JobSection,
    scene: polydem_model::experiment::SceneSpec,
    material: schema::MaterialSection,
    #[serde(default)]
    numerics: schema::NumericsSection,
    run: schema::RunSection,
    avalanches: Option<polydem_model::observer::avalanches::AvalancheConfig>,
    launcher: Option<schema::LauncherSection>,
    sweep: Option<toml::Table>,
}

impl JobFile {
    /// The run as written (before the sweep) and the sweep.
    fn split(self) -> (RunSpec, Option<toml::Table>) {
        let spec = RunSpec {
            job: self.job,
            scene: self.scene,
            material: self.material,
            numerics: self.numerics,
            run: self.run,
            avalanches: self.avalanches,
        };
        (spec, self.sweep)
    }
}

/// A parsed, checked and expanded job.
#[derive(Debug, Clone)]
pub struct Job {
    /// Job name: the file stem.
    pub name: String,
    /// The file.
    pub path: PathBuf,
    /// The file's text, stored with the job.
    pub text: String,
    /// FNV-1a hash of the text (hex): a changed file is a new job.
    pub content_hash: String,
    /// The runs of the sweep, in expansion order.
    pub runs: Vec<ExpandedRun>,
    /// Swept parameter paths, e.g. `scene.lambda`, in expansion order.
    pub swept: Vec<String>,
    /// `[launcher]`: how a batch system runs the runs (`polydem run --launcher slurm`).
    pub launcher: schema::LauncherSection,
}

impl crate::store::RunRow {
    /// The run's complete parameters, as stored in `runs.params` when its job was expanded.
    pub fn spec(&self) -> Result<RunSpec, JobError> {
        serde_json::from_str(&self.params_json).map_err(|cause| JobError::Stored {
            run: self.id,
            cause,
        })
    }
}

/// Read, check and expand a job file.
pub fn load(path: &Path) -> Result<Job, JobError> {
    let text = std::fs::read_to_string(path).map_err(|cause| JobError::Io {
        path: path.to_owned(),
        cause,
    })?;
    parse(path, &text)
}

/// Check and expand job text (`path` is used for names and messages).
pub fn parse(path: &Path, text: &str) -> Result<Job, JobError> {
    let at = |line: usize, message: String| JobError::At {
        path: path.to_owned(),
        line,
        message: message.replace('\n', " "),
    };
    // The typed parse reports unknown keys and wrong types with their place in the file.
    let file: JobFile = toml::from_str(text).map_err(|e| {
        let line = e.span().map_or(0, |s| locate::line_of(text, s.start));
        let (line, message) = locate::refine(text, line, e.message().trim());
        at(line, message)
    })?;
    let launcher = file.launcher.clone().unwrap_or_default();
    let (written, sweep) = file.split();
    let base = match toml::Value::try_from(&written) {
        Ok(toml::Value::Table(t)) => t,
        Ok(_) | Err(_) => return Err(at(0, "the job does not re-encode as TOML".into())),
    };
    let axes = sweep::axes(sweep.as_ref(), text).map_err(|(line, m)| at(line, m))?;
    let swept: Vec<String> = axes.iter().flat_map(|a| a.paths.iter().cloned()).collect();
    let count = axes
        .iter()
        .fold(1usize, |n, a| n.saturating_mul(a.points.len()));
    if count > MAX_RUNS {
        return Err(at(
            locate::key_line(text, "sweep"),
            format!("the sweep makes {count} runs; allowed: at most {MAX_RUNS} per job (split it into several jobs)"),
        ));
    }
    if count > 10_000 {
        tracing::info!("{}: checking the {count} runs of the sweep", path.display());
    }
    let mut runs = Vec::with_capacity(count);
    for combo in sweep::combinations(&axes) {
        let mut table = base.clone();
        let mut key = BTreeMap::new();
        for (p, value) in &combo {
            sweep::set(&mut table, p, value.clone())
                .map_err(|m| at(locate::sweep_line(text, p), m))?;
            key.insert(p.clone(), value.clone());
        }
        let spec = RunSpec::deserialize(toml::Value::Table(table)).map_err(|e| {
            // The swept value that breaks the file on its own is the one to point at.
            let culprit = combo
                .iter()
                .find(|(p, v)| {
                    let mut t = base.clone();
                    sweep::set(&mut t, p, v.clone()).is_err()
                        || RunSpec::deserialize(toml::Value::Table(t)).is_err()
                })
                .map(|(p, _)| p.as_str());
            let line = culprit.map_or(0, |p| locate::sweep_line(text, p));
            at(
                line,
                format!(
                    "with sweep values {}: {}",
                    sweep::describe(&key),
                    e.to_string().trim()
                ),
            )
        })?;
        let run = validate::expand(spec, key, text).map_err(|(line, m)| at(line, m))?;
        runs.push(run);
    }
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "job".into());
    Ok(Job {
        name,
        path: path.to_owned(),
        text: text.to_string(),
        content_hash: format!("{:016x}", polydem_engine::snapshot::fnv1a(text.as_bytes())),
        runs,
        swept,
        launcher,
    })
}
