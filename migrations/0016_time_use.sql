-- Where each attempt's wall time went (JSON of the worker's time report: wall seconds, steps,
-- and the shares of the engine's stages, the protocol, the observers, sampling, health checks,
-- checkpoint files and database commits), rewritten with each commit; NULL for attempts from
-- before it was recorded and for workers on other hosts.
ALTER TABLE attempts ADD COLUMN time_use TEXT;
