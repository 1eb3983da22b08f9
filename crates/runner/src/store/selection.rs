//! What the analyses and reports read: typed rows of the `catalogue` and `packing_runs` views
//! under a user's `--where` condition, the samples of the selected runs, and a slow-shear run's
//! boundary signal.
//!
//! A condition is the user's SQL, spliced into the query as `polydem query` runs SQL: on the
//! read-only connection ([`Store::query_each`]), so it can read anything and write nothing. It
//! must be one expression ([`where_clause`]): no statement may follow it, and its parentheses
//! may not close the query's. Every other value is bound. Rows are read by column name.

use super::{Store, StoreError};
use serde_json::Value;
use sqlx::Row;

/// `WHERE (condition)` for a user's `--where` text, or `WHERE (1)` without one. The text must
/// be one SQL expression: outside its string literals, quoted names and comments it may not
/// hold a `;` (a statement after it) nor a `)` closing more than it opened, and it may not be
/// empty. A comment runs to its line's end, so the closing parenthesis goes on a line of its own.
pub fn where_clause(condition: Option<&str>) -> Result<String, StoreError> {
    let Some(text) = condition else {
        return Ok("WHERE (1)".into());
    };
    let invalid = |reason: String| StoreError::Invalid {
        what: format!("--where {text:?}"),
        reason,
    };
    if text.trim().is_empty() {
        return Err(invalid(
            "the condition is empty; leave --where out to select everything".into(),
        ));
    }
    let chars: Vec<char> = text.chars().collect();
    let mut depth = 0i64;
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let close = match c {
            '\'' | '"' | '`' => Some(c),
            '[' => Some(']'),
            _ => None,
        };
        if let Some(close) = close {
            // A quoted string or name; a doubled quote inside it is the quote itself.
            i += 1;
            while i < chars.len() {
                if chars[i] == close {
                    if close != ']' && chars.get(i + 1) == Some(&close) {
                        i += 2;
                        continue;
                    }
                    break;
                }
                i += 1;
            }
        } else if c == '-' && chars.get(i + 1) == Some(&'-') {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && chars.get(i + 1) == Some(&'*') {
            i += 2;
            while i < chars.len() && !(chars[i] == '*' && chars.get(i + 1) == Some(&'/')) {
                i += 1;
            }
            i += 1;
        } else if c == ';' {
            return Err(invalid(format!(
                "one SQL expression only: a ';' at character {} would start another statement",
                i + 1
            )));
        } else if c == '(' {
            depth += 1;
        } else if c == ')' {
            depth -= 1;
            if depth < 0 {
                return Err(invalid(format!(
                    "one SQL expression only: the ')' at character {} closes a parenthesis it did not open",
                    i + 1
                )));
            }
        }
        i += 1;
    }
    Ok(format!("WHERE (\n{text}\n)"))
}

/// One sample of a slow-shear run as the avalanche analyses read it (NULL → NaN).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShearSample {
    /// The step.
    pub step: u64,
    /// Simulated time (s).
    pub time: f64,
    /// Shear strain γ.
    pub strain: f64,
    /// Kinetic energy of the free particles (J).
    pub kinetic_energy: f64,
    /// Elastic energy stored at the contacts (J).
    pub stored_energy: f64,
    /// Fraction of sliding contacts n_s.
    pub sliding_fraction: f64,
    /// Shear force F_s on the driven layer (N).
    pub shear_force: f64,
    /// Normal force F_n on the driven layer (N).
    pub normal_force: f64,
}

/// One avalanche of the `catalogue` view, as the catalogue analyses read it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelectedEvent {
    /// Its run.
    pub run_id: i64,
    /// Simulated time at its start (s).
    pub start_time: f64,
    /// E_r (J, thesis Eq. 5.2).
    pub released_energy: f64,
    /// Shear strain at its start.
    pub start_strain: f64,
}

