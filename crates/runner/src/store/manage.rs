//! Job management: the SQL behind `polydem jobs`, `cancel`, `forget` and `export`.
//!
//! Listing jobs, finding runs by job name, setting and clearing `runs.cancelled_at`, deleting
//! runs with everything that hangs off them, and reading a run's samples page by page so an
//! export of 10⁶ rows never holds them all in memory.

use super::{RunRow, Store, StoreError};
use polydem_model::quantity::{Quantity, Sample};
use serde::Serialize;
use sqlx::sqlite::SqliteRow;
use sqlx::{Row, Sqlite, Transaction};

/// Wall clock as stored in `cancelled_at` and `updated_at`.
const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";

/// Runs of one job name by state, as `polydem jobs` counts them. A run with `cancelled_at` set
/// counts as `cancelled` (whatever its status), unless it is `done`: a run that finished is done.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RunCounts {
    /// Waiting for a worker.
    pub queued: u64,
    /// A worker is (or was, until it died) running it.
    pub running: u64,
    /// Finished.
    pub done: u64,
    /// Gave up after errors.
    pub failed: u64,
    /// Stopped after a checkpoint; resumable.
    pub interrupted: u64,
    /// Cancelled with `polydem cancel` (not done).
    pub cancelled: u64,
    /// All runs of the job's versions.
    pub total: u64,
}

/// The snapshot tables a chart reads bins from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SnapshotTable {
    /// `profiles`: a quantity per layer against height.
    Profiles,
    /// `distributions`: a distribution's classes.
    Distributions,
}

impl std::fmt::Display for SnapshotTable {
    /// The table's name.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SnapshotTable::Profiles => "profiles",
            SnapshotTable::Distributions => "distributions",
        })
    }
}

/// One bin of a snapshot: for a profile, `lo = hi` is the layer's height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnapshotBin {
    /// The step of the snapshot.
    pub step: i64,
    /// The strain at that step, where the experiment has one.
    pub strain: Option<f64>,
    /// Lower edge of the bin (a profile's height).
    pub lo: f64,
    /// Upper edge of the bin (a profile's height).
    pub hi: f64,
    /// The value.
    pub value: f64,
}

/// One job name of the catalogue: a job file may have been run in several versions (each a
/// `jobs` row with the same name and another content hash); they are listed together.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct JobSummary {
    /// The job's name (its file's stem).
    pub name: String,
    /// How many versions (`jobs` rows) have this name.
    pub versions: u64,
    /// When the newest version was first recorded (ISO 8601, UTC).
    pub newest_created_at: String,
    /// Its runs, over every version, by state.
    pub runs: RunCounts,
}

/// What [`Store::forget_runs`] deleted.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Forgotten {
    /// `runs` rows.
    pub runs: u64,
    /// `samples` rows.
    pub samples: u64,
    /// `checkpoints` rows (their files are the caller's to delete, after the commit).
    pub checkpoints: u64,
    /// Rows of the observers' tables (`avalanches`, `overlap_records`, …), by table.
    pub observed: std::collections::BTreeMap<String, u64>,
    /// `profiles` rows.
    pub profiles: u64,
    /// `distributions` rows.
    pub distributions: u64,
    /// `envelope` rows.
    pub envelope: u64,
    /// `fits` rows made for one of the runs.
    pub fits: u64,
    /// `jobs` rows left without runs, by id.
    pub jobs: Vec<i64>,
    /// The runs deleted, ascending: only their folders may go.
    pub deleted: Vec<i64>,
    /// The runs kept because a job of another name has them too: only their link to the
    /// forgotten job went.
    pub kept_shared: Vec<i64>,
}

/// The selected runs (`?1`, a JSON array of ids) that a job of another name than `?2` also
/// has, with that job's name: a run is shared by every job whose sweep produces the same
/// parameters.
const SHARED_RUNS: &str =
    "SELECT DISTINCT jr.run_id, j.name FROM job_runs jr JOIN jobs j ON j.id = jr.job_id \
     WHERE jr.run_id IN (SELECT value FROM json_each(?1)) AND j.name <> ?2 \
     ORDER BY jr.run_id, j.name";

/// [`SHARED_RUNS`]'s rows as run id → the other jobs' names.
fn shared_map(rows: Vec<(i64, String)>) -> std::collections::BTreeMap<i64, Vec<String>> {
    let mut map = std::collections::BTreeMap::<i64, Vec<String>>::new();
    for (run, name) in rows {
        map.entry(run).or_default().push(name);
    }
    map
}

