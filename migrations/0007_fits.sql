-- Results of `polydem analyze`: one row per fit, keyed by the analysis, the selection it was
-- made on (the --where text, and the run for per-run fits) and the time; the result as JSON.
CREATE TABLE fits (
    id         INTEGER PRIMARY KEY,
    analysis   TEXT NOT NULL,            -- gutenberg-richter, omori, failure-probability
    selection  TEXT NOT NULL,            -- the --where text ('' for all events)
    run_id     INTEGER REFERENCES runs (id),  -- NULL for a fit pooled over the selection
    created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    result     TEXT NOT NULL CHECK (json_valid(result))
);
CREATE INDEX fits_analysis ON fits (analysis, selection);
