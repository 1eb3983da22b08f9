//! The thesis's experiments on small samples (Chapters 3 and 4), driven through the experiment
//! registry as a worker drives them (protocol, step, sample), without a database: sample
//! preparation (dense against loose, e against λ, the walls' p₀), biaxial tests (the peak and
//! dilatancy of a dense sample, the contraction of a loose one, their common large-strain void
//! ratio, σ₂ held, the strength of a frictionless packing) and the shear cell (the normal stress
//! held, F_s/F_n saturating, a larger steady-state e for elongated grains).
//!
//! Sizes are 10 × 10 and 16 × 8 grains and strain rates are high (quasi-static still: inertial
//! numbers near 10⁻³), so that each test takes seconds to a minute in release builds; the
//! thresholds are set from measured values with margins stated beside them.

use polydem::experiment::prepare::wall_stresses;
use polydem::experiment::{BuildContext, Common, SceneSpec};
use polydem::quantity::{Quantity, Sample};
use polydem::run_state::RunState;
use polydem_engine::contact::{DampingSpec, TangentialModel};
use polydem_engine::integrate::Integrator;
use polydem_engine::scene::{MaterialSpec, TimeStep};

/// The thesis's Chapter 3–4 material (k_n = 1.6·10⁸ N/m, ε_n = 0.8, k_t/k_n = 0.33,
/// ε_t/ε_n = 1.1) with friction `mu`, background damping `nu_b` and Δt = t_c/100.
fn common(mu: f64, nu_b: f64) -> Common {
    common_dt(mu, nu_b, 0.01)
}

/// [`common`] with Δt = `dt_over_tc` t_c.
fn common_dt(mu: f64, nu_b: f64, dt_over_tc: f64) -> Common {
    Common {
        material: MaterialSpec {
            kn: 1.6e8,
            kt_over_kn: 0.33,
            mu,
            damping: DampingSpec::Restitution {
                eps_n: 0.8,
                eps_t: 0.88,
            },
            nu_b,
            density: 1000.0,
            thickness: 0.01,
        },
        dt: TimeStep::FractionOfContactTime(dt_over_tc),
        integrator: Integrator::Gear5,
        tangential: TangentialModel::Cundall,
    }
}

fn scene(text: &str) -> SceneSpec {
    toml::from_str(text).unwrap_or_else(|e| panic!("scene does not parse: {e}\n{text}"))
}

/// Build `scene` and step it as a worker does, sampling every `every` steps, until its strain
/// reaches `strain` (or, without one, until the protocol ends). Returns the state and the rows.
fn drive(
    scene: &SceneSpec,
    c: &Common,
    strain: Option<f64>,
    every: u64,
) -> (RunState, Vec<Sample>) {
    let e = scene.experiment();
    let mut state =
        RunState::start(e, c, &BuildContext::default(), Vec::new()).expect("the scene builds");
    let mut rows = vec![state.sample()];
    let limit = 20_000_000;
    loop {
        state.step();
        let s = state.world.step_count();
        let row_due = s % every == 0;
        let done = match strain {
            Some(target) => state.strain().is_some_and(|g| g >= target),
            None => state.finished(),
        };
        if row_due || done {
            rows.push(state.sample());
        }
        assert!(state.world.is_finite(), "blew up at step {s}");
        if done {
            return (state, rows);
        }
        assert!(s < limit, "no end after {limit} steps");
    }
}

fn get(r: &Sample, q: Quantity) -> f64 {
    r.get(q)
        .unwrap_or_else(|| panic!("{} missing at step {}", q.column(), r.step))
}

/// Mean of `q` over the rows whose strain lies in [lo, hi).
fn mean_over(rows: &[Sample], q: Quantity, (lo, hi): (f64, f64)) -> f64 {
    let v: Vec<f64> = rows
        .iter()
        .filter(|r| (lo..hi).contains(&get(r, Quantity::Strain)))
        .map(|r| get(r, q))
        .collect();
    assert!(!v.is_empty(), "no rows in [{lo}, {hi})");
    v.iter().sum::<f64>() / v.len() as f64
}

fn preparation(protocol: &str, lambda: f64, pressure: f64) -> SceneSpec {
    scene(&format!(
        "kind = \"prepare\"\nnx = 10\nny = 10\npressure = {pressure:e}\nprotocol = \"{protocol}\"\nlambda = {lambda:?}\naxis = \"V\"\n"
    ))
}