/// The ids as a JSON array, for `IN (SELECT value FROM json_each(?))`: one bound parameter
/// however many ids there are.
fn id_list(ids: &[i64]) -> String {
    serde_json::Value::from(ids.to_vec()).to_string()
}

impl Store {
    /// A write transaction holding the write lock from the start (`BEGIN IMMEDIATE`).
    async fn begin_manage(&self, action: &str) -> Result<Transaction<'static, Sqlite>, StoreError> {
        self.inner
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(|e| self.sql_error(format!("starting a transaction for {action}"), e))
    }

    /// Column `name` of `row` as a count.
    fn count_column(&self, row: &SqliteRow, name: &str, what: &str) -> Result<u64, StoreError> {
        let n: i64 = row
            .try_get(name)
            .map_err(|e| self.sql_error(format!("reading column {name} of {what}"), e))?;
        u64::try_from(n).map_err(|_| StoreError::Corrupt {
            path: self.inner.path.clone(),
            what: format!("{name} of {what}"),
            reason: format!("{n} is negative"),
        })
    }

    /// Every job name with its number of versions, the newest version's creation time and its
    /// runs counted by state, ordered by name. Jobs without runs are listed with zero counts.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn job_summaries(&self) -> Result<Vec<JobSummary>, StoreError> {
        let action = "listing the jobs";
        // `count(CASE … END)` rather than `sum(…)`: a job without runs joins one all-NULL row,
        // which must count as zero, not NULL.
        let live = "r.cancelled_at IS NULL OR r.status = 'done'";
        let by_status = |s: &str| {
            format!("count(DISTINCT CASE WHEN ({live}) AND r.status = '{s}' THEN r.id END) AS {s}")
        };
        let sql = format!(
            "SELECT j.name, count(DISTINCT j.id) AS versions, max(j.created_at) AS newest, \
             {}, {}, {}, {}, {}, \
             count(DISTINCT CASE WHEN NOT ({live}) THEN r.id END) AS cancelled, \
             count(DISTINCT r.id) AS total \
             FROM jobs j LEFT JOIN job_runs jr ON jr.job_id = j.id \
             LEFT JOIN runs r ON r.id = jr.run_id GROUP BY j.name ORDER BY j.name",
            by_status("queued"),
            by_status("running"),
            by_status("done"),
            by_status("failed"),
            by_status("interrupted"),
        );
        let rows = sqlx::query(&sql)
            .fetch_all(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error(action, e))?;
        rows.iter()
            .map(|row| {
                let name: String = row
                    .try_get("name")
                    .map_err(|e| self.sql_error(format!("{action} (name)"), e))?;
                let what = format!("job {name:?}");
                let count = |c: &str| self.count_column(row, c, &what);
                Ok(JobSummary {
                    versions: count("versions")?,
                    newest_created_at: row
                        .try_get("newest")
                        .map_err(|e| self.sql_error(format!("{action} (created_at)"), e))?,
                    runs: RunCounts {
                        queued: count("queued")?,
                        running: count("running")?,
                        done: count("done")?,
                        failed: count("failed")?,
                        interrupted: count("interrupted")?,
                        cancelled: count("cancelled")?,
                        total: count("total")?,
                    },
                    name,
                })
            })
            .collect()
    }

    /// The runs of every version of the job called `name`, ordered by id;
    /// [`StoreError::NotFound`] ("job \"NAME\"") if no job has that name.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn runs_of_job_named(&self, name: &str) -> Result<Vec<RunRow>, StoreError> {
        let versions: Vec<i64> =
            sqlx::query_scalar("SELECT id FROM jobs WHERE name = ? ORDER BY id")
                .bind(name)
                .fetch_all(&self.inner.pool)
                .await
                .map_err(|e| self.sql_error(format!("looking up job {name:?}"), e))?;
        if versions.is_empty() {
            return Err(StoreError::NotFound {
                path: self.inner.path.clone(),
                what: format!("job {name:?}"),
            });
        }
        let mut runs = Vec::new();
        for job_id in versions {
            runs.extend(self.runs_of_job(job_id).await?);
        }
        runs.sort_by_key(|r| r.id);
        runs.dedup_by_key(|r| r.id); // a run shared by two versions is listed once
        Ok(runs)
    }

    /// The recorded text of the newest version of the job called `name` (its TOML as it was
    /// run); `None` if no job has that name.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn newest_job_text(&self, name: &str) -> Result<Option<String>, StoreError> {
        sqlx::query_scalar("SELECT spec FROM jobs WHERE name = ? ORDER BY id DESC LIMIT 1")
            .bind(name)
            .fetch_optional(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error(format!("reading the text of job {name:?}"), e))
    }

    /// The bins of a run's snapshots of `name` in `table` (`profiles`: one bin per layer at its
    /// height; `distributions`: one per class `[lo, hi)`), ordered by step and bin, bins with
    /// no value left out.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn snapshot_bins(
        &self,
        run_id: i64,
        table: SnapshotTable,
        name: &str,
    ) -> Result<Vec<SnapshotBin>, StoreError> {
        let sql = match table {
            SnapshotTable::Profiles => {
                "SELECT step, strain, position AS lo, position AS hi, value FROM profiles \
                 WHERE run_id = ? AND name = ? AND value IS NOT NULL ORDER BY step, bin"
            }
            SnapshotTable::Distributions => {
                "SELECT step, strain, lo, hi, value FROM distributions \
                 WHERE run_id = ? AND name = ? AND value IS NOT NULL ORDER BY step, bin"
            }
        };
        let rows = sqlx::query(sql)
            .bind(run_id)
            .bind(name)
            .fetch_all(&self.inner.pool)
            .await
            .map_err(|e| {
                self.sql_error(format!("reading run {run_id}'s snapshots of {name:?}"), e)
            })?;
        rows.iter()
            .map(|r| {
                Ok(SnapshotBin {
                    step: r.try_get("step")?,
                    strain: r.try_get("strain")?,
                    lo: r.try_get("lo")?,
                    hi: r.try_get("hi")?,
                    value: r.try_get("value")?,
                })
            })
            .collect::<Result<_, sqlx::Error>>()
            .map_err(|e| self.sql_error(format!("reading run {run_id}'s snapshots of {name:?}"), e))
    }

    /// The runs with these ids, in the order given, each once; [`StoreError::NotFound`] for the
    /// first id that does not exist.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn runs_by_id(&self, ids: &[i64]) -> Result<Vec<RunRow>, StoreError> {
        let mut runs: Vec<RunRow> = Vec::with_capacity(ids.len());
        for &id in ids {
            if !runs.iter().any(|r| r.id == id) {
                runs.push(self.run(id).await?);
            }
        }
        Ok(runs)
    }

    /// In one transaction: set `cancelled_at` to now on those of `ids` that are neither
    /// cancelled already nor `done` (`cancel = true`), or clear it on those that are cancelled
    /// (`cancel = false`). Returns the ids that changed, in ascending order.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn set_cancelled(&self, ids: &[i64], cancel: bool) -> Result<Vec<i64>, StoreError> {
        let action = if cancel {
            "cancelling runs"
        } else {
            "undoing the cancellation of runs"
        };
        let sql = if cancel {
            format!(
                "UPDATE runs SET cancelled_at = {NOW}, updated_at = {NOW} \
                 WHERE id IN (SELECT value FROM json_each(?)) AND cancelled_at IS NULL \
                 AND status <> 'done' RETURNING id"
            )
        } else {
            format!(
                "UPDATE runs SET cancelled_at = NULL, updated_at = {NOW} \
                 WHERE id IN (SELECT value FROM json_each(?)) AND cancelled_at IS NOT NULL \
                 RETURNING id"
            )
        };
        let mut tx = self.begin_manage(action).await?;
        let mut changed: Vec<i64> = sqlx::query_scalar(&sql)
            .bind(id_list(ids))
            .fetch_all(&mut *tx)
            .await
            .map_err(|e| self.sql_error(action, e))?;
        tx.commit()
            .await
            .map_err(|e| self.sql_error(format!("{action} (at commit)"), e))?;
        changed.sort_unstable();
        Ok(changed)
    }

    /// How many `samples` and `checkpoints` rows a run has.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn output_counts(&self, run_id: i64) -> Result<(u64, u64), StoreError> {
        let row = sqlx::query(
            "SELECT (SELECT count(*) FROM samples WHERE run_id = ?1) AS samples, \
             (SELECT count(*) FROM checkpoints WHERE run_id = ?1) AS checkpoints",
        )
        .bind(run_id)
        .fetch_one(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(format!("counting the rows of run {run_id}"), e))?;
        let what = format!("run {run_id}");
        Ok((
            self.count_column(&row, "samples", &what)?,
            self.count_column(&row, "checkpoints", &what)?,
        ))
    }

    /// Of the runs `ids`, those that a job of another name than `job` has too, with those
    /// jobs' names.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn runs_shared_beyond(
        &self,
        ids: &[i64],
        job: &str,
    ) -> Result<std::collections::BTreeMap<i64, Vec<String>>, StoreError> {
        let rows: Vec<(i64, String)> = sqlx::query_as(SHARED_RUNS)
            .bind(id_list(ids))
            .bind(job)
            .fetch_all(&self.inner.pool)
            .await
            .map_err(|e| {
                self.sql_error(format!("finding the jobs that share job {job:?}'s runs"), e)
            })?;
        Ok(shared_map(rows))
    }

    /// In one transaction: delete the runs `ids` with their samples and checkpoint rows, and
    /// the jobs rows those runs belonged to that are left without runs. With `job` (forgetting
    /// a job by name), a run that a job of another name has too is kept and only unlinked
    /// from the versions of `job`, so that forgetting one job never takes another's runs.
    /// If any id is missing (forgotten meanwhile) nothing is deleted and the error is
    /// [`StoreError::NotFound`]. Checkpoint files and run folders are not touched: the caller
    /// deletes those of [`Forgotten::deleted`] after this returns (a folder without rows is
    /// harmless; rows without their files are not).
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn forget_runs(
        &self,
        ids: &[i64],
        job: Option<&str>,
    ) -> Result<Forgotten, StoreError> {
        let mut ids = ids.to_vec();
        ids.sort_unstable();
        ids.dedup();
        let action = format!("forgetting {} run(s)", ids.len());
        let mut tx = self.begin_manage(&action).await?;
        let err = |part: &str| {
            let action = format!("{action} ({part})");
            move |e| self.sql_error(action, e)
        };
        let present: Vec<i64> = sqlx::query_scalar(
            "SELECT id FROM runs WHERE id IN (SELECT value FROM json_each(?)) ORDER BY id",
        )
        .bind(id_list(&ids))
        .fetch_all(&mut *tx)
        .await
        .map_err(err("finding the runs"))?;
        if let Some(missing) = ids.iter().find(|id| !present.contains(id)) {
            // Dropping `tx` rolls back (nothing was written yet anyway).
            return Err(StoreError::NotFound {
                path: self.inner.path.clone(),
                what: format!("run {missing}"),
            });
        }
        let jobs: Vec<i64> = sqlx::query_scalar(
            "SELECT DISTINCT job_id FROM job_runs WHERE run_id IN (SELECT value FROM json_each(?))",
        )
        .bind(id_list(&ids))
        .fetch_all(&mut *tx)
        .await
        .map_err(err("finding their jobs"))?;
        let mut out = Forgotten::default();
        if let Some(job) = job {
            let rows: Vec<(i64, String)> = sqlx::query_as(SHARED_RUNS)
                .bind(id_list(&ids))
                .bind(job)
                .fetch_all(&mut *tx)
                .await
                .map_err(err("finding the runs other jobs share"))?;
            out.kept_shared = shared_map(rows).into_keys().collect();
            sqlx::query(
                "DELETE FROM job_runs WHERE run_id IN (SELECT value FROM json_each(?1)) \
                 AND job_id IN (SELECT id FROM jobs WHERE name = ?2)",
            )
            .bind(id_list(&out.kept_shared))
            .bind(job)
            .execute(&mut *tx)
            .await
            .map_err(err("unlinking the shared runs"))?;
            // `runs.job_id` names the version that first recorded a run: where that was one of
            // the forgotten versions, the oldest version left takes its place.
            sqlx::query(
                "UPDATE runs SET job_id = (SELECT min(job_id) FROM job_runs WHERE run_id = runs.id) \
                 WHERE id IN (SELECT value FROM json_each(?1)) \
                 AND job_id IN (SELECT id FROM jobs WHERE name = ?2)",
            )
            .bind(id_list(&out.kept_shared))
            .bind(job)
            .execute(&mut *tx)
            .await
            .map_err(err("re-pointing the shared runs"))?;
            ids.retain(|id| !out.kept_shared.contains(id));
        }
        let list = id_list(&ids);
        let (mut links, mut attempts) = (0, 0);
        for spec in polydem_model::observer::tables() {
            let gone = sqlx::query(&format!(
                "DELETE FROM {} WHERE run_id IN (SELECT value FROM json_each(?))",
                spec.name
            ))
            .bind(&list)
            .execute(&mut *tx)
            .await
            .map_err(err(spec.name))?
            .rows_affected();
            out.observed.insert(spec.name.to_owned(), gone);
        }
        for (table, column, counter) in [
            ("samples", "run_id", &mut out.samples),
            ("profiles", "run_id", &mut out.profiles),
            ("distributions", "run_id", &mut out.distributions),
            ("envelope", "run_id", &mut out.envelope),
            ("fits", "run_id", &mut out.fits),
            ("checkpoints", "run_id", &mut out.checkpoints),
            ("attempts", "run_id", &mut attempts),
            ("job_runs", "run_id", &mut links),
            ("runs", "id", &mut out.runs),
        ] {
            *counter = sqlx::query(&format!(
                "DELETE FROM {table} WHERE {column} IN (SELECT value FROM json_each(?))"
            ))
            .bind(&list)
            .execute(&mut *tx)
            .await
            .map_err(err(table))?
            .rows_affected();
        }
        out.jobs = sqlx::query_scalar(
            "DELETE FROM jobs WHERE id IN (SELECT value FROM json_each(?)) \
             AND NOT EXISTS (SELECT 1 FROM job_runs WHERE job_runs.job_id = jobs.id) RETURNING id",
        )
        .bind(id_list(&jobs))
        .fetch_all(&mut *tx)
        .await
        .map_err(err("jobs left without runs"))?;
        out.jobs.sort_unstable();
        tx.commit().await.map_err(err("at commit"))?;
        out.deleted = ids;
        Ok(out)
    }

    /// The quantities a run has sampled: the columns of `samples` that are not NULL in at least
    /// one of its rows, in [`Quantity::ALL`] order (none for a run without samples).
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn sampled_quantities(&self, run_id: i64) -> Result<Vec<Quantity>, StoreError> {
        // Column names come from `Quantity::column`, never from input.
        let counts: Vec<String> = Quantity::ALL
            .iter()
            .map(|q| format!("count({0}) AS {0}", q.column()))
            .collect();
        let row = sqlx::query(&format!(
            "SELECT {} FROM samples WHERE run_id = ?",
            counts.join(", ")
        ))
        .bind(run_id)
        .fetch_one(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(format!("finding the sampled columns of run {run_id}"), e))?;
        let what = format!("the samples of run {run_id}");
        let mut out = Vec::new();
        for q in Quantity::ALL {
            if self.count_column(&row, q.column(), &what)? > 0 {
                out.push(q);
            }
        }
        Ok(out)
    }

    /// Up to `limit` samples of a run after step `after` (from the first with `None`), ordered
    /// by step, with the `quantities` that are not NULL. Reading a long run page by page (the
    /// next page starts after the last step of this one) keeps memory bounded.
    #[tracing::instrument(level = "debug", skip(self, quantities), fields(db = %self.path().display()))]
    pub async fn samples_page(
        &self,
        run_id: i64,
        after: Option<u64>,
        quantities: &[Quantity],
        limit: u32,
    ) -> Result<Vec<Sample>, StoreError> {
        let action = format!("reading the samples of run {run_id}");
        let after = match after {
            None => -1,
            Some(s) => i64::try_from(s).map_err(|_| StoreError::Invalid {
                what: format!("step {s}"),
                reason: format!("it exceeds the largest value SQLite stores ({})", i64::MAX),
            })?,
        };
        let columns: String = quantities
            .iter()
            .map(|q| format!(", {}", q.column()))
            .collect();
        let rows = sqlx::query(&format!(
            "SELECT step{columns} FROM samples WHERE run_id = ? AND step > ? ORDER BY step LIMIT ?"
        ))
        .bind(run_id)
        .bind(after)
        .bind(i64::from(limit))
        .fetch_all(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(&action, e))?;
        let get_err = |name: &str, e| self.sql_error(format!("{action} (column {name})"), e);
        rows.iter()
            .map(|row| {
                let step: i64 = row.try_get("step").map_err(|e| get_err("step", e))?;
                let step = u64::try_from(step).map_err(|_| StoreError::Corrupt {
                    path: self.inner.path.clone(),
                    what: format!("samples.step of run {run_id}"),
                    reason: format!("{step} is negative"),
                })?;
                let mut s = Sample::at(step);
                for &q in quantities {
                    let value = if q.is_integer() {
                        row.try_get::<Option<i64>, _>(q.column())
                            .map_err(|e| get_err(q.column(), e))?
                            .map(|v| v as f64)
                    } else {
                        row.try_get::<Option<f64>, _>(q.column())
                            .map_err(|e| get_err(q.column(), e))?
                    };
                    if let Some(v) = value {
                        s.set(q, v);
                    }
                }
                Ok(s)
            })
            .collect()
    }
}
