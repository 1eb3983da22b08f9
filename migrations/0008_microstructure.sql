-- Microstructure and biaxial quantities (thesis Sec. 2.8, 3.1): fabric and inertia tensors with
-- their principal directions, the stress direction and its viscous part, the biaxial strains and
-- boundary stresses, the sample volume, accumulated rotations and the protocol phase.
ALTER TABLE samples ADD COLUMN fabric_xx REAL;
ALTER TABLE samples ADD COLUMN fabric_yy REAL;
ALTER TABLE samples ADD COLUMN fabric_xy REAL;
ALTER TABLE samples ADD COLUMN fabric_angle REAL;  -- degrees
ALTER TABLE samples ADD COLUMN inertia_xx REAL;  -- kg m^2
ALTER TABLE samples ADD COLUMN inertia_yy REAL;  -- kg m^2
ALTER TABLE samples ADD COLUMN inertia_xy REAL;  -- kg m^2
ALTER TABLE samples ADD COLUMN inertia_angle REAL;  -- degrees
ALTER TABLE samples ADD COLUMN stress_angle REAL;  -- degrees
ALTER TABLE samples ADD COLUMN viscous_mean_stress REAL;  -- N/m
ALTER TABLE samples ADD COLUMN strain_1 REAL;
ALTER TABLE samples ADD COLUMN strain_2 REAL;
ALTER TABLE samples ADD COLUMN sigma_1 REAL;  -- N/m
ALTER TABLE samples ADD COLUMN sigma_2 REAL;  -- N/m
ALTER TABLE samples ADD COLUMN volume REAL;  -- m^2
ALTER TABLE samples ADD COLUMN rotation_mean REAL;  -- rad
ALTER TABLE samples ADD COLUMN rotation_abs_mean REAL;  -- rad
ALTER TABLE samples ADD COLUMN phase INTEGER;

-- Profiles along the sample height at chosen strains (Sec. 4.3.4): one row per layer.
CREATE TABLE profiles (
    run_id   INTEGER NOT NULL REFERENCES runs (id),
    step     INTEGER NOT NULL CHECK (step >= 0),
    strain   REAL,               -- the experiment's strain at the snapshot
    name     TEXT NOT NULL,      -- rotation_mean, rotation_abs_mean, velocity_x, ...
    bin      INTEGER NOT NULL CHECK (bin >= 0),
    position REAL NOT NULL,      -- layer centre height y (m)
    value    REAL,               -- the layer's mean (NULL for an empty layer)
    count    INTEGER NOT NULL,   -- particles in the layer
    PRIMARY KEY (run_id, step, name, bin)
) WITHOUT ROWID;

-- Distributions at chosen strains (Sec. 3.2, 4.3.3-4.3.4): a probability density per bin.
CREATE TABLE distributions (
    run_id INTEGER NOT NULL REFERENCES runs (id),
    step   INTEGER NOT NULL CHECK (step >= 0),
    strain REAL,
    name   TEXT NOT NULL,        -- rotation_pdf, branch_polar, normal_polar, orientation_polar
    bin    INTEGER NOT NULL CHECK (bin >= 0),
    lo     REAL NOT NULL,        -- bin edges (rad for rotations, degrees for directions)
    hi     REAL NOT NULL,
    value  REAL NOT NULL,        -- probability density (integrates to 1 over the bins)
    count  INTEGER NOT NULL,
    PRIMARY KEY (run_id, step, name, bin)
) WITHOUT ROWID;