#[test]
fn dense_preparation_is_denser_than_loose_and_the_walls_hold_p0() {
    let p0 = 64.0e3;
    let c = common(0.5, 0.0);
    let mut result = Vec::new();
    for protocol in ["dense", "loose"] {
        let (state, rows) = drive(&preparation(protocol, 1.0, p0), &c, None, 10_000);
        let last = rows.last().expect("rows");
        assert_eq!(get(last, Quantity::Phase), 3.0, "{protocol}: relaxed");
        for s in wall_stresses(&state.world) {
            assert!(
                (s - p0).abs() <= 0.01 * p0,
                "{protocol}: a wall holds {s} N/m, not p₀ = {p0} within 1 %"
            );
        }
        // The test's friction is back once the preparation has ended.
        assert_eq!(state.world.material().mu, 0.5);
        result.push((
            get(last, Quantity::VoidRatio),
            get(last, Quantity::Coordination),
        ));
    }
    let ((e_dense, z_dense), (e_loose, z_loose)) = (result[0], result[1]);
    // Measured: e = 0.18 dense, 0.33 loose; Z = 4.0 and 3.1.
    assert!(
        e_dense + 0.05 < e_loose,
        "dense e = {e_dense} should be well below loose e = {e_loose}"
    );
    assert!(z_dense > z_loose, "Z dense {z_dense} vs loose {z_loose}");
}

#[test]
fn void_ratio_grows_with_the_aspect_ratio() {
    // Fig. 4.2: e increases with λ. Measured (dense, p₀ = 16 kN/m): e = 0.202 at λ = 1,
    // 0.250 at λ = 3; Z = 3.84 and 4.24.
    let c = common(0.5, 0.0);
    let mut e = Vec::new();
    for lambda in [1.0, 3.0] {
        let (state, rows) = drive(&preparation("dense", lambda, 16.0e3), &c, None, 20_000);
        let last = rows.last().expect("rows");
        e.push(get(last, Quantity::VoidRatio));
        if lambda > 1.0 {
            // Vertically stretched grains stand upright: θ_I near 90°.
            let theta = get(last, Quantity::InertiaAngle);
            assert!((theta - 90.0).abs() < 20.0, "θ_I = {theta}° for a V sample");
            let _ = state;
        }
    }
    assert!(
        e[1] > e[0] + 0.02,
        "e(λ = 1) = {}, e(λ = 3) = {}",
        e[0],
        e[1]
    );
}

fn biaxial(protocol: &str, strain_rate: f64) -> SceneSpec {
    scene(&format!(
        "kind = \"biaxial\"\ncontrol = \"strain\"\nstrain_rate = {strain_rate:?}\n[prepare]\nnx = 10\nny = 10\npressure = 64e3\nprotocol = \"{protocol}\"\n"
    ))
}

#[test]
fn biaxial_dense_peaks_and_dilates_loose_contracts_and_both_meet() {
    let p0 = 64.0e3;
    let c = common(0.5, 0.0);
    let run = |protocol| drive(&biaxial(protocol, 10.0), &c, Some(0.3), 4000).1;
    let (dense, loose) = std::thread::scope(|s| {
        let d = s.spawn(|| run("dense"));
        let l = s.spawn(|| run("loose"));
        (d.join().expect("dense"), l.join().expect("loose"))
    });
    for (name, rows) in [("dense", &dense), ("loose", &loose)] {
        // σ₂ = p₀ is what the side walls hold on average: instantaneous wall stresses of a
        // 100-grain sample fluctuate by up to 17 %, means over Δε₁ = 0.05 stay within 2 %.
        for k in 0..6 {
            let lo = 0.05 * k as f64;
            let s2 = mean_over(rows, Quantity::Sigma2, (lo, lo + 0.05));
            assert!(
                (s2 - p0).abs() <= 0.02 * p0,
                "{name}: σ₂ = {s2} over ε₁ ∈ [{lo}, {}) is not p₀ within 2 %",
                lo + 0.05
            );
        }
    }
    let e0 = |rows: &[Sample]| get(&rows[0], Quantity::VoidRatio);
    let e_end = |rows: &[Sample]| mean_over(rows, Quantity::VoidRatio, (0.25, 0.31));
    // Dense: a peak of sin φ (measured 0.65 before ε₁ = 0.1, 0.54 after 0.15) and dilation.
    let peak = dense
        .iter()
        .filter(|r| get(r, Quantity::Strain) < 0.1)
        .map(|r| get(r, Quantity::SinPhi))
        .fold(f64::NEG_INFINITY, f64::max);
    let residual = mean_over(&dense, Quantity::SinPhi, (0.15, 0.31));
    assert!(
        peak > residual + 0.05,
        "dense: peak sin φ {peak} vs residual {residual}"
    );
    assert!(e_end(&dense) > e0(&dense) + 0.05, "dense sample dilates");
    // Loose: no such peak, contraction.
    assert!(e_end(&loose) < e0(&loose) - 0.005, "loose sample contracts");
    // Both approach one void ratio: measured 0.313 and 0.316 from 0.18 and 0.33.
    let gap0 = (e0(&loose) - e0(&dense)).abs();
    let gap = (e_end(&loose) - e_end(&dense)).abs();
    assert!(
        gap < gap0 / 3.0,
        "e gap {gap} at ε₁ ≈ 0.3 vs {gap0} at the start"
    );
}

