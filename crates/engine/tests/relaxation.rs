//! The two-particle relaxation test of Sec. 6.2–6.3 (`scene::two_particle`): E_k of j decays
//! as exp(−t/t_R) (Eq. 6.2); in the Δt → 0 limit t_R = M/(m_r ν_t). The Cundall spring reaches
//! it only for small Δt/t_c; the geometric spring at any Δt the integrator resolves.

mod common;
use common::*;
use polydem_engine::contact::material::contact_time;
use polydem_engine::contact::{DampingSpec, TangentialModel};
use polydem_engine::integrate::Integrator;
use polydem_engine::math::Real;
use polydem_engine::measure::envelope::{fit_decay, DecayFit, PeakDetector};
use polydem_engine::measure::kinetic_energy;
use polydem_engine::scene::two_particle::{PairLoading, PairShape, TwoParticle};
use polydem_engine::scene::{timestep_info, TimeStep};

fn setup(shape: PairShape, loading: PairLoading, rotation: bool) -> TwoParticle {
    TwoParticle {
        radius: 0.005,
        shape,
        loading,
        rotation,
        load: 1e-3,
        slip: 0.1,
        material: material(
            1.0e5,
            500.0,
            DampingSpec::NormalRestitution {
                eps_n: 0.9875,
                nu_t_over_nu_n: 1.0 / 3.0,
            },
        ),
        dt: TimeStep::FractionOfContactTime(0.01),
        integrator: Integrator::Gear5,
        tangential: TangentialModel::Cundall,
    }
}

/// Runs the test to `t_end` contact times and fits the envelope between `from` and `to`
/// e-folds of decay. Returns the fit (times in t_c), the Δt → 0 limit in t_c, if known, and the
/// Cundall error estimate that runs log.
fn relax(
    mut cfg: TwoParticle,
    model: TangentialModel,
    dt_over_tc: Real,
    t_end: Real,
    (from, to): (Real, Real),
) -> (DecayFit, Option<Real>, Option<Real>) {
    cfg.tangential = model;
    cfg.dt = TimeStep::FractionOfContactTime(dt_over_tc);
    let mut w = cfg.build().unwrap();
    let m = w.bodies().mass(1);
    let tc = contact_time(cfg.material.kn, 0.5 * m, w.material().nu_n);
    let limit = cfg.relaxation_limit(&w).map(|t| t / tc);
    let estimate = timestep_info(&w).cundall_relaxation_error;
    let dt = w.dt() / tc;
    let mut det = PeakDetector::default();
    let mut peaks = Vec::new();
    let steps = (t_end / dt_over_tc).ceil() as u64;
    for k in 1..=steps {
        w.step();
        peaks.extend(det.push(k, w.time() / tc, kinetic_energy(&w).total(), dt));
    }
    (
        fit_decay(&peaks, from, to).expect("a decay to fit"),
        limit,
        estimate,
    )
}

/// Thesis Fig. 6.5/6.6/6.8 in one table: the geometric spring gives the Δt → 0 relaxation time
/// at every Δt from 0.1 t_c down, with rotation on or off (within 10⁻³ at 0.1 t_c, where the
/// integrator's own error shows, and 5·10⁻⁵ below); the Cundall spring is far off at
/// Δt = 0.01 t_c and converges slowly as Δt decreases.
#[test]
fn geometric_spring_removes_the_time_step_dependence_of_relaxation() {
    for (loading, rotation) in [(PairLoading::Thesis, false), (PairLoading::Central, true)] {
        let cfg = setup(PairShape::Disc, loading, rotation);
        let mut cundall = Vec::new();
        for f in [0.1, 0.03, 0.01, 0.003, 0.001] {
            let (fit, limit, _) = relax(cfg, TangentialModel::Geometric, f, 1100.0, (4.0, 8.0));
            let exact = limit.unwrap();
            let err = fit.relaxation_time / exact - 1.0;
            println!(
                "{loading:?} rotation {rotation} geometric dt/tc = {f}: t_R = {:.3} t_c (limit {exact:.3}), error {err:+.2e}",
                fit.relaxation_time
            );
            assert!(
                err.abs() < if f > 0.05 { 1e-3 } else { 5e-5 },
                "{loading:?} geometric at dt = {f} t_c: t_R = {}, limit {exact}",
                fit.relaxation_time
            );
            let (fit, _, estimate) = relax(cfg, TangentialModel::Cundall, f, 1100.0, (4.0, 8.0));
            let err = fit.relaxation_time / exact - 1.0;
            // The logged estimate k_t Δt/(2 m_r ν_t) is for two free mean particles; i is
            // fixed here, so m_r = m_j is twice that and the error half the estimate.
            let predicted = -0.5 * estimate.expect("an estimate for the Cundall spring");
            if f <= 0.001 {
                assert!(
                    (err / predicted - 1.0).abs() < 0.1,
                    "{loading:?} cundall at {f}: error {err}, predicted {predicted}"
                );
            }
            println!(
                "{loading:?} rotation {rotation} cundall   dt/tc = {f}: t_R = {:.3} t_c (limit {exact:.3}), error {err:+.2e}",
                fit.relaxation_time
            );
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

/// Without rotation the thesis's loading excites the normal mode as well as the tangential one;
/// the normal mode decays three times faster (ν_n = 3 ν_t) but is still in the envelope one or
/// two e-folds into the decay. A fit that starts there finds t_R half a per cent short of
/// M/(m_r ν_t) at every Δt (a bias of the fit, not of the model); fitting later converges to the
/// limit to the rounding of the fit.
#[test]
fn early_fit_window_biases_the_relaxation_time_not_the_model() {
    let cfg = setup(PairShape::Disc, PairLoading::Thesis, false);
    let mut errors = Vec::new();
    for window in [(1.0, 4.0), (3.0, 7.0), (8.0, 14.0)] {
        let (fit, limit, _) = relax(cfg, TangentialModel::Geometric, 0.01, 2000.0, window);
        let err = fit.relaxation_time / limit.unwrap() - 1.0;
        println!(
            "window {window:?} e-folds: t_R = {:.5} t_c, error {err:+.2e}",
            fit.relaxation_time
        );
        errors.push(err);
    }
    assert!(errors[0] < -3e-3, "{errors:?}");
    assert!(errors[0] < errors[1] && errors[1] < 0.0, "{errors:?}");
    assert!(errors[2].abs() < 1e-6, "{errors:?}");
}
