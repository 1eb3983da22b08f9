-- Cancellation: `polydem cancel` sets `cancelled_at` (wall clock, ISO 8601 UTC) on runs that must
-- not be started again by `run`/`resume` (not even with --retry-failed); `polydem cancel --undo`
-- clears it. A column rather than a status: the CHECK constraint on `runs.status` cannot be
-- altered in SQLite, and rebuilding `runs` would lose its dynamically added generated columns.
-- The run keeps its status (queued, interrupted, failed, …), so undoing a cancellation resumes
-- it where it stopped.
ALTER TABLE runs ADD COLUMN cancelled_at TEXT;
