//! The quickstart job's samples are bitwise the recorded ones: the same physics, the same
//! measurements, the same rows, whatever is refactored around them. The record was taken before
//! the runner was redesigned around the experiment registry (one run state, samples by name),
//! which left it unchanged, and taken again when the polygon kernel began to clip within the
//! slab where two grains can meet, which changes the contacts by rounding only.

use polydem::quantity::Quantity;
use polydem::store::Store;
use std::process::Command;

/// FNV-1a 64 over (run_id, step, time, strain, kinetic_energy, rotational_energy,
/// stored_energy, contacts, sliding_fraction, shear_force, normal_force) of every row in
/// (run_id, step) order, integers as i64 and reals as f64 little-endian bit patterns: the
/// columns `samples` had before the redesign.
fn old_columns_hash(rows: &[(i64, polydem::store::Sample)]) -> u64 {
    const OLD: [Quantity; 9] = [
        Quantity::Time,
        Quantity::Strain,
        Quantity::KineticEnergy,
        Quantity::RotationalEnergy,
        Quantity::StoredEnergy,
        Quantity::Contacts,
        Quantity::SlidingFraction,
        Quantity::ShearForce,
        Quantity::NormalForce,
    ];
    let mut bytes = Vec::new();
    for (run, s) in rows {
        bytes.extend_from_slice(&run.to_le_bytes());
        bytes.extend_from_slice(&(s.step as i64).to_le_bytes());
        for q in OLD {
            let v = s.get(q).unwrap_or_else(|| panic!("{} missing", q.column()));
            if q.is_integer() {
                bytes.extend_from_slice(&(v as i64).to_le_bytes());
            } else {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    polydem_engine::snapshot::fnv1a(&bytes)
}

/// `polydem run jobs/quickstart.toml` (2 runs × 321 rows) was recorded with the contact forces
/// summed by blocks of bodies (in one pass over the list: 0x9f71_73ae_a7dc_9bdd), with contacts
/// that keep their crossings from step to step (with the overlap from the facing chains at every
/// step:
/// 0x4298_0142_db80_5e92; with the slab clip: 0x3793_c952_8cee_e770; with the plain clip, from
/// commit 492b248 on: 0x45a9_3551_71dc_9016).
/// The whole job to γ = 0.02 gives 642 rows, 0x2769_7c0d_721c_cef0. The test runs its first
/// half, to γ = 0.01, for half the CPU: 2 runs × 161 rows, the first 161 rows of each run of
/// the whole job bit for bit (the whole job's first 161 rows hash to the same value).
const RECORDED_ROWS: usize = 322;
const RECORDED_HASH: u64 = 0xa037_6e72_045b_d6fc;

#[tokio::test(flavor = "current_thread")]
async fn quickstart_samples_are_identical_to_the_recorded_ones() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("quickstart.db");
    let job = dir.path().join("quickstart.toml");
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/jobs/quickstart.toml"))
            .expect("quickstart job");
    assert!(text.contains("\nstrain = 0.02\n"), "the job's strain moved");
    std::fs::write(&job, text.replace("\nstrain = 0.02\n", "\nstrain = 0.01\n")).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_polydem"))
        .arg("run")
        .arg(&job)
        .arg("--db")
        .arg(&db)
        .arg("--workers")
        .arg("2")
        .output()
        .expect("run polydem");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let store = Store::open(&db).await.expect("open");
    let mut rows = Vec::new();
    for run in store.all_runs().await.expect("runs") {
        for s in store.samples(run.id).await.expect("samples") {
            rows.push((run.id, s));
        }
    }
    assert_eq!(rows.len(), RECORDED_ROWS);
    assert_eq!(
        old_columns_hash(&rows),
        RECORDED_HASH,
        "the quickstart's samples changed: {:#x}",
        old_columns_hash(&rows)
    );
    // The new columns are filled too, and consistent: q/p' = 2 sin φ (Eq. 3.7).
    let (_, last) = rows.last().expect("rows");
    let (p, q, sin_phi) = (
        last.get(Quantity::MeanStress).expect("p'"),
        last.get(Quantity::DeviatoricStress).expect("q"),
        last.get(Quantity::SinPhi).expect("sin φ"),
    );
    assert!(
        p > 0.0 && (q / p - 2.0 * sin_phi).abs() < 1e-9,
        "{p} {q} {sin_phi}"
    );
}
