//! Progress display: an overall bar and one bar per active run on a terminal; plain log lines
//! otherwise.

use crate::store::RunRow;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// The session's progress view.
pub struct Progress {
    multi: Option<MultiProgress>,
    overall: Option<ProgressBar>,
    bars: BTreeMap<i64, ProgressBar>,
    labels: BTreeMap<i64, String>,
    measure: BTreeMap<i64, Measure>,
    last_log: BTreeMap<i64, Instant>,
    started: BTreeMap<i64, (Instant, u64)>,
}

/// What a run's progress is measured in: its experiment's own terms at a given step.
struct Measure {
    scene: polydem_model::experiment::SceneSpec,
    dt: f64,
}

impl Measure {
    fn of(r: &RunRow) -> Option<Self> {
        Some(Self {
            scene: r.spec().ok()?.scene,
            dt: r.dt?,
        })
    }

    fn at(&self, step: u64) -> String {
        self.scene.experiment().progress(step, self.dt)
    }
}

fn label(r: &RunRow) -> String {
    let key: BTreeMap<String, serde_json::Value> =
        serde_json::from_str(&r.run_key).unwrap_or_default();
    let parts: Vec<String> = key
        .iter()
        .map(|(k, v)| format!("{}={}", k.rsplit('.').next().unwrap_or(k), v))
        .collect();
    if parts.is_empty() {
        format!("run {}", r.id)
    } else {
        format!("run {} {}", r.id, parts.join(" "))
    }
}

impl Progress {
    /// A view of `runs`.
    pub fn new(runs: Vec<RunRow>) -> Self {
        let tty = std::io::stderr().is_terminal();
        let (multi, overall) = if tty {
            let m = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
            let o = m.add(ProgressBar::new(runs.len() as u64));
            o.set_style(
                ProgressStyle::with_template("{prefix:>24} [{bar:30}] {pos}/{len} runs, {elapsed}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            o.set_prefix("overall");
            o.enable_steady_tick(Duration::from_secs(1));
            (Some(m), Some(o))
        } else {
            (None, None)
        };
        Self {
            multi,
            overall,
            bars: BTreeMap::new(),
            labels: runs.iter().map(|r| (r.id, label(r))).collect(),
            measure: runs
                .iter()
                .filter_map(|r| Some((r.id, Measure::of(r)?)))
                .collect(),
            last_log: BTreeMap::new(),
            started: BTreeMap::new(),
        }
    }

    /// A worker started on run `id`.
    pub fn started(&mut self, id: i64) {
        self.started.insert(id, (Instant::now(), u64::MAX));
        let name = self
            .labels
            .get(&id)
            .cloned()
            .unwrap_or_else(|| format!("run {id}"));
        if let Some(m) = &self.multi {
            let b = m.add(ProgressBar::new(1));
            b.set_style(
                ProgressStyle::with_template(
                    "{prefix:>24} [{bar:30}] {pos}/{len} steps, {msg}, {rate}, ETA {eta}",
                )
                .map(|s| {
                    s.with_key(
                        "rate",
                        |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                            let _ = write!(w, "{:.0} steps/s", state.per_sec());
                        },
                    )
                })
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b.set_prefix(name);
            self.bars.insert(id, b);
        } else {
            tracing::info!("{name}: started");
        }
    }

    /// Latest state of an active run.
    pub fn update(&mut self, r: &RunRow) {
        let entry = self.started.entry(r.id).or_insert((Instant::now(), r.step));
        if entry.1 == u64::MAX {
            entry.1 = r.step;
        }
        let gamma = self
            .measure
            .get(&r.id)
            .map(|m| m.at(r.step))
            .unwrap_or_default();
        if let Some(b) = self.bars.get(&r.id) {
            b.set_length(r.total_steps);
            b.set_position(r.step);
            b.set_message(gamma.clone());
        }
        let last = self.last_log.entry(r.id).or_insert_with(Instant::now);
        if self.multi.is_none() && last.elapsed() >= Duration::from_secs(10) {
            *last = Instant::now();
            let (t0, s0) = self.started[&r.id];
            let rate = (r.step.saturating_sub(s0)) as f64 / t0.elapsed().as_secs_f64().max(1e-9);
            let eta = if rate > 0.0 {
                (r.total_steps - r.step.min(r.total_steps)) as f64 / rate
            } else {
                f64::INFINITY
            };
            tracing::info!(
                "{}: step {}/{} ({:.1}%) {gamma}, {:.0} steps/s, ETA {:.0} s",
                self.labels.get(&r.id).map_or("", |s| s.as_str()),
                r.step,
                r.total_steps,
                100.0 * r.step as f64 / r.total_steps.max(1) as f64,
                rate,
                eta
            );
        }
    }

    /// A run left the active set.
    pub fn finished(&mut self, r: &RunRow) {
        if let Some(b) = self.bars.remove(&r.id) {
            b.finish_and_clear();
        }
        if let Some(o) = &self.overall {
            o.inc(1);
        }
        let line = format!(
            "{}: {} at step {}/{}",
            self.labels.get(&r.id).map_or("", |s| s.as_str()),
            r.status.as_str(),
            r.step,
            r.total_steps
        );
        match &self.multi {
            Some(m) => {
                let _ = m.println(line);
            }
            None => tracing::info!("{line}"),
        }
    }

    /// Remove the bars.
    pub fn clear(&mut self) {
        for b in self.bars.values() {
            b.finish_and_clear();
        }
        if let Some(o) = &self.overall {
            o.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::RunStatus;

    /// A run whose Δt is given as a fraction of t_c shows its strain: progress is measured with
    /// the resolved Δt stored with the run, not with the raw `numerics.dt` key.
    #[test]
    fn progress_uses_the_resolved_time_step() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../jobs/smoke-sweep.toml"
        ))
        .expect("smoke job")
        .replace("dt = 0.005", "dt_over_tc = 0.026");
        let job = crate::job::parse(std::path::Path::new("smoke.toml"), &text).expect("job");
        let run = &job.runs[0];
        assert!(run.spec.numerics.dt.is_none());
        let row = RunRow {
            id: 1,
            job_id: 1,
            job_name: "smoke".into(),
            run_key: "{}".into(),
            params_json: serde_json::to_string(&run.spec).expect("json"),
            status: RunStatus::Running,
            attempts: 1,
            total_steps: run.total_steps,
            step: 1000,
            last_checkpoint_step: None,
            error: None,
            worker_pid: None,
            updated_at: None,
            dt: Some(run.dt),
            started_at: None,
            attempt_started_at: None,
            attempt_start_step: None,
            cancelled_at: None,
            launcher_job: None,
        };
        let m = Measure::of(&row).expect("a progress measure");
        let gamma = 5.0e-4 * run.dt * 1000.0;
        assert_eq!(m.at(1000), format!("γ = {gamma:.3e}"));
        assert!((run.dt / run.contact_time - 0.026).abs() < 1e-12);
    }
}
