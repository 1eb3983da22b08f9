//! The two-particle relaxation test of Sec. 6.2–6.3: disc j touching a fixed disc i at
//! 45°, μ = 500 (elastic regime), loaded by a constant force along x, rotation suppressed (the
//! thesis's loading, well-posed only without rotation). E_k decays as exp(−t/t_R); in the Δt → 0
//! limit t_R = m/(m_r ν_t) = 1/ν_t for a fixed i. The Cundall spring reaches it only for very
//! small Δt/t_c; the geometric spring at any Δt the integrator resolves.

mod common;
use common::*;
use polydem_engine::contact::material::contact_time;
use polydem_engine::contact::{DampingSpec, TangentialModel};
use polydem_engine::math::{Real, Vec2};
use polydem_engine::measure::kinetic_energy;
use polydem_engine::world::{BodyLoad, LoadKind, Vec3};

/// Loading of the two-particle test.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Loading {
    /// The thesis's: constant force along −x at j's centre, rotation suppressed; t_R = 1/ν_t.
    ThesisNoRotation,
    /// For rotation on: central force towards i's centre, start at the normal equilibrium
    /// overlap with a slip that carries no rolling momentum; t_R = M/(m_r ν_t), M = m/3.
    CentralWithRotation,
}

/// Relaxation time t_R (in units of t_c) fitted to the envelope of E_k, and its Δt → 0 limit.
fn relaxation_time(model: TangentialModel, loading: Loading, dt_over_tc: Real) -> (Real, Real) {
    let (a, kn) = (0.005, 1.0e5);
    let damping = DampingSpec::NormalRestitution {
        eps_n: 0.9875,
        nu_t_over_nu_n: 1.0 / 3.0,
    };
    let mut sb = builder(material(kn, 500.0, damping), 1.0);
    sb.tangential = model;
    let mut i = disc(a, Vec2::zeros(), Vec3::zeros());
    i.translation = false;
    i.rotation = false;
    sb.particles.push(i);
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let force = 1e-3 * kn * a;
    let normal = Vec2::new(s, s);
    let tangent = Vec2::new(s, -s);
    let (mut j, kind) = match loading {
        Loading::ThesisNoRotation => {
            let mut j = disc(a, normal * (2.0 * a), Vec3::zeros());
            j.rotation = false;
            (j, LoadKind::Force(Vec2::new(-force, 0.0)))
        }
        Loading::CentralWithRotation => {
            let delta = force / kn;
            let j = disc(a, normal * (2.0 * a - delta), Vec3::zeros());
            (
                j,
                LoadKind::Central {
                    center: Vec2::zeros(),
                    magnitude: force,
                },
            )
        }
    };
    if loading == Loading::CentralWithRotation {
        // Slip mode: centre speed u along t̂ and spin ω with m a u − I ω = 0 in this sign
        // convention (the contact point of j moves at u + a ω along t̂), i.e. ω = 2u/a.
        let u = 1e-4 * force / kn * (kn / 1e-3).sqrt();
        j.velocity = Vec3::new(u * tangent.x, u * tangent.y, 2.0 * u / a);
    }
    sb.particles.push(j);
    sb.loads.push(BodyLoad { body: 1, kind });
    let mut w = sb.build().unwrap();
    let m = w.bodies().mass(1);
    let tc = contact_time(kn, m / 2.0, w.material().nu_n);
    w.set_dt(dt_over_tc * tc);
    let big_m = match loading {
        Loading::ThesisNoRotation => m,
        Loading::CentralWithRotation => m / 3.0,
    };
    let t_r_exact = big_m / (m * w.material().nu_t) / tc;
    // Envelope: maxima of E_k over windows of 2 t_c (several tangential periods).
    let t_end = 5.0 * t_r_exact;
    let win = (2.0 / dt_over_tc).round() as u64;
    let mut env = Vec::new();
    let total = (t_end / dt_over_tc) as u64;
    let mut k = 0;
    while k + win <= total {
        let mut emax: Real = 0.0;
        let mut tmax = 0.0;
        for _ in 0..win {
            w.step();
            let e = kinetic_energy(&w).total();
            if e > emax {
                emax = e;
                tmax = w.time() / tc;
            }
        }
        env.push((tmax, emax.ln()));
        k += win;
    }
    // Fit log E over [t_R, 4 t_R]: the faster normal mode (ν_n = 3 ν_t) has died by then.
    let pts: Vec<(Real, Real)> = env
        .into_iter()
        .filter(|(t, _)| *t > t_r_exact && *t < 4.0 * t_r_exact)
        .collect();
    let n = pts.len() as Real;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
        (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
    });
    (-sxx / sxy, t_r_exact)
}

/// Thesis Fig. 6.5/6.6/6.9 in one table: the geometric spring gives the Δt → 0 relaxation time
/// at every Δt from 0.1 t_c down, with rotation on or off; the Cundall spring is far off at
/// Δt = 0.01 t_c and converges slowly (first order) as Δt decreases.
#[test]
fn geometric_spring_removes_the_time_step_dependence_of_relaxation() {
    for loading in [Loading::ThesisNoRotation, Loading::CentralWithRotation] {
        let mut cundall = Vec::new();
        for f in [0.1, 0.03, 0.01, 0.003, 0.001] {
            let (tr, exact) = relaxation_time(TangentialModel::Geometric, loading, f);
            let err = tr / exact - 1.0;
            println!("{loading:?} geometric dt/tc = {f}: t_R = {tr:.3} t_c (limit {exact:.3}), error {err:+.2e}");
            assert!(
                err.abs() < 0.02,
                "{loading:?} geometric at dt = {f} t_c: t_R = {tr}, limit {exact}"
            );
            let (tr, _) = relaxation_time(TangentialModel::Cundall, loading, f);
            let err = tr / exact - 1.0;
            println!("{loading:?} cundall   dt/tc = {f}: t_R = {tr:.3} t_c (limit {exact:.3}), error {err:+.2e}");
            cundall.push(err.abs());
        }
        assert!(
            cundall[2] > 0.3,
            "{loading:?}: Cundall unexpectedly accurate at 0.01 t_c: {cundall:?}"
        );
        assert!(
            cundall[2] > cundall[3] && cundall[3] > cundall[4],
            "{loading:?}: no convergence {cundall:?}"
        );
        assert!(
            cundall[4] < 0.15,
            "{loading:?}: Cundall does not approach the limit: {cundall:?}"
        );
    }
}