#[test]
fn a_frictionless_packing_still_resists_shear() {
    // Sec. 3.3.3: μ = 0 gives φ ≈ 6°. Measured here: sin φ ≈ 0.18 (φ ≈ 10°).
    let c = common(0.0, 0.0);
    let (_, rows) = drive(&biaxial("dense", 10.0), &c, Some(0.2), 4000);
    let s = mean_over(&rows, Quantity::SinPhi, (0.05, 0.21));
    assert!(s > 0.05, "mean sin φ {s} of a frictionless sample");
    assert!(
        s < 0.45,
        "mean sin φ {s}: a frictionless sample should be weaker than μ = 0.5"
    );
}

fn shear_cell(lambda: f64) -> SceneSpec {
    scene(&format!(
        "kind = \"shear_cell\"\nshear_rate = 10.0\n[prepare]\nnx = 16\nny = 8\npressure = 16e3\nlambda = {lambda:?}\naxis = \"V\"\n"
    ))
}

#[test]
fn shear_cell_holds_the_normal_stress_and_elongated_grains_dilate_more() {
    let p0 = 16.0e3;
    // Dense samples only (stable at t_c/50, unlike the loose protocol), to γ = 2.
    let c = common_dt(0.5, 12.0, 0.02);
    let run = |lambda| drive(&shear_cell(lambda), &c, Some(2.0), 4000);
    let (round, elongated) = std::thread::scope(|s| {
        let a = s.spawn(|| run(1.0));
        let b = s.spawn(|| run(2.3));
        (a.join().expect("λ = 1"), b.join().expect("λ = 2.3"))
    });
    for (name, (state, rows)) in [("λ = 1", &round), ("λ = 2.3", &elongated)] {
        let width = state.world.periodic().lx.expect("periodic in x");
        let fn_mean = mean_over(rows, Quantity::NormalForce, (0.1, 2.01));
        assert!(
            (fn_mean / width - p0).abs() <= 0.02 * p0,
            "{name}: normal stress {} vs p₀ = {p0}",
            fn_mean / width
        );
        // F_s/F_n saturates: after the interlocking peak (γ < 0.6) the means over the two
        // halves of γ ∈ [0.6, 2] agree within 0.15 (a 128-grain cell fluctuates by ± 0.15).
        let ratio = |lo, hi| {
            mean_over(rows, Quantity::ShearForce, (lo, hi))
                / mean_over(rows, Quantity::NormalForce, (lo, hi))
        };
        let (a, b) = (ratio(0.6, 1.3), ratio(1.3, 2.01));
        assert!(a > 0.2 && b > 0.2, "{name}: F_s/F_n = {a}, {b}");
        eprintln!(
            "{name}: F_s/F_n {a:.3} then {b:.3}; steady e {:.4}",
            mean_over(rows, Quantity::VoidRatio, (1.0, 2.01))
        );
        assert!((a - b).abs() < 0.15, "{name}: F_s/F_n {a} then {b}");
    }
    // Fig. 4.11: the steady state of λ = 2.3 is looser (measured 0.37 against 0.32 at γ < 1).
    let e = |rows: &[Sample]| mean_over(rows, Quantity::VoidRatio, (1.0, 2.01));
    let (e1, e23) = (e(&round.1), e(&elongated.1));
    assert!(e23 > e1 + 0.02, "steady e: λ = 1 {e1}, λ = 2.3 {e23}");
}