/// One run of the `packing_runs` view (biaxial tests and shear cells): its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SelectedPackingRun {
    /// The run.
    pub run_id: i64,
    /// The experiment's kind (`biaxial`, `shear_cell`).
    pub kind: Option<String>,
    /// The confining pressure p₀ (N/m).
    pub p0: Option<f64>,
    /// Where p₀ came from (`parameter`, `measured`).
    pub p0_source: Option<String>,
    /// The friction coefficient μ.
    pub mu: Option<f64>,
    /// The preparation protocol (`dense`, `loose`).
    pub protocol: Option<String>,
    /// The aspect ratio λ the grains were stretched to.
    pub lambda: Option<f64>,
    /// The axis they were stretched along (`V` vertical, `H` horizontal).
    pub axis: Option<String>,
    /// Whether they were turned at random before the compression.
    pub random_rotation: Option<bool>,
    /// The seed of the sample's tessellation.
    pub seed: Option<i64>,
    /// The number of grains N (nx × ny of the tiling).
    pub grains: Option<i64>,
    /// A biaxial test's loading: `strain` or `stress` (Eq. 3.4–3.5).
    pub control: Option<String>,
    /// A stress-controlled test's amplitude Δσ (Eq. 3.4).
    pub delta_sigma: Option<f64>,
    /// The job that first recorded the run.
    pub job: Option<String>,
    /// The run's status.
    pub status: Option<String>,
}

/// One sample of a packing's test phase, the columns the packing analyses read (NULL → `None`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PackingSample {
    /// Its run.
    pub run_id: i64,
    /// The experiment's strain.
    pub strain: Option<f64>,
    /// Void ratio e.
    pub void_ratio: Option<f64>,
    /// Mean stress p′ (N/m).
    pub mean_stress: Option<f64>,
    /// Deviatoric stress q (N/m).
    pub deviatoric_stress: Option<f64>,
    /// sin φ.
    pub sin_phi: Option<f64>,
    /// Coordination number Z.
    pub coordination: Option<f64>,
    /// Fabric tensor F_xx.
    pub fabric_xx: Option<f64>,
    /// Fabric tensor F_yy.
    pub fabric_yy: Option<f64>,
    /// Fabric tensor F_xy.
    pub fabric_xy: Option<f64>,
    /// Major principal stress σ₁ (N/m).
    pub sigma_1: Option<f64>,
    /// Minor principal stress σ₂ (N/m).
    pub sigma_2: Option<f64>,
    /// The protocol phase (`None` for an experiment with one phase).
    pub phase: Option<i64>,
    /// Mean inertia tensor I_xx (kg m²).
    pub inertia_xx: Option<f64>,
    /// Mean inertia tensor I_yy (kg m²).
    pub inertia_yy: Option<f64>,
    /// Mean inertia tensor I_xy (kg m²).
    pub inertia_xy: Option<f64>,
    /// Major principal direction θ_F of the fabric (°).
    pub fabric_angle: Option<f64>,
    /// The contact-vector fabric ⟨F^l⟩_xx (the thesis's l^c).
    pub fabric_l_xx: Option<f64>,
    /// ⟨F^l⟩_yy.
    pub fabric_l_yy: Option<f64>,
    /// ⟨F^l⟩_xy.
    pub fabric_l_xy: Option<f64>,
    /// Major principal direction of ⟨F^l⟩ (°).
    pub fabric_l_angle: Option<f64>,
    /// Long-axis direction θ_I of the mean inertia tensor (°).
    pub inertia_angle: Option<f64>,
    /// Major principal direction θ_σ of the stress (°).
    pub stress_angle: Option<f64>,
    /// Mean accumulated rotation ⟨Θ⟩ (rad).
    pub rotation_mean: Option<f64>,
    /// Shear force F_s on the driven layer (N).
    pub shear_force: Option<f64>,
    /// Normal force F_n on the driven layer (N).
    pub normal_force: Option<f64>,
    /// Time t (s).
    pub time: Option<f64>,
    /// Fraction of sliding contacts n_s = N_s/N_c.
    pub sliding_fraction: Option<f64>,
    /// Axial strain ε₁.
    pub strain_1: Option<f64>,
    /// Lateral strain ε₂.
    pub strain_2: Option<f64>,
}

/// One recorded peak of the kinetic-energy envelope of a relaxation run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvelopePoint {
    /// Its run.
    pub run_id: i64,
    /// The step of the peak.
    pub step: u64,
    /// Its time (s).
    pub time: f64,
    /// E_k at the peak (J).
    pub kinetic_energy: f64,
}

/// A result row read by column name.
struct Named<'a> {
    columns: &'a [String],
    row: &'a [Value],
}

impl Named<'_> {
    fn get(&self, name: &str) -> &Value {
        self.columns
            .iter()
            .position(|c| c == name)
            .and_then(|i| self.row.get(i))
            .unwrap_or(&Value::Null)
    }

    fn real(&self, name: &str) -> Option<f64> {
        self.get(name).as_f64()
    }

    fn text(&self, name: &str) -> Option<String> {
        self.get(name).as_str().map(str::to_string)
    }

    /// An integer, or a real with an integer value (json_extract of a product may be either).
    fn integer(&self, name: &str) -> Option<i64> {
        let v = self.get(name);
        v.as_i64()
            .or_else(|| v.as_f64().filter(|x| x.fract() == 0.0).map(|x| x as i64))
    }
}

