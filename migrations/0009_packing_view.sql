-- The runs of packing experiments (biaxial tests and shear cells, thesis Sec. 3.1-3.3) with the
-- parameters `polydem analyze critical-state` and `mohr-coulomb` select and group by: the
-- `--where` of those analyses is an SQL condition over these columns.
--
--   run_id, job_id, job   the run, and the job (version) that first recorded it
--   kind                  $.scene.kind ('biaxial', 'shear_cell', ...)
--   p0                    the confining pressure p0 (N/m): $.scene.prepare.pressure (tests) or
--                         $.scene.pressure (kind 'prepare'); for a run whose parameters have
--                         none (e.g. kind 'slow_shear'), the mean stress
--                         p' of its first sample of the test phase (phase 3, or phase NULL)
--   p0_source             'parameter' or 'measured' (which of the two p0 is), NULL if neither
--   mu                    $.material.mu, the interparticle friction coefficient
--   lambda                $.scene.prepare.lambda, else $.scene.lambda (aspect ratio)
--   protocol              $.scene.prepare.protocol, else $.scene.protocol ('dense' or 'loose')
--   axis                  $.scene.prepare.axis, else $.scene.axis ('H' or 'V')
--   random_rotation       $.scene.prepare.random_rotation, else $.scene.random_rotation (0 or 1)
--   seed                  $.scene.prepare.seed, else $.scene.seed
--   status                runs.status
CREATE VIEW packing_runs AS
SELECT r.id AS run_id,
       r.job_id,
       j.name AS job,
       json_extract(r.params, '$.scene.kind') AS kind,
       COALESCE(json_extract(r.params, '$.scene.prepare.pressure'),
                json_extract(r.params, '$.scene.pressure'),
                (SELECT s.mean_stress FROM samples s
                 WHERE s.run_id = r.id AND s.mean_stress IS NOT NULL
                   AND (s.phase IS NULL OR s.phase = 3)
                 ORDER BY s.step LIMIT 1)) AS p0,
       CASE
           WHEN COALESCE(json_extract(r.params, '$.scene.prepare.pressure'),
                         json_extract(r.params, '$.scene.pressure')) IS NOT NULL THEN 'parameter'
           WHEN EXISTS (SELECT 1 FROM samples s
                        WHERE s.run_id = r.id AND s.mean_stress IS NOT NULL
                          AND (s.phase IS NULL OR s.phase = 3)) THEN 'measured'
       END AS p0_source,
       json_extract(r.params, '$.material.mu') AS mu,
       COALESCE(json_extract(r.params, '$.scene.prepare.lambda'),
                json_extract(r.params, '$.scene.lambda')) AS lambda,
       COALESCE(json_extract(r.params, '$.scene.prepare.protocol'),
                json_extract(r.params, '$.scene.protocol')) AS protocol,
       COALESCE(json_extract(r.params, '$.scene.prepare.axis'),
                json_extract(r.params, '$.scene.axis')) AS axis,
       COALESCE(json_extract(r.params, '$.scene.prepare.random_rotation'),
                json_extract(r.params, '$.scene.random_rotation')) AS random_rotation,
       COALESCE(json_extract(r.params, '$.scene.prepare.seed'),
                json_extract(r.params, '$.scene.seed')) AS seed,
       r.status
FROM runs r JOIN jobs j ON j.id = r.job_id;
