//! The reports of `polydem accuracy`: `accuracy_reports` and `accuracy_rows`
//! (`migrations/0011_accuracy.sql`). Recording one touches no other table.

use super::{Store, StoreError};

/// A report as recorded: what was measured and what was chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct AccuracyRecord {
    /// The job file as given.
    pub job_path: String,
    /// The job's name (file stem).
    pub job_name: String,
    /// 1-based index of the run in the sweep's expansion.
    pub run_index: usize,
    /// That run's swept values (JSON object).
    pub swept: serde_json::Value,
    /// Simulated time of every setting (s).
    pub horizon: f64,
    /// t_c of two mean particles (s).
    pub contact_time: f64,
    /// Particles.
    pub particles: usize,
    /// Tolerance.
    pub tol: f64,
    /// Floor of the relative errors.
    pub floor: f64,
    /// The global reference setting, e.g. `gear5+geometric@0.002`.
    pub reference: String,
    /// The chosen (integrator, model, Δt/t_c), if any setting met the tolerance.
    pub chosen: Option<(String, String, f64)>,
}

/// One setting × observable.
#[derive(Debug, Clone, PartialEq)]
pub struct AccuracyRowRecord {
    /// Integrator name.
    pub integrator: String,
    /// Tangential model name.
    pub model: String,
    /// Δt/t_c as run.
    pub dt_over_tc: f64,
    /// Δt (s).
    pub dt: f64,
    /// Steps.
    pub steps: u64,
    /// Wall time (s).
    pub wall_seconds: f64,
    /// Particle-steps per second.
    pub particle_steps_per_s: f64,
    /// Observable name.
    pub observable: String,
    /// Run average or count, where it has one.
    pub value: Option<f64>,
    /// Error against the global reference.
    pub error: Option<f64>,
    /// Error against the same integrator × model at the smallest Δt.
    pub error_self: Option<f64>,
}

impl Store {
    /// Record an accuracy report and its rows in one transaction; returns the report's id.
    #[tracing::instrument(level = "debug", skip_all, fields(db = %self.path().display(), rows = rows.len()))]
    pub async fn record_accuracy(
        &self,
        report: &AccuracyRecord,
        rows: &[AccuracyRowRecord],
    ) -> Result<i64, StoreError> {
        let action = "recording the accuracy report";
        let err = |e| self.sql_error(action, e);
        let count = |what: &str, v: u64| {
            i64::try_from(v).map_err(|_| StoreError::Invalid {
                what: format!("{what} {v}"),
                reason: format!("it exceeds the largest value SQLite stores ({})", i64::MAX),
            })
        };
        let mut tx = self
            .inner
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(err)?;
        let (ci, cm, cf) = match &report.chosen {
            Some((i, m, f)) => (Some(i.as_str()), Some(m.as_str()), Some(*f)),
            None => (None, None, None),
        };
        let id: i64 = sqlx::query_scalar(
            "INSERT INTO accuracy_reports (job_path, job_name, run_index, swept, horizon, \
             contact_time, particles, tol, floor, reference, chosen_integrator, chosen_model, \
             chosen_dt_over_tc) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
        )
        .bind(&report.job_path)
        .bind(&report.job_name)
        .bind(count("run index", report.run_index as u64)?)
        .bind(report.swept.to_string())
        .bind(report.horizon)
        .bind(report.contact_time)
        .bind(count("particle count", report.particles as u64)?)
        .bind(report.tol)
        .bind(report.floor)
        .bind(&report.reference)
        .bind(ci)
        .bind(cm)
        .bind(cf)
        .fetch_one(&mut *tx)
        .await
        .map_err(err)?;
        for r in rows {
            sqlx::query(
                "INSERT INTO accuracy_rows (report_id, integrator, model, dt_over_tc, dt, steps, \
                 wall_seconds, particle_steps_per_s, observable, value, error, error_self) \
                 VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            )
            .bind(id)
            .bind(&r.integrator)
            .bind(&r.model)
            .bind(r.dt_over_tc)
            .bind(r.dt)
            .bind(count("step count", r.steps)?)
            .bind(r.wall_seconds)
            .bind(r.particle_steps_per_s)
            .bind(&r.observable)
            .bind(r.value)
            .bind(r.error)
            .bind(r.error_self)
            .execute(&mut *tx)
            .await
            .map_err(err)?;
        }
        tx.commit().await.map_err(err)?;
        Ok(id)
    }
}
