-- Reports of `polydem accuracy`: one job's run shortened to a horizon and run at a ladder of
-- time steps for each integrator × tangential model; the error of each observable against the
-- reference runs. Nothing here refers to runs or samples: the measurement runs are in memory.
CREATE TABLE accuracy_reports (
    id                 INTEGER PRIMARY KEY,
    job_path           TEXT NOT NULL,
    job_name           TEXT NOT NULL,
    run_index          INTEGER NOT NULL,  -- 1-based, in the sweep's expansion order
    swept              TEXT NOT NULL CHECK (json_valid(swept)),  -- that run's swept values
    created_at         TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    horizon            REAL NOT NULL,     -- simulated time of every setting (s)
    contact_time       REAL NOT NULL,     -- t_c of two mean particles (s)
    particles          INTEGER NOT NULL,
    tol                REAL NOT NULL,
    floor              REAL NOT NULL,     -- relative errors divide by at least floor × max|x_ref(t)|
    reference          TEXT NOT NULL,     -- the global reference setting, e.g. gear5+geometric@0.002
    chosen_integrator  TEXT,              -- the fastest setting within tol; NULL when none is
    chosen_model       TEXT,
    chosen_dt_over_tc  REAL
);

-- One row per setting and observable. `error` is against the global reference, `error_self`
-- against the smallest Δt of the same integrator × model; NULL when the setting blew up.
CREATE TABLE accuracy_rows (
    report_id            INTEGER NOT NULL REFERENCES accuracy_reports (id) ON DELETE CASCADE,
    integrator           TEXT NOT NULL,
    model                TEXT NOT NULL,
    dt_over_tc           REAL NOT NULL,
    dt                   REAL NOT NULL,
    steps                INTEGER NOT NULL,
    wall_seconds         REAL NOT NULL,
    particle_steps_per_s REAL NOT NULL,
    observable           TEXT NOT NULL,
    value                REAL,
    error                REAL,
    error_self           REAL,
    PRIMARY KEY (report_id, integrator, model, dt_over_tc, observable)
) WITHOUT ROWID;
