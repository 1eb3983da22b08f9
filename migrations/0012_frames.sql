-- Frames: checkpoints the job asked to keep (`run.frames_every`), so that `polydem render`
-- can draw the run at those steps. Pruning passes them over; they are ordinary checkpoints
-- otherwise (same file format, a resume may start from one).
ALTER TABLE checkpoints ADD COLUMN kept INTEGER NOT NULL DEFAULT 0 CHECK (kept IN (0, 1));
