//! Bitwise determinism and exact continuation through a serialise → deserialise round trip.

use polydem_engine::contact::TangentialModel;
use polydem_engine::integrate::Integrator;
use polydem_engine::scene::{
    dense_disc_packing, dense_polygon_packing, slow_shear, SlowShearConfig,
};
use polydem_engine::snapshot::{decode, encode, state_hash};
use polydem_engine::World;

fn shear(tangential: TangentialModel, integrator: Integrator) -> World {
    let mut cfg = SlowShearConfig {
        tangential,
        integrator,
        ..SlowShearConfig::default()
    };
    // Shear 400× faster than the thesis so that a few thousand steps load many springs.
    cfg.shear_rate *= 400.0;
    slow_shear(&cfg).unwrap()
}

/// Run `total` steps straight, and again with a round trip through bytes after `split` steps;
/// the final encodings must be identical byte for byte.
fn assert_resume_exact(make: impl Fn() -> World, split: u64, total: u64) {
    let mut a = make();
    a.run(total);
    let mut b = make();
    b.run(split);
    let bytes = encode(&b).unwrap();
    let mut c = decode(&bytes).unwrap();
    assert_eq!(
        encode(&c).unwrap(),
        bytes,
        "decode → encode is not the identity"
    );
    c.run(total - split);
    let (ea, ec) = (encode(&a).unwrap(), encode(&c).unwrap());
    assert_eq!(ea.len(), ec.len());
    if let Some(k) = ea.iter().zip(&ec).position(|(x, y)| x != y) {
        panic!(
            "resumed state differs from the uninterrupted one at byte {k} of {}",
            ea.len()
        );
    }
    let springs = a
        .neighbors()
        .pairs
        .iter()
        .filter(|p| p.hist.touching && p.hist.xi != 0.0)
        .count();
    assert!(
        springs > 0,
        "no loaded tangential spring: the test would not cover histories"
    );
}

#[test]
fn same_input_gives_bitwise_same_state() {
    let mut a = shear(TangentialModel::Cundall, Integrator::Gear5);
    let mut b = shear(TangentialModel::Cundall, Integrator::Gear5);
    a.run(2000);
    b.run(2000);
    assert_eq!(state_hash(&a).unwrap(), state_hash(&b).unwrap());
    let mut c = shear(TangentialModel::Cundall, Integrator::Gear5);
    c.run(1999);
    assert_ne!(
        state_hash(&a).unwrap(),
        state_hash(&c).unwrap(),
        "the hash does not see one step"
    );
}

#[test]
fn slow_shear_resumes_bitwise_for_every_model() {
    for t in [TangentialModel::Cundall, TangentialModel::Geometric] {
        for i in [Integrator::Gear5, Integrator::VelocityVerlet] {
            assert_resume_exact(|| shear(t, i), 1234, 3000);
        }
    }
}

#[test]
fn periodic_packings_resume_bitwise_across_rebuilds() {
    assert_resume_exact(
        || dense_polygon_packing(12, 0.9, 0.05, 1.0, TangentialModel::Geometric, 11).unwrap(),
        777,
        2000,
    );
    assert_resume_exact(|| dense_disc_packing(300, 0.8, 0.5, 13).unwrap(), 777, 2000);
}
