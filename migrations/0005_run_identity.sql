-- A run is its parameters: running an edited job file (a new comment, a new description, a
-- renamed file, a sweep extended by a value) finds the runs it already has instead of
-- recomputing them. A run's identity is its parameters without the `[job]` bookkeeping
-- (description, attempts); `job_runs` lists the runs of each job version, and `runs.job_id`
-- stays the version that first recorded the run.
CREATE INDEX runs_identity ON runs (json_remove(params, '$.job'));

CREATE TABLE job_runs (
    job_id INTEGER NOT NULL REFERENCES jobs (id),
    run_id INTEGER NOT NULL REFERENCES runs (id),
    PRIMARY KEY (job_id, run_id)
) WITHOUT ROWID;
CREATE INDEX job_runs_run_id ON job_runs (run_id);

INSERT INTO job_runs (job_id, run_id) SELECT job_id, id FROM runs;
