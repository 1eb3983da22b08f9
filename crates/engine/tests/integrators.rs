//! Convergence order of the integrators, on the bare stepper and through the whole engine.

mod common;
use common::*;
use polydem_engine::integrate::{Integrator, Stepper};
use polydem_engine::math::{Real, Vec2};
use polydem_engine::world::{BodyLoad, LoadKind, Vec3};

/// Global error at t = T of x'' = −x − c x' (x(0) = 1, x'(0) = 0) against the exact solution.
fn oscillator_error(integrator: Integrator, dt: Real, c: Real) -> Real {
    let t_end = 2.0 * std::f64::consts::PI;
    let steps = (t_end / dt).round() as usize;
    let s = Stepper::new(integrator, dt);
    let mut d = [0.0; 6];
    d[0] = 1.0;
    d[2] = -1.0;
    // Consistent higher derivatives for a clean start: x''' = −x' − c x'', etc.
    if integrator == Integrator::Gear5 {
        d[3] = -d[1] - c * d[2];
        d[4] = -d[2] - c * d[3];
        d[5] = -d[3] - c * d[4];
    }
    for _ in 0..steps {
        s.predict(&mut d);
        let a = -d[0] - c * d[1];
        s.correct(&mut d, a);
    }
    let t = steps as Real * dt;
    let w = (1.0 - c * c / 4.0).sqrt();
    let exact = (-c * t / 2.0).exp() * ((w * t).cos() + c / (2.0 * w) * (w * t).sin());
    (d[0] - exact).abs()
}

fn order(e1: Real, e2: Real) -> Real {
    (e1 / e2).log2()
}

/// Velocity Verlet is second order; Gear's 5th-order predictor–corrector is clearly higher. The
/// α₀ = 3/16 set is meant for velocity-dependent forces, so the damped case is measured too.
#[test]
fn stepper_convergence_orders() {
    for c in [0.0, 0.2] {
        let ev: Vec<Real> = [0.02, 0.01]
            .iter()
            .map(|&h| oscillator_error(Integrator::VelocityVerlet, h, c))
            .collect();
        let eg: Vec<Real> = [0.02, 0.01]
            .iter()
            .map(|&h| oscillator_error(Integrator::Gear5, h, c))
            .collect();
        let (pv, pg) = (order(ev[0], ev[1]), order(eg[0], eg[1]));
        println!(
            "c = {c}: Verlet order {pv:.2} (errors {ev:?}), Gear order {pg:.2} (errors {eg:?})"
        );
        assert!((pv - 2.0).abs() < 0.15, "Verlet order {pv}");
        assert!(pg > 3.5, "Gear order {pg}");
        assert!(
            eg[1] < 1e-3 * ev[1],
            "Gear should be far more accurate: {eg:?} vs {ev:?}"
        );
    }
}

/// Through the engine: disc j pressed by a constant force against a fixed disc i oscillates
/// harmonically about δ₀ = F/k_n with ω = sqrt(k_n/m) as long as it stays in contact.
fn engine_oscillator_error(integrator: Integrator, steps_per_period: usize) -> Real {
    let (r, kn) = (0.005, 1.0e4);
    let mut sb = builder(material(kn, 0.0, no_damping()), 1.0);
    sb.integrator = integrator;
    let mut fixed = disc(r, Vec2::new(0.0, 0.0), Vec3::zeros());
    fixed.translation = false;
    fixed.rotation = false;
    sb.particles.push(fixed);
    let force = 2.0;
    let (delta0, amp) = (force / kn, 0.5 * force / kn);
    let mut j = disc(r, Vec2::new(2.0 * r - delta0 - amp, 0.0), Vec3::zeros());
    j.rotation = false;
    sb.particles.push(j);
    sb.loads.push(BodyLoad {
        body: 1,
        kind: LoadKind::Force(Vec2::new(-force, 0.0)),
    });
    let mut w = sb.build().unwrap();
    let m = w.bodies().mass(1);
    let omega = (kn / m).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    w.set_dt(period / steps_per_period as Real);
    // Gear starts from consistent derivatives: a = −ω² (x − x_eq), etc.
    let x_eq = 2.0 * r - delta0;
    let u = w.bodies().position(1).x - x_eq;
    w.set_derivative(1, 2, Vec3::new(-omega * omega * u, 0.0, 0.0));
    if integrator == Integrator::Gear5 {
        w.set_derivative(1, 4, Vec3::new(omega.powi(4) * u, 0.0, 0.0));
    }
    // 3¼ periods: at whole periods Verlet's phase error cancels to fourth order.
    w.run(13 * steps_per_period as u64 / 4);
    let exact = x_eq + u * (omega * w.time()).cos();
    (w.bodies().position(1).x - exact).abs() / amp
}

#[test]
fn engine_convergence_orders_on_a_contact_oscillator() {
    let ev = [
        engine_oscillator_error(Integrator::VelocityVerlet, 40),
        engine_oscillator_error(Integrator::VelocityVerlet, 80),
    ];
    let eg = [
        engine_oscillator_error(Integrator::Gear5, 40),
        engine_oscillator_error(Integrator::Gear5, 80),
    ];
    let (pv, pg) = (order(ev[0], ev[1]), order(eg[0], eg[1]));
    println!("engine: Verlet order {pv:.2} {ev:?}, Gear order {pg:.2} {eg:?}");
    assert!((pv - 2.0).abs() < 0.2, "Verlet order {pv}");
    assert!(pg > 3.5, "Gear order {pg}");
}

/// Growth of |q̇| over `steps` of the damped oscillator q̈ = −ω² q − ν q̇ at Δt = 1 from q̇ = 1:
/// below 1 when the stepper damps it, unbounded when the damping drives it.
fn damped_growth(integrator: Integrator, nu_dt: Real, omega_dt: Real, steps: usize) -> Real {
    let s = Stepper::new(integrator, 1.0);
    let mut d = [0.0; 6];
    d[1] = 1.0;
    d[2] = -nu_dt;
    for _ in 0..steps {
        s.predict(&mut d);
        let a = -omega_dt * omega_dt * d[0] - nu_dt * d[1];
        s.correct(&mut d, a);
    }
    d[1].abs().max(omega_dt * d[0].abs())
}

/// The viscous damping is stable only up to `Integrator::damping_limit` in ν Δt: Gear's
/// predictor–corrector, correcting the velocity-dependent force once, pumps energy into a mode
/// damped at ν Δt just above 0.1636 (the exact decay is e^{−ν t}), velocity Verlet above 1. On
/// a stiff contact (ω Δt = 0.08, the thesis's Δt = t_c/39) the limit is at most as high. The
/// dense-packing limit used by the job checks is this divided by `DENSE_DAMPING_FACTOR`, whose
/// value is measured on the Chapter 5 cell (docs/chapter5.md).
#[test]
fn viscous_damping_is_stable_up_to_the_integrators_limit() {
    for integrator in [Integrator::Gear5, Integrator::VelocityVerlet] {
        let limit = integrator.damping_limit();
        for omega_dt in [0.0, 0.08] {
            let below = damped_growth(integrator, 0.98 * limit, omega_dt, 4000);
            println!("{integrator:?} ω Δt = {omega_dt}: growth {below:.3e} at 0.98 × limit");
            assert!(
                below < 1e-3,
                "{integrator:?} must damp at 0.98 × limit: {below}"
            );
        }
        let above = damped_growth(integrator, 1.02 * limit, 0.0, 4000);
        println!("{integrator:?}: growth {above:.3e} at 1.02 × limit");
        assert!(
            above > 1e3,
            "{integrator:?} must be unstable at 1.02 × limit: {above}"
        );
    }
}
