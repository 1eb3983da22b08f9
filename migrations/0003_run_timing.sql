-- Wall-clock bookkeeping for `polydem status` (rate, ETA, elapsed): when the run first started,
-- when the current attempt started and at which step. `runs.worker_pid` holds the worker's own
-- pid from now on (the worker writes it when it has taken the run's lock).
ALTER TABLE runs ADD COLUMN started_at TEXT;
ALTER TABLE runs ADD COLUMN attempt_started_at TEXT;
ALTER TABLE runs ADD COLUMN attempt_start_step INTEGER CHECK (attempt_start_step >= 0);
