-- The observer `overlap_records` (run.observers): the deepest overlap of a run so far, one row
-- each time it grows by the observer's factor, found at a sample. fraction is the overlap area
-- over the smaller particle's area (a particle's area beyond a wall over its own area); a pair
-- has body_i < body_j and no wall, a wall contact body_i and the wall's index.
CREATE TABLE overlap_records (
    run_id   INTEGER NOT NULL REFERENCES runs (id),
    step     INTEGER NOT NULL CHECK (step >= 0),
    fraction REAL NOT NULL CHECK (fraction > 0),
    body_i   INTEGER NOT NULL,
    body_j   INTEGER,
    wall     INTEGER,
    PRIMARY KEY (run_id, step)
) WITHOUT ROWID;
