//! Coulomb friction: a polygon resting on another under a tangential load below μ f_n sticks,
//! above it slides — for both tangential-spring models.

mod common;
use common::*;
use polydem_engine::contact::{DampingSpec, TangentialModel};
use polydem_engine::math::{Real, Vec2};
use polydem_engine::world::{BodyLoad, LoadKind, Vec3};

/// A 8 mm square j pressed with `fn_load` onto a fixed 10 mm square i and pulled sideways with
/// `ft_load`; rotation suppressed so that the load cannot tip it. Returns (x-velocity at the end,
/// x-displacement, sliding flag, ν_t, mass) after `steps` steps of 10 µs.
fn block_on_block(
    model: TangentialModel,
    ft_over_fn: Real,
    steps: u64,
) -> (Real, Real, bool, Real, Real) {
    let mu = 0.5;
    let fn_load = 1.0;
    let damping = DampingSpec::Restitution {
        eps_n: 0.3,
        eps_t: 0.3,
    };
    let mut sb = builder(material(1.0e5, mu, damping), 1.0e-5);
    sb.tangential = model;
    let mut base = polygon(&rect(Vec2::new(0.0, 0.0), 0.01, 0.01), Vec3::zeros());
    base.translation = false;
    base.rotation = false;
    sb.particles.push(base);
    // Start at the normal equilibrium overlap so the contact is loaded from the first step.
    let delta = fn_load
        * (0.01 / std::f64::consts::PI.sqrt() + 0.008 / std::f64::consts::PI.sqrt())
        / 1.0e5
        / 0.008;
    let mut top = polygon(
        &rect(Vec2::new(0.0, 0.009 - delta), 0.008, 0.008),
        Vec3::zeros(),
    );
    top.rotation = false;
    sb.particles.push(top);
    sb.loads.push(BodyLoad {
        body: 1,
        kind: LoadKind::Force(Vec2::new(ft_over_fn * fn_load, -fn_load)),
    });
    let mut w = sb.build().unwrap();
    let x0 = w.bodies().position(1).x;
    w.run(steps);
    let sliding = w.neighbors().pairs[0].hist.sliding;
    (
        w.bodies().velocity(1).x,
        w.bodies().position(1).x - x0,
        sliding,
        w.material().nu_t,
        w.bodies().mass(1),
    )
}

#[test]
fn polygon_sticks_below_the_coulomb_limit() {
    for model in [TangentialModel::Cundall, TangentialModel::Geometric] {
        let (vx, dx, sliding, _, _) = block_on_block(model, 0.3, 30_000);
        // Elastic regime: the spring takes the load, ξ = F_t / k_t, and the block comes to rest.
        let xi = 0.3 / (1.0e5 / 3.0);
        assert!(!sliding, "{model:?} slides at F_t = 0.3 f_n");
        assert!(vx.abs() < 1e-6, "{model:?}: still moving, v_x = {vx}");
        assert!(
            (dx - xi).abs() < 0.05 * xi,
            "{model:?}: displacement {dx} vs spring stretch {xi}"
        );
    }
}

#[test]
fn polygon_slides_above_the_coulomb_limit() {
    for model in [TangentialModel::Cundall, TangentialModel::Geometric] {
        let (vx, _, sliding, nu_t, m) = block_on_block(model, 0.7, 300);
        // The spring is held at μ f_n and the tangential dashpot of Eq. 2.8 (which the thesis
        // keeps while sliding) balances the excess load: terminal v = (F_t − μ f_n)/(m_r ν_t),
        // with m_r = m for a fixed base; 3 ms is twenty dashpot times 1/ν_t.
        let v_term = (0.7 - 0.5) * 1.0 / (m * nu_t);
        assert!(sliding, "{model:?} sticks at F_t = 0.7 f_n");
        assert!(
            (vx - v_term).abs() < 0.02 * v_term,
            "{model:?}: v_x = {vx}, terminal {v_term}"
        );
    }
}
