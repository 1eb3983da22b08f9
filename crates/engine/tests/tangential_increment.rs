//! The geometric spring increment as the code computes it (the relative displacement of the two
//! material points at the contact) against Eq. 6.4–6.5 as printed (ξ_j += a_i/(a_i+a_j) ΔR·t̂ +
//! a_j Δθ_j), in the two cases where they differ: a fixed-i pair translated along t̂, and rolling
//! without slip. See the documentation of `contact::tangential`.

mod common;
use common::*;
use polydem_engine::contact::tangential::geometric_increment;
use polydem_engine::contact::{DampingSpec, TangentialModel};
use polydem_engine::integrate::Integrator;
use polydem_engine::math::{Real, Vec2};
use polydem_engine::measure::envelope::PeakDetector;
use polydem_engine::measure::kinetic_energy;
use polydem_engine::scene::two_particle::{PairLoading, PairShape, TwoParticle};
use polydem_engine::scene::TimeStep;

const A: Real = 0.005;

fn rot(v: Vec2, phi: Real) -> Vec2 {
    Vec2::new(
        v.x * phi.cos() - v.y * phi.sin(),
        v.x * phi.sin() + v.y * phi.cos(),
    )
}

/// Eq. 6.4 + 6.5 literally, for discs i (fixed) and j of radii a_i, a_j.
fn literal_eq_6_4(a_i: Real, a_j: Real, d_r_ij: Vec2, d_theta_j: Real, tangent: Vec2) -> Real {
    a_i / (a_i + a_j) * d_r_ij.dot(&tangent) + d_theta_j * a_j
}

/// j, touching a fixed i of the same radius, moves by s along t̂ without turning: a spring
/// joining the two material points stretches by s, and so does the code's increment (and
/// Cundall's v_t Δt); the printed Eq. 6.4 gives s/2, half the stiffness.
#[test]
fn a_fixed_i_pair_feels_the_whole_displacement() {
    let n = Vec2::new(1.0, 1.0).normalize();
    let t = Vec2::new(n.y, -n.x);
    let s = 1e-6;
    let none = (1.0, 0.0);
    let ours = geometric_increment::<true>(Vec2::zeros(), t * s, none, none, n * A, -n * A, t);
    let cundall = (Vec2::zeros() - t * s).dot(&t);
    assert!((ours - cundall).abs() < 1e-12 * s, "{ours} vs {cundall}");
    assert!((ours.abs() - s).abs() < 1e-12 * s);
    let literal = literal_eq_6_4(A, A, t * s, 0.0, t);
    assert!((literal.abs() - 0.5 * s).abs() < 1e-12 * s);
}

/// j rolls on the fixed i without slip through a small angle φ about i's centre (so it turns by
/// 2φ, the coin-rotation paradox for equal radii): the material points at the contact do not
/// separate, and the code's increment is of order a φ² (the cycloid), while the printed formula
/// loads the spring by a φ per step in magnitude.
#[test]
fn rolling_without_slip_does_not_load_the_spring() {
    let n0 = Vec2::new(1.0, 1.0).normalize();
    for phi in [1e-3, 1e-4, 1e-5] {
        let c0 = n0 * (2.0 * A);
        let c1 = rot(c0, phi);
        let n1 = rot(n0, phi);
        let t1 = Vec2::new(n1.y, -n1.x);
        let turn_j = ((2.0 * phi).cos(), (2.0 * phi).sin());
        let ours = geometric_increment::<true>(
            Vec2::zeros(),
            c1 - c0,
            (1.0, 0.0),
            turn_j,
            n1 * A,
            -n1 * A,
            t1,
        );
        let literal = literal_eq_6_4(A, A, c1 - c0, 2.0 * phi, t1);
        println!(
            "φ = {phi:e}: code {:.3e} a φ, Eq. 6.4 as printed {:.3e} a φ",
            ours / (A * phi),
            literal / (A * phi)
        );
        assert!(
            ours.abs() < 2.0 * phi * A * phi,
            "code: {ours} at φ = {phi}"
        );
        assert!(
            literal.abs() > 0.99 * A * phi,
            "literal: {literal} at φ = {phi}"
        );
    }
}

/// In a run: j oscillating tangentially against the fixed i (rotation off, undamped, central
/// load, μ = 500) rings at ω_t = sqrt(k_t/m) with either spring, so its E_k peaks are π/ω_t
/// apart; a spring of stiffness k_t/2, as the printed Eq. 6.4 implies, would ring √2 slower.
#[test]
fn a_fixed_i_pair_rings_at_the_tangential_stiffness() {
    for model in [TangentialModel::Cundall, TangentialModel::Geometric] {
        let cfg = TwoParticle {
            radius: A,
            shape: PairShape::Disc,
            loading: PairLoading::Central,
            rotation: false,
            load: 1e-3,
            slip: 0.1,
            material: material(
                1.0e5,
                500.0,
                DampingSpec::Viscosity {
                    nu_n: 0.0,
                    nu_t: 0.0,
                },
            ),
            dt: TimeStep::Seconds(1.0),
            integrator: Integrator::Gear5,
            tangential: model,
        };
        let mut probe = cfg;
        probe.dt = TimeStep::FractionOfContactTime(1e-3);
        let mut w = probe.build().unwrap();
        let m = w.bodies().mass(1);
        let omega = (cfg.material.kn * cfg.material.kt_over_kn / m).sqrt();
        let mut det = PeakDetector::default();
        let mut peaks = Vec::new();
        let period = std::f64::consts::PI / omega;
        while peaks.len() < 21 {
            w.step();
            peaks.extend(det.push(w.step_count(), w.time(), kinetic_energy(&w).total(), w.dt()));
            assert!(w.time() < 40.0 * period, "{model:?}: no oscillation");
        }
        let measured = (peaks[20].time - peaks[0].time) / 20.0;
        println!("{model:?}: E_k period {measured:.6e} s, π/sqrt(k_t/m) = {period:.6e} s");
        assert!(
            (measured / period - 1.0).abs() < 2e-3,
            "{model:?}: {measured} vs {period}"
        );
    }
}
