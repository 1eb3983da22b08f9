-- Which build made each result. One row per attempt of a run (the `attempts` count of `runs`
-- when it started): the polydem version, git commit and dirty flag, the executable's SHA-256,
-- the instruction set of the step's hot loops, threads, host and pid, the step it started from,
-- and, where the user allowed it, the build of the checkpoint it resumed when that was another.
-- Each checkpoint row records the executable hash of the build that wrote it (NULL for
-- checkpoints from before builds were recorded), and the blow-up check's energy reference at
-- that step (step and J; NULL while the scene is driven), so that a resumed run is judged as the
-- uninterrupted one.
CREATE TABLE attempts (
    run_id               INTEGER NOT NULL REFERENCES runs (id),
    attempt              INTEGER NOT NULL CHECK (attempt >= 1),
    started_at           TEXT NOT NULL,
    start_step           INTEGER NOT NULL CHECK (start_step >= 0),
    version              TEXT NOT NULL,
    git_commit           TEXT,
    git_dirty            INTEGER CHECK (git_dirty IN (0, 1)),
    exe_sha256           TEXT NOT NULL,
    isa                  TEXT NOT NULL,
    threads              INTEGER NOT NULL CHECK (threads >= 1),
    host                 TEXT NOT NULL,
    pid                  INTEGER NOT NULL,
    resumed_other_build  TEXT,
    PRIMARY KEY (run_id, attempt)
);

ALTER TABLE checkpoints ADD COLUMN build TEXT;
ALTER TABLE checkpoints ADD COLUMN health_reference_step INTEGER;
ALTER TABLE checkpoints ADD COLUMN health_reference_energy REAL;
