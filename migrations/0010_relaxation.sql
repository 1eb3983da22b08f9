-- The two-particle relaxation test (thesis Sec. 6.2-6.3): the maxima of the kinetic energy E_k
-- of each run, found when they occur (refined between steps), whose decay exp(-t/t_R)
-- (Eq. 6.2) `polydem analyze relaxation` fits. Written with the checkpoint that follows them.
CREATE TABLE envelope (
    run_id         INTEGER NOT NULL REFERENCES runs (id),
    step           INTEGER NOT NULL CHECK (step >= 0),  -- the step nearest the maximum
    time           REAL NOT NULL,                       -- time of the maximum (s)
    kinetic_energy REAL NOT NULL,                       -- E_k at the maximum (J)
    PRIMARY KEY (run_id, step)
) WITHOUT ROWID;

-- The runs of the relaxation test with the parameters `polydem analyze relaxation` selects and
-- groups by: its `--where` is an SQL condition over these columns.
--
--   run_id, job_id, job   the run, and the job (version) that first recorded it
--   shape                 $.scene.shape ('disc' or 'polygon'); sides for polygons
--   loading               $.scene.loading ('thesis' or 'central')
--   rotation              $.scene.rotation (0 or 1)
--   tangential            $.numerics.tangential ('cundall' or 'geometric')
--   integrator            $.numerics.integrator ('gear5' or 'velocity_verlet')
--   kn, mu                $.material.kn (N/m), $.material.mu
--   dt_over_tc            $.numerics.dt_over_tc (NULL when the job gave dt in seconds)
--   dt                    runs.dt (s)
--   status                runs.status
CREATE VIEW relaxation_runs AS
SELECT r.id AS run_id,
       r.job_id,
       j.name AS job,
       json_extract(r.params, '$.scene.shape') AS shape,
       json_extract(r.params, '$.scene.sides') AS sides,
       json_extract(r.params, '$.scene.loading') AS loading,
       json_extract(r.params, '$.scene.rotation') AS rotation,
       json_extract(r.params, '$.numerics.tangential') AS tangential,
       json_extract(r.params, '$.numerics.integrator') AS integrator,
       json_extract(r.params, '$.material.kn') AS kn,
       json_extract(r.params, '$.material.mu') AS mu,
       json_extract(r.params, '$.numerics.dt_over_tc') AS dt_over_tc,
       r.dt,
       r.status
FROM runs r JOIN jobs j ON j.id = r.job_id
WHERE json_extract(r.params, '$.scene.kind') = 'relaxation';
