//! `polydem export RUN [--format csv|json] [--out FILE]`: one run's time series with its
//! parameters, for tools that do not speak SQL.
//!
//! - CSV: a block of `# key = value` lines (run id, job name, status, progress, Δt, then every
//!   leaf of the run's parameters as a dotted key such as `material.mu`), a header row `step,…`
//!   and one row per sample.
//! - JSON: `{"run": {…}, "attempts": [{…}, …], "params": {…}, "columns": ["step", …],
//!   "samples": [[…], …]}`; the attempts carry the build and machine of each (see `status --run`).
//!
//! The columns are those of `samples` that are not NULL in at least one of the run's rows, so a
//! run shows what its experiment and observers measure and nothing else. Reals are written with
//! Rust's shortest round-trip formatting (parsing them gives back the stored `f64` bit for bit),
//! counts as integers. Rows are read page by page and written as they come, so a run of 10⁶
//! samples needs no more memory than one page. A closed pipe (`| head`) ends the export quietly
//! and successfully; `--out FILE` writes a temporary file beside FILE and renames it into place
//! only when the export is complete.

use crate::cli::{ExportArgs, ExportFormat, ExportWhat};
use crate::quantity::{Quantity, Sample};
use crate::store::{RunRow, Store, StoreError};
use anyhow::Context;
use serde::Serialize;
use serde_json::Value;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Samples read per query.
const PAGE: u32 = 10_000;

/// Export the run as the arguments say.
pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    if let Some(ExportWhat::Vtk(v)) = &args.what {
        return super::export_vtk::run(v);
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    runtime.block_on(async {
        let store = super::status::open(&args.db).await?;
        let result = export(&store, args).await;
        store.close().await;
        result
    })
}

/// Write `text` to stdout; a closed pipe is not an error (the reader has what it wanted).
pub(crate) fn print_quietly(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to stdout"),
        _ => Ok(()),
    }
}

/// Whether an error is, at its root, a write to a closed pipe.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

async fn export(store: &Store, args: &ExportArgs) -> anyhow::Result<()> {
    let db = &args.db;
    let run_id = args
        .run
        .context("say which run to export: polydem export RUN")?;
    let run = match store.run(run_id).await {
        Ok(run) => run,
        Err(StoreError::NotFound { .. }) => anyhow::bail!(
            "no run {} in {}; `polydem status --db {}` lists the runs",
            run_id,
            db.display(),
            db.display()
        ),
        Err(e) => return Err(e.into()),
    };
    let params: Value = serde_json::from_str(&run.params_json).with_context(|| {
        format!(
            "run {}: its stored parameters are not JSON (was the database edited outside \
             polydem?)",
            run.id
        )
    })?;
    let quantities = store.sampled_quantities(run.id).await?;
    let attempts = store.attempts(run.id).await?;
    let export = Export {
        store,
        run: &run,
        attempts: &attempts,
        params: &params,
        quantities: &quantities,
        format: args.format,
    };
    match &args.out {
        None => {
            let mut w = BufWriter::new(std::io::stdout().lock());
            let result = async {
                export.write(&mut w).await?;
                w.flush().context("writing to stdout")
            }
            .await;
            match result {
                Err(e) if is_broken_pipe(&e) => Ok(()),
                other => other,
            }
        }
        Some(path) => to_file(&export, path).await,
    }
}

