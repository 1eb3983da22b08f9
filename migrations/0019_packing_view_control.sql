-- The packing_runs view of 0017 with the biaxial test's loading: `control`, 'strain' (walls
-- moved at a constant rate) or 'stress' (σ₁ following Eq. 3.4–3.5, the small-deformation tests
-- of thesis Sec. 3.2), NULL for other kinds, so that a selection and a report can tell the two
-- tests apart, and a stress-controlled test's amplitude `delta_sigma` (Δσ of Eq. 3.4). Every
-- other column is as 0009 and 0017 document it.
DROP VIEW packing_runs;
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
       COALESCE(json_extract(r.params, '$.scene.prepare.nx') * json_extract(r.params, '$.scene.prepare.ny'),
                json_extract(r.params, '$.scene.nx') * json_extract(r.params, '$.scene.ny')) AS grains,
       json_extract(r.params, '$.scene.control') AS control,
       json_extract(r.params, '$.scene.delta_sigma') AS delta_sigma,
       r.status
FROM runs r JOIN jobs j ON j.id = r.job_id;