impl Store {
    /// Run `sql` on the read-only connection and read each row by name with `read`, given its
    /// `run_id` (a row without one is [`StoreError::Corrupt`], naming `what`).
    async fn rows_of_runs<T>(
        &self,
        sql: &str,
        what: &str,
        read: impl Fn(&Named<'_>, i64) -> T,
    ) -> Result<Vec<T>, StoreError> {
        let (columns, rows) = self.query(sql).await?;
        rows.iter()
            .map(|row| {
                let r = Named {
                    columns: &columns,
                    row,
                };
                let run_id = r
                    .get("run_id")
                    .as_i64()
                    .ok_or_else(|| self.corrupt(what, format!("{row:?} has no run_id")))?;
                Ok(read(&r, run_id))
            })
            .collect()
    }

    /// The avalanches of the `catalogue` view that satisfy `condition` (all if `None`), by
    /// run and in time order.
    ///
    /// # Errors
    /// The user's SQL error or write refusal as [`Store::query_each`];
    /// [`StoreError::Corrupt`] for an event without a run, time, energy or strain.
    pub async fn selected_events(
        &self,
        condition: Option<&str>,
    ) -> Result<Vec<SelectedEvent>, StoreError> {
        let sql = format!(
            "SELECT run_id, start_time, released_energy, start_strain FROM catalogue {} \
             ORDER BY run_id, start_step",
            where_clause(condition)?
        );
        let (columns, rows) = self.query(&sql).await?;
        rows.iter()
            .map(|row| {
                let r = Named {
                    columns: &columns,
                    row,
                };
                match (
                    r.get("run_id").as_i64(),
                    r.real("start_time"),
                    r.real("released_energy"),
                    r.real("start_strain"),
                ) {
                    (Some(run_id), Some(start_time), Some(released_energy), Some(start_strain)) => {
                        Ok(SelectedEvent {
                            run_id,
                            start_time,
                            released_energy,
                            start_strain,
                        })
                    }
                    _ => Err(self.corrupt("an avalanches row", format!("{row:?} has a NULL"))),
                }
            })
            .collect()
    }

    /// The runs of the `packing_runs` view that satisfy `condition` (all if `None`), by id.
    ///
    /// # Errors
    /// As [`Store::selected_events`].
    pub async fn selected_packing_runs(
        &self,
        condition: Option<&str>,
    ) -> Result<Vec<SelectedPackingRun>, StoreError> {
        let sql = format!(
            "SELECT run_id, kind, p0, p0_source, mu, protocol, lambda, axis, random_rotation, \
             seed, grains, control, delta_sigma, job, status \
             FROM packing_runs {} \
             ORDER BY run_id",
            where_clause(condition)?
        );
        self.rows_of_runs(&sql, "a packing_runs row", |r, run_id| SelectedPackingRun {
            run_id,
            kind: r.text("kind"),
            p0: r.real("p0"),
            p0_source: r.text("p0_source"),
            mu: r.real("mu"),
            protocol: r.text("protocol"),
            lambda: r.real("lambda"),
            axis: r.text("axis"),
            random_rotation: r.integer("random_rotation").map(|v| v != 0),
            seed: r.integer("seed"),
            grains: r.integer("grains"),
            control: r.text("control"),
            delta_sigma: r.real("delta_sigma"),
            job: r.text("job"),
            status: r.text("status"),
        })
        .await
    }

    /// The samples of `runs` in protocol phase `phase` or without a phase, by run and step.
    ///
    /// # Errors
    /// [`StoreError::Sql`] if the samples cannot be read.
    pub async fn packing_samples(
        &self,
        runs: &[i64],
        phase: i64,
    ) -> Result<Vec<PackingSample>, StoreError> {
        // Integers formatted by Rust: nothing of the user's reaches this text.
        let ids: Vec<String> = runs.iter().map(i64::to_string).collect();
        let sql = format!(
            "SELECT run_id, strain, void_ratio, mean_stress, deviatoric_stress, sin_phi, \
             coordination, fabric_xx, fabric_yy, fabric_xy, sigma_1, sigma_2, phase, inertia_xx, \
             inertia_yy, inertia_xy, fabric_angle, inertia_angle, stress_angle, rotation_mean, \
             shear_force, normal_force, fabric_l_xx, fabric_l_yy, fabric_l_xy, fabric_l_angle, \
             time, sliding_fraction, strain_1, strain_2 \
             FROM samples \
             WHERE run_id IN ({}) AND (phase IS NULL OR phase = {phase}) ORDER BY run_id, step",
            ids.join(", ")
        );
        self.rows_of_runs(&sql, "a samples row", |r, run_id| PackingSample {
            run_id,
            strain: r.real("strain"),
            void_ratio: r.real("void_ratio"),
            mean_stress: r.real("mean_stress"),
            deviatoric_stress: r.real("deviatoric_stress"),
            sin_phi: r.real("sin_phi"),
            coordination: r.real("coordination"),
            fabric_xx: r.real("fabric_xx"),
            fabric_yy: r.real("fabric_yy"),
            fabric_xy: r.real("fabric_xy"),
            sigma_1: r.real("sigma_1"),
            sigma_2: r.real("sigma_2"),
            phase: r.integer("phase"),
            inertia_xx: r.real("inertia_xx"),
            inertia_yy: r.real("inertia_yy"),
            inertia_xy: r.real("inertia_xy"),
            fabric_angle: r.real("fabric_angle"),
            fabric_l_xx: r.real("fabric_l_xx"),
            fabric_l_yy: r.real("fabric_l_yy"),
            fabric_l_xy: r.real("fabric_l_xy"),
            fabric_l_angle: r.real("fabric_l_angle"),
            inertia_angle: r.real("inertia_angle"),
            stress_angle: r.real("stress_angle"),
            rotation_mean: r.real("rotation_mean"),
            shear_force: r.real("shear_force"),
            normal_force: r.real("normal_force"),
            time: r.real("time"),
            sliding_fraction: r.real("sliding_fraction"),
            strain_1: r.real("strain_1"),
            strain_2: r.real("strain_2"),
        })
        .await
    }

    /// The slow-shear runs that have an avalanche detector, by id: of the job called `job`
    /// (any of its versions), or of every job for `None`.
    pub async fn avalanche_runs(&self, job: Option<&str>) -> Result<Vec<i64>, StoreError> {
        let sql = "SELECT r.id FROM runs r \
                   WHERE json_extract(r.params, '$.scene.kind') = 'slow_shear' \
                   AND json_extract(r.params, '$.avalanches') IS NOT NULL \
                   AND (?1 IS NULL OR r.id IN (SELECT jr.run_id FROM job_runs jr \
                        JOIN jobs j ON j.id = jr.job_id WHERE j.name = ?1)) \
                   ORDER BY r.id";
        sqlx::query_scalar(sql)
            .bind(job)
            .fetch_all(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error("listing the slow-shear runs with avalanches", e))
    }

    /// Seconds from a run's first start to its last update (its wall time if it is done).
    pub async fn wall_seconds(&self, run_id: i64) -> Result<Option<f64>, StoreError> {
        sqlx::query_scalar(
            "SELECT (julianday(updated_at) - julianday(started_at)) * 86400.0 FROM runs \
             WHERE id = ?",
        )
        .bind(run_id)
        .fetch_optional(&self.inner.pool)
        .await
        .map(Option::flatten)
        .map_err(|e| self.sql_error(format!("reading run {run_id}'s wall time"), e))
    }

    /// A slow-shear run's samples, by step: energies, sliding and the boundary forces.
    pub async fn shear_signal(&self, run_id: i64) -> Result<Vec<ShearSample>, StoreError> {
        let what = || format!("reading run {run_id}'s samples");
        let rows = sqlx::query(
            "SELECT step, time, strain, kinetic_energy, stored_energy, sliding_fraction, \
             shear_force, normal_force FROM samples WHERE run_id = ? ORDER BY step",
        )
        .bind(run_id)
        .fetch_all(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(what(), e))?;
        rows.iter()
            .map(|r| {
                let real = |name: &str| -> Result<f64, sqlx::Error> {
                    Ok(r.try_get::<Option<f64>, _>(name)?.unwrap_or(f64::NAN))
                };
                let step: i64 = r.try_get("step")?;
                Ok(ShearSample {
                    step: u64::try_from(step).unwrap_or(0),
                    time: real("time")?,
                    strain: real("strain")?,
                    kinetic_energy: real("kinetic_energy")?,
                    stored_energy: real("stored_energy")?,
                    sliding_fraction: real("sliding_fraction")?,
                    shear_force: real("shear_force")?,
                    normal_force: real("normal_force")?,
                })
            })
            .collect::<Result<_, sqlx::Error>>()
            .map_err(|e| self.sql_error(what(), e))
    }

    /// The runs of the `relaxation_runs` view that satisfy `condition` (all if `None`), by id:
    /// each row its columns by name, with the values as SQLite holds them (the view's
    /// parameters are JSON-extracted, so a column's type varies with the job file).
    ///
    /// # Errors
    /// As [`Store::selected_events`].
    pub async fn selected_relaxation_runs(
        &self,
        condition: Option<&str>,
    ) -> Result<Vec<serde_json::Map<String, Value>>, StoreError> {
        let sql = format!(
            "SELECT * FROM relaxation_runs {} ORDER BY run_id",
            where_clause(condition)?
        );
        let (columns, rows) = self.query(&sql).await?;
        Ok(rows
            .into_iter()
            .map(|row| columns.iter().cloned().zip(row).collect())
            .collect())
    }

    /// The recorded envelope peaks of E_k of `runs` (the relaxation test, thesis Sec. 6.2), by
    /// run and step.
    pub async fn envelopes(&self, runs: &[i64]) -> Result<Vec<EnvelopePoint>, StoreError> {
        let mut out = Vec::new();
        for &run_id in runs {
            let rows = sqlx::query(
                "SELECT step, time, kinetic_energy FROM envelope WHERE run_id = ? ORDER BY step",
            )
            .bind(run_id)
            .fetch_all(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error(format!("reading run {run_id}'s envelope"), e))?;
            for r in rows {
                let read = || -> Result<EnvelopePoint, sqlx::Error> {
                    let step: i64 = r.try_get("step")?;
                    Ok(EnvelopePoint {
                        run_id,
                        step: u64::try_from(step).unwrap_or(0),
                        time: r.try_get("time")?,
                        kinetic_energy: r.try_get("kinetic_energy")?,
                    })
                };
                out.push(
                    read().map_err(|e| {
                        self.sql_error(format!("reading run {run_id}'s envelope"), e)
                    })?,
                );
            }
        }
        Ok(out)
    }

    /// Steps and engine seconds (the step's contacts, neighbours, integration and boundaries,
    /// `attempts.time_use`) of each of `runs`, summed over its timed attempts; a run without
    /// one is left out.
    pub async fn engine_time(&self, runs: &[i64]) -> Result<Vec<EngineTime>, StoreError> {
        let mut out = Vec::new();
        for &run_id in runs {
            let rows = sqlx::query(
                "SELECT time_use FROM attempts WHERE run_id = ? AND time_use IS NOT NULL \
                 ORDER BY attempt",
            )
            .bind(run_id)
            .fetch_all(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error(format!("reading run {run_id}'s time use"), e))?;
            let mut sum = EngineTime {
                run_id,
                steps: 0,
                seconds: 0.0,
                wall_seconds: 0.0,
            };
            for r in rows {
                let json: String = r
                    .try_get("time_use")
                    .map_err(|e| self.sql_error(format!("reading run {run_id}'s time use"), e))?;
                if let Ok(t) = serde_json::from_str::<crate::time_use::TimeReport>(&json) {
                    sum.steps += t.steps;
                    sum.seconds += t.wall_seconds * t.engine();
                    sum.wall_seconds += t.wall_seconds;
                }
            }
            if sum.steps > 0 {
                out.push(sum);
            }
        }
        Ok(out)
    }
}

/// The engine's share of a run's recorded wall time ([`Store::engine_time`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineTime {
    /// The run.
    pub run_id: i64,
    /// Steps timed.
    pub steps: u64,
    /// Seconds the engine's step took over them.
    pub seconds: f64,
    /// Wall seconds of the attempts' step loops (the engine, observers, samples, checks,
    /// checkpoints and commits).
    pub wall_seconds: f64,
}

#[cfg(test)]
mod tests {
    use super::where_clause;

    #[test]
    fn a_condition_is_one_expression() {
        for ok in [
            "lambda = 2.3 AND orientation = 'H'",
            "name = 'a;b' OR name = 'it''s)'",
            "\"odd;name\" > 1 -- a comment; with ) in it",
            "(a OR b) AND /* ; ) */ c",
            "[x;y] = 1",
        ] {
            let clause = where_clause(Some(ok)).unwrap_or_else(|e| panic!("{ok}: {e}"));
            assert!(clause.ends_with("\n)"), "{clause}");
        }
        assert_eq!(where_clause(None).unwrap(), "WHERE (1)");
        for bad in [
            "1; DROP TABLE runs",
            "1) UNION SELECT * FROM jobs --",
            "",
            "  ",
        ] {
            assert!(where_clause(Some(bad)).is_err(), "{bad:?} accepted");
        }
    }
}
