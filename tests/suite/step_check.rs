//! The Δt check judges a time step by the state itself: copies stepped at Δt and at Δt/2 over a
//! short window must agree in their kinetic energy. On the quickstart's Chapter 5 cell (driven
//! by its blocks, so the growth check of an undriven scene cannot look), Gear at 0.12 t_c ends
//! with a kinetic energy thousands of times the converged one (docs/accuracy.md); validation
//! refuses that Δt for a job, so these tests build the cell through the experiment registry as
//! a worker would, at Δt that validation would not let through.

use polydem::experiment::BuildContext;
use polydem::run_state::RunState;
use polydem_engine::measure::health::driver;
use polydem_engine::measure::{step_error, HealthError, Limits, Monitor};
use polydem_engine::scene::TimeStep;
use std::path::Path;

/// The quickstart's λ = 1 run at Δt = `dt_over_tc` t_c, built and stepped `steps` times.
fn quickstart_cell(dt_over_tc: f64, steps: u64) -> RunState {
    let job = polydem::job::load(Path::new("jobs/quickstart.toml")).expect("the quickstart job");
    let spec = &job.runs[0].spec;
    let mut common = spec.common();
    common.dt = TimeStep::FractionOfContactTime(dt_over_tc);
    let mut state = RunState::start(
        spec.scene.experiment(),
        &common,
        &BuildContext::default(),
        Vec::new(),
    )
    .expect("the cell builds");
    for _ in 0..steps {
        state.step();
    }
    state
}

#[test]
fn a_converged_time_step_gives_the_same_kinetic_energy_at_half_of_it() {
    // Measured 1.0000 at every Δt ≤ 0.08 t_c on this cell (docs/accuracy.md).
    let state = quickstart_cell(0.04, 10_000);
    assert!(driver(&state.world).is_some(), "the cell is driven");
    let e = step_error(&state.world, 200);
    assert!(e.kinetic > 0.0 && e.kinetic.is_finite(), "{e:?}");
    assert!((e.ratio() - 1.0).abs() < 1e-3, "{e:?}");
    let mut monitor = Monitor::new(Limits {
        step_check_every: 10_000,
        ..Limits::default()
    });
    assert!(monitor.step_check_due(10_000));
    monitor.check(&state.world).expect("a converged Δt passes");
}

#[test]
fn a_time_step_whose_energy_is_wrong_but_bounded_is_caught_in_a_driven_scene() {
    // Gear at 0.12 t_c: bounded (no NaN, no deep overlap) but E_k far above the converged
    // value; the ratio was 2.2-4.5 on this cell at every check.
    let mut state = quickstart_cell(0.12, 9_999);
    let limits = Limits {
        step_check_every: 10_000,
        ..Limits::default()
    };
    let mut monitor = Monitor::new(limits);
    // Off the check's steps, the other checks see nothing wrong.
    monitor
        .check(&state.world)
        .expect("healthy to the other checks");
    state.step();
    let err = monitor.check(&state.world).expect_err("Δt check");
    let HealthError::StepDependent { step, error, .. } = &err else {
        panic!("expected the Δt check, got {err}");
    };
    assert_eq!(*step, 10_000);
    assert!(error.ratio() > 1.0 + limits.max_step_error, "{error:?}");
    let text = err.to_string();
    assert!(
        text.contains("at Δt/2") && text.contains("depend on Δt") && text.contains("try Δt ≤"),
        "{text}"
    );
    // The check works on copies: the state it judged is the state it was given.
    let again = step_error(&state.world, 200);
    assert_eq!(again, *error);
    assert_eq!(state.world.step_count(), 10_000);
    let off = Monitor::new(Limits {
        step_check_every: 0,
        ..limits
    });
    assert!(!off.step_check_due(10_000));
}

#[test]
fn a_run_is_checked_four_times_unless_it_is_long_or_short() {
    let job = polydem::job::load(Path::new("jobs/quickstart.toml")).expect("the quickstart job");
    let mut spec = job.runs[0].spec.clone();
    let every = |spec: &polydem::job::schema::RunSpec, total| {
        spec.run_health_limits(total).step_check_every
    };
    // Gear at 0.12 t_c to 2 % strain is 69 310 steps: checked at 17 000, 34 000, … .
    assert_eq!(every(&spec, 69_310), 17_000);
    assert_eq!(
        every(&spec, 5_000),
        10_000,
        "never more often than every 10⁴ steps"
    );
    assert_eq!(every(&spec, 10_000_000), Limits::DEFAULT_STEP_CHECK_EVERY);
    assert_eq!(
        spec.health_limits().step_check_every,
        Limits::DEFAULT_STEP_CHECK_EVERY,
        "a preparation inside a build has no run length"
    );
    spec.numerics.step_check_every = Some(0);
    assert_eq!(every(&spec, 69_310), 0, "the job's own value wins");
}
