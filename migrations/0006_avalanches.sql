-- The avalanche catalogue (thesis Sec. 5.3): one row per event, written with the checkpoint
-- that follows it (exactly once). Units: J, s, N/m; see docs/catalogue.md.
CREATE TABLE avalanches (
    run_id              INTEGER NOT NULL REFERENCES runs (id),
    start_step          INTEGER NOT NULL CHECK (start_step >= 0),
    end_step            INTEGER NOT NULL CHECK (end_step >= start_step),
    start_time          REAL NOT NULL,
    duration            REAL NOT NULL,
    start_strain        REAL NOT NULL,
    peak_kinetic_energy REAL NOT NULL,
    released_energy     REAL NOT NULL,   -- E_r = Σ E_k over the event's readings (Eq. 5.2)
    energy_integral     REAL NOT NULL,   -- ∫ E_k dt
    interval            REAL NOT NULL,   -- the detector's Δt between readings
    threshold           REAL NOT NULL,   -- E_k⁰
    friction_drop       REAL NOT NULL,   -- drop of F_s/F_n
    stored_energy_drop  REAL NOT NULL,
    sliding_before      REAL NOT NULL,
    sliding_after       REAL NOT NULL,
    stiffness_before    REAL,            -- Δτ/Δγ over dγ = 0.0016 before the start
    PRIMARY KEY (run_id, start_step)
) WITHOUT ROWID;
CREATE INDEX avalanches_size ON avalanches (released_energy);
CREATE INDEX avalanches_end ON avalanches (run_id, end_step);

-- Each event with its run's parameters, so that "the 20 largest events of the λ = 2.3H runs"
-- is one short query.
CREATE VIEW catalogue AS
SELECT a.*,
       r.job_id,
       json_extract(r.params, '$.scene.kind')          AS kind,
       json_extract(r.params, '$.scene.lambda')        AS lambda,
       json_extract(r.params, '$.scene.axis')          AS orientation,
       json_extract(r.params, '$.scene.random_rotation') AS random_rotation,
       json_extract(r.params, '$.scene.seed')          AS seed,
       json_extract(r.params, '$.scene.nx')            AS nx,
       json_extract(r.params, '$.scene.ny')            AS ny,
       json_extract(r.params, '$.scene.shear_rate')    AS shear_rate,
       json_extract(r.params, '$.material.mu')         AS mu,
       json_extract(r.params, '$.numerics.tangential') AS tangential,
       r.dt
FROM avalanches a JOIN runs r ON r.id = a.run_id;