/// Write to a temporary file beside `path`, then rename it into place: an export that fails
/// halfway leaves no partial file under the name asked for.
async fn to_file(export: &Export<'_>, path: &Path) -> anyhow::Result<()> {
    let name = path
        .file_name()
        .with_context(|| format!("--out {}: not a file name", path.display()))?;
    let tmp: PathBuf = path.with_file_name(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = async {
        let file =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut w = BufWriter::new(file);
        export.write(&mut w).await?;
        let file = w
            .into_inner()
            .map_err(|e| e.into_error())
            .with_context(|| format!("writing {}", tmp.display()))?;
        file.sync_all()
            .with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
    }
    .await;
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// The run as the JSON export's `run` object: the row without its parameters (they are the
/// `params` object, not an escaped string), with the swept values as an object.
#[derive(Serialize)]
struct RunInfo<'a> {
    id: i64,
    job_id: i64,
    job_name: &'a str,
    swept: Value,
    status: &'a str,
    attempts: u32,
    step: u64,
    total_steps: u64,
    last_checkpoint_step: Option<u64>,
    dt: Option<f64>,
    error: Option<&'a str>,
    updated_at: Option<&'a str>,
    cancelled_at: Option<&'a str>,
}

impl<'a> RunInfo<'a> {
    fn of(r: &'a RunRow) -> Self {
        Self {
            id: r.id,
            job_id: r.job_id,
            job_name: &r.job_name,
            swept: serde_json::from_str(&r.run_key).unwrap_or(Value::String(r.run_key.clone())),
            status: r.status.as_str(),
            attempts: r.attempts,
            step: r.step,
            total_steps: r.total_steps,
            last_checkpoint_step: r.last_checkpoint_step,
            dt: r.dt,
            error: r.error.as_deref(),
            updated_at: r.updated_at.as_deref(),
            cancelled_at: r.cancelled_at.as_deref(),
        }
    }
}

/// One export in progress.
struct Export<'a> {
    store: &'a Store,
    run: &'a RunRow,
    attempts: &'a [crate::store::AttemptRow],
    params: &'a Value,
    quantities: &'a [Quantity],
    format: ExportFormat,
}

impl Export<'_> {
    /// Header, then the samples page by page, then the trailer.
    async fn write(&self, w: &mut dyn Write) -> anyhow::Result<()> {
        let io = |e: std::io::Error| anyhow::Error::new(e).context("writing the export");
        match self.format {
            ExportFormat::Csv => self.csv_header(w).map_err(io)?,
            ExportFormat::Json => self.json_header(w)?,
        }
        let mut after = None;
        let mut first = true;
        loop {
            let page = self
                .store
                .samples_page(self.run.id, after, self.quantities, PAGE)
                .await?;
            for s in &page {
                match self.format {
                    ExportFormat::Csv => self.csv_row(w, s),
                    ExportFormat::Json => self.json_row(w, s, first),
                }
                .map_err(io)?;
                first = false;
            }
            match page.last() {
                Some(last) if page.len() == PAGE as usize => after = Some(last.step),
                _ => break,
            }
        }
        if self.format == ExportFormat::Json {
            w.write_all(if first { b"]}\n" } else { b"\n]}\n" })
                .map_err(io)?;
        }
        Ok(())
    }

    fn csv_header(&self, w: &mut dyn Write) -> std::io::Result<()> {
        let r = self.run;
        writeln!(w, "# run_id = {}", r.id)?;
        writeln!(w, "# job_name = {}", one_line(&r.job_name))?;
        writeln!(w, "# status = {}", r.status)?;
        if let Some(at) = &r.cancelled_at {
            writeln!(w, "# cancelled_at = {at}")?;
        }
        writeln!(w, "# step = {}", r.step)?;
        writeln!(w, "# total_steps = {}", r.total_steps)?;
        match r.dt {
            Some(dt) => writeln!(w, "# dt = {dt}")?,
            None => writeln!(w, "# dt =")?,
        }
        for a in self.attempts {
            writeln!(w, "# attempt.{} = {}", a.attempt, a.describe())?;
            if let Some(t) = &a.time_use {
                writeln!(w, "# attempt.{}.time = {t}", a.attempt)?;
            }
        }
        let mut leaves = Vec::new();
        flatten("", self.params, &mut leaves);
        for (key, value) in leaves {
            writeln!(w, "# {key} = {value}")?;
        }
        write!(w, "step")?;
        for q in self.quantities {
            write!(w, ",{}", q.column())?;
        }
        writeln!(w)
    }

    fn csv_row(&self, w: &mut dyn Write, s: &Sample) -> std::io::Result<()> {
        write!(w, "{}", s.step)?;
        for &q in self.quantities {
            w.write_all(b",")?;
            if let Some(v) = s.get(q) {
                write_value(w, q, v, "")?;
            }
        }
        writeln!(w)
    }

    fn json_header(&self, w: &mut dyn Write) -> anyhow::Result<()> {
        let columns: Vec<&str> = std::iter::once("step")
            .chain(self.quantities.iter().map(|q| q.column()))
            .collect();
        let text = format!(
            "{{\"run\": {},\n\"attempts\": {},\n\"params\": {},\n\"columns\": {},\n\"samples\": [",
            serde_json::to_string(&RunInfo::of(self.run))?,
            serde_json::to_string(self.attempts)?,
            serde_json::to_string(self.params)?,
            serde_json::to_string(&columns)?
        );
        w.write_all(text.as_bytes()).context("writing the export")
    }

    fn json_row(&self, w: &mut dyn Write, s: &Sample, first: bool) -> std::io::Result<()> {
        w.write_all(if first { b"\n[" } else { b",\n[" })?;
        write!(w, "{}", s.step)?;
        for &q in self.quantities {
            w.write_all(b",")?;
            match s.get(q) {
                Some(v) => write_value(w, q, v, "null")?,
                None => w.write_all(b"null")?,
            }
        }
        w.write_all(b"]")
    }
}

