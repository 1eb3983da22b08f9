-- Samples by name for every experiment kind: `samples` becomes one wide table whose quantity
-- columns are all nullable. An experiment fills the columns it measures and leaves the rest
-- NULL, so `SELECT strain, sin_phi, void_ratio FROM samples WHERE run_id = 3` works for any kind.
-- The columns are listed once in the binary (`src/quantity.rs`); a test checks they agree.
-- Existing rows are copied unchanged.

CREATE TABLE samples_v2 (
    run_id              INTEGER NOT NULL REFERENCES runs (id),
    step                INTEGER NOT NULL CHECK (step >= 0),
    time                REAL,     -- s
    strain              REAL,     -- the experiment's strain measure (γ = D_x/h for shear cells)
    kinetic_energy      REAL,     -- J, free particles, translational + rotational
    rotational_energy   REAL,     -- J
    stored_energy       REAL,     -- J, Σ ½ (k_n δ² + k_t ξ²)
    contacts            INTEGER CHECK (contacts >= 0),
    sliding_fraction    REAL,
    shear_force         REAL,     -- N, on the driving boundary
    normal_force        REAL,     -- N
    stress_xx           REAL,     -- N/m, compression positive
    stress_yy           REAL,     -- N/m
    stress_xy           REAL,     -- N/m
    mean_stress         REAL,     -- p' = (σ1 + σ2)/2, N/m
    deviatoric_stress   REAL,     -- q = σ1 − σ2, N/m
    sin_phi             REAL,     -- (σ1 − σ2)/(σ1 + σ2)
    void_ratio          REAL,     -- e = V_v/V_s
    coordination        REAL,     -- Z = 2 N_c / N
    kinetic_energy_peak REAL,     -- J, largest E_k at any step since the previous sample
    PRIMARY KEY (run_id, step)
) WITHOUT ROWID;

INSERT INTO samples_v2 (run_id, step, time, strain, kinetic_energy, rotational_energy,
                        stored_energy, contacts, sliding_fraction, shear_force, normal_force)
SELECT run_id, step, time, strain, kinetic_energy, rotational_energy,
       stored_energy, contacts, sliding_fraction, shear_force, normal_force
FROM samples;

DROP TABLE samples;
ALTER TABLE samples_v2 RENAME TO samples;

-- The time step a run uses (s), resolved when the job is expanded (a job may give Δt as a
-- fraction of t_c); NULL for runs recorded before this column existed.
ALTER TABLE runs ADD COLUMN dt REAL;

-- The experiment kind of a run, from its parameters.
ALTER TABLE runs ADD COLUMN kind TEXT GENERATED ALWAYS AS (json_extract(params, '$.scene.kind')) VIRTUAL;
