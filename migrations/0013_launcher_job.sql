-- The batch job that runs a run on another host (e.g. `slurm:1234`), recorded by the launcher
-- that submitted it; NULL for runs on local worker processes. `polydem status` shows it, and
-- `polydem cancel` signals it.
ALTER TABLE runs ADD COLUMN launcher_job TEXT;