/// A value as its shortest round-trip text: counts as integers, reals with `{}` (which parses
/// back to the same `f64`); `non_finite` for NaN or ±∞ (the store refuses them, so never).
fn write_value(w: &mut dyn Write, q: Quantity, v: f64, non_finite: &str) -> std::io::Result<()> {
    if !v.is_finite() {
        w.write_all(non_finite.as_bytes())
    } else if q.is_integer() {
        // Counts are stored as SQLite INTEGERs and read back exactly (far below 2^53).
        write!(w, "{}", v as i64)
    } else {
        write!(w, "{v}")
    }
}

/// The leaves of a JSON document as `(dotted.key, text)`: strings bare (JSON-quoted if they
/// would not survive on one line), numbers, booleans and null as JSON, arrays and empty objects
/// as compact JSON.
fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, String)>) {
    match v {
        Value::Object(map) if !map.is_empty() => {
            for (k, child) in map {
                let key = if prefix.is_empty() {
                    one_line(k)
                } else {
                    format!("{prefix}.{}", one_line(k))
                };
                flatten(&key, child, out);
            }
        }
        Value::String(s) => out.push((prefix.to_string(), one_line(s))),
        other => out.push((prefix.to_string(), other.to_string())),
    }
}

/// Text for one `# key = value` line: as is when that is unambiguous, else JSON-quoted
/// (control characters, surrounding blanks, empty, or already starting with a quote).
fn one_line(s: &str) -> String {
    let plain =
        !s.is_empty() && !s.chars().any(char::is_control) && s.trim() == s && !s.starts_with('"');
    if plain {
        s.to_string()
    } else {
        Value::String(s.to_string()).to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn params_flatten_to_dotted_leaves() {
        let mut out = Vec::new();
        flatten(
            "",
            &json!({"scene": {"kind": "slow_shear", "nx": 16, "lambda": 2.3},
                    "run": {"observers": ["kinetic_energy_peak"], "time": null},
                    "job": {"description": "two\nlines", "empty": {}}}),
            &mut out,
        );
        let text: Vec<String> = out.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        assert_eq!(
            text,
            [
                "job.description = \"two\\nlines\"",
                "job.empty = {}",
                "run.observers = [\"kinetic_energy_peak\"]",
                "run.time = null",
                "scene.kind = slow_shear",
                "scene.lambda = 2.3",
                "scene.nx = 16",
            ]
        );
    }

    #[test]
    fn values_round_trip_exactly() {
        for v in [
            0.1 + 0.2,
            1e-300,
            -0.0,
            5e-324,
            1.7976931348623157e308,
            1.0 / 3.0,
        ] {
            let mut buf = Vec::new();
            write_value(&mut buf, Quantity::Strain, v, "").unwrap();
            let back: f64 = String::from_utf8(buf).unwrap().parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v}");
        }
        let mut buf = Vec::new();
        write_value(&mut buf, Quantity::Contacts, 412.0, "").unwrap();
        assert_eq!(buf, b"412");
    }
}
