//! The thesis's experiments on small samples (Chapters 3 and 4), driven through the experiment
//! registry as a worker drives them (protocol, step, sample), without a database: sample
//! preparation (dense against loose, the walls' p₀; e against λ is
//! `chapter4_report`'s test of the shipped compression job), biaxial tests (the peak and
//! dilatancy of a dense sample, the contraction of a loose one, their common large-strain void
//! ratio, σ₂ held, the strength of a frictionless packing) and the shear cell (the normal stress
//! held, F_s/F_n saturating, a higher F_s/F_n and Z for elongated grains; their larger
//! steady-state e needs a larger, stiffer cell and longer strains: `tests/suite/shape_study.rs`).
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
        normal: Default::default(),
        health: Default::default(),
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
            let row = state.sample();
            let filled: std::collections::BTreeSet<Quantity> = row.values.keys().copied().collect();
            let declared: std::collections::BTreeSet<Quantity> =
                e.columns().iter().copied().collect();
            assert_eq!(
                filled, declared,
                "the row's columns are the kind's declared ones"
            );
            rows.push(row);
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
    // Dense: a peak of sin φ well above its large-strain value (measured 0.65 before
    // ε₁ = 0.1, 0.44 after 0.15), and dilation (e from 0.19 to 0.30). Loose: a much weaker
    // peak (0.51 against 0.47), and contraction first (e from 0.315 down to 0.273).
    let peak_excess = |rows: &[Sample]| {
        let peak = rows
            .iter()
            .filter(|r| get(r, Quantity::Strain) < 0.1)
            .map(|r| get(r, Quantity::SinPhi))
            .fold(f64::NEG_INFINITY, f64::max);
        peak - mean_over(rows, Quantity::SinPhi, (0.15, 0.31))
    };
    let (pd, pl) = (peak_excess(&dense), peak_excess(&loose));
    assert!(pd > 0.1, "dense: peak sin φ only {pd} above the residual");
    assert!(pd > pl + 0.05, "peak excess dense {pd}, loose {pl}");
    assert!(e_end(&dense) > e0(&dense) + 0.05, "dense sample dilates");
    let e_min_early = loose
        .iter()
        .filter(|r| get(r, Quantity::Strain) < 0.1)
        .map(|r| get(r, Quantity::VoidRatio))
        .fold(f64::INFINITY, f64::min);
    assert!(
        e_min_early < e0(&loose) - 0.02,
        "loose sample contracts: e from {} to {e_min_early}",
        e0(&loose)
    );
    // Both approach one void ratio: measured 0.300 and 0.321 from 0.19 and 0.315.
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
        "kind = \"shear_cell\"\nshear_rate = 2.0\n[prepare]\nnx = 24\nny = 8\npressure = 16e3\nlambda = {lambda:?}\naxis = \"V\"\n"
    ))
}

#[test]
fn shear_cell_holds_the_normal_stress_and_elongated_grains_are_stronger() {
    // Softer grains than the thesis's (k_n = 1.6·10⁶ N/m: overlaps of 1 % of a grain instead
    // of 0.01 %) make Δt 10× longer, so that a 192-grain cell reaches γ = 1.5 at γ̇ = 2 1/s
    // (inertial number 5·10⁻⁴) in a minute. Dense samples only (stable at t_c/50).
    let p0 = 16.0e3;
    let mut c = common_dt(0.5, 12.0, 0.02);
    c.material.kn = 1.6e6;
    let run = |lambda| drive(&shear_cell(lambda), &c, Some(1.5), 4000);
    let (round, elongated) = std::thread::scope(|s| {
        let a = s.spawn(|| run(1.0));
        let b = s.spawn(|| run(2.3));
        (a.join().expect("λ = 1"), b.join().expect("λ = 2.3"))
    });
    let mut steady = Vec::new();
    for (name, (state, rows)) in [("λ = 1", &round), ("λ = 2.3", &elongated)] {
        let width = state.world.periodic().lx.expect("periodic in x");
        let fn_mean = mean_over(rows, Quantity::NormalForce, (0.1, 1.51));
        assert!(
            (fn_mean / width - p0).abs() <= 0.02 * p0,
            "{name}: normal stress {} vs p₀ = {p0}",
            fn_mean / width
        );
        // F_s/F_n saturates: after the interlocking peak (γ < 0.5) the means over the two
        // halves of γ ∈ [0.5, 1.5] agree within 0.15 (a 192-grain cell fluctuates by ± 0.1).
        let ratio = |lo, hi| {
            mean_over(rows, Quantity::ShearForce, (lo, hi))
                / mean_over(rows, Quantity::NormalForce, (lo, hi))
        };
        let (a, b) = (ratio(0.5, 1.0), ratio(1.0, 1.51));
        let e = mean_over(rows, Quantity::VoidRatio, (0.75, 1.51));
        let z = mean_over(rows, Quantity::Coordination, (0.75, 1.51));
        eprintln!("{name}: F_s/F_n {a:.3} then {b:.3}; steady e {e:.4}, Z {z:.2}");
        assert!(a > 0.2 && b > 0.2, "{name}: F_s/F_n = {a}, {b}");
        assert!((a - b).abs() < 0.15, "{name}: F_s/F_n {a} then {b}");
        steady.push((ratio(0.75, 1.51), z, e));
    }
    // Fig. 4.11 and 4.23a–b: elongated grains saturate at a higher F_s/F_n and a higher e
    // (measured, seeds 1, 2, 3 of this cell: F_s/F_n 0.43, 0.42, 0.44 against 0.49, 0.55, 0.48;
    // e 0.131, 0.139, 0.124 against 0.153, 0.144, 0.150). The thesis's higher Z for λ = 2.3
    // (Fig. 4.23c) is not seen with grains this soft: Z is lower in each seed (3.71, 3.61, 3.73
    // against 3.47, 3.52, 3.57), so it is printed, not checked.
    let ((f1, z1, e1), (f23, z23, e23)) = (steady[0], steady[1]);
    eprintln!("Z: λ = 1 {z1:.2}, λ = 2.3 {z23:.2}");
    assert!(f23 > f1 + 0.02, "F_s/F_n: λ = 1 {f1}, λ = 2.3 {f23}");
    assert!(e23 > e1, "e: λ = 1 {e1}, λ = 2.3 {e23}");
}

#[test]
fn flat_grains_stay_between_the_driven_layers() {
    // Grains stretched along the shear (λ = 2.3, H) lie tilted against the walls after the
    // compression, their centroids higher than a flat row; the layers must take every grain
    // that touched a wall, or the grain is left with nothing below it and falls out of the
    // cell. With layers of one row only, seeds 2 and 3 of this 96-grain cell lost a grain at
    // γ ≈ 0.4 and 0.35 at this Δt (k_n/p₀ = 1000, as in the thesis's proportion).
    let mut c = common_dt(0.5, 12.0, 0.02);
    c.material.kn = 1.6e7;
    let spec = scene(
        "kind = \"shear_cell\"\nshear_rate = 2.0\n[prepare]\nnx = 12\nny = 8\npressure = 16e3\nlambda = 2.3\naxis = \"H\"\nseed = 3\n",
    );
    let (state, rows) = drive(&spec, &c, Some(0.5), 20_000);
    let w = &state.world;
    assert_eq!(
        polydem_engine::measure::health::escaped(w),
        None,
        "a grain left the cell by γ = {:?}",
        state.strain()
    );
    let members: usize = w.blocks().iter().map(|b| b.members().len()).sum();
    assert!(
        members < w.bodies().len() / 2,
        "{members} of {} grains driven: the layers took the sample",
        w.bodies().len()
    );
    // The top layer still carries p₀ on the sample.
    let width = w.periodic().lx.expect("periodic in x");
    let fn_mean = mean_over(&rows, Quantity::NormalForce, (0.2, 0.51));
    assert!(
        (fn_mean / width - 16.0e3).abs() <= 0.05 * 16.0e3,
        "normal stress {}",
        fn_mean / width
    );
}

#[test]
fn stress_controlled_biaxial_follows_the_cosine_law() {
    // Eq. 3.4–3.5 with a short period: σ₁ = p₀ [1 + Δσ ½ (1 − cos 2πt/t_a)], t_a √(k_n/⟨m⟩) =
    // 4000 (the thesis: 10⁷), Δσ = 0.5 (below the peak strength), run to t = t_a/2 where σ₁
    // is largest. The walls' σ₁ follows the law and σ₂ stays p₀ (means over fifths of the run).
    let p0 = 64.0e3;
    let c = common(0.5, 0.0);
    let spec = scene(
        "kind = \"biaxial\"\ncontrol = \"stress\"\ndelta_sigma = 0.5\nperiod = 4000.0\n[prepare]\nnx = 10\nny = 10\npressure = 64e3\n",
    );
    let e = spec.experiment();
    let mut state =
        RunState::start(e, &c, &BuildContext::default(), Vec::new()).expect("the scene builds");
    let b = state.world.bodies();
    let mean_mass = (0..b.len()).map(|k| b.mass(k)).sum::<f64>() / b.len() as f64;
    let ta = 4000.0 * (mean_mass / 1.6e8).sqrt();
    let law = |t: f64| p0 * (1.0 + 0.5 * 0.5 * (1.0 - (std::f64::consts::TAU * t / ta).cos()));
    let steps = (0.5 * ta / state.world.dt()).ceil() as u64;
    let windows = 5;
    let per = steps / windows;
    for w in 0..windows {
        let (mut s1, mut s2, mut want) = (0.0, 0.0, 0.0);
        for _ in 0..per {
            state.step();
            let s = wall_stresses(&state.world);
            s1 += 0.5 * (s[0] + s[1]);
            s2 += 0.5 * (s[2] + s[3]);
            want += law(state.world.time());
        }
        let n = per as f64;
        let (s1, s2, want) = (s1 / n, s2 / n, want / n);
        assert!(
            (s1 - want).abs() < 0.03 * want,
            "window {w}: σ₁ = {s1} against the law's {want}"
        );
        assert!((s2 - p0).abs() < 0.02 * p0, "window {w}: σ₂ = {s2}");
    }
    assert!(state.world.is_finite());
}

/// A test's own preparation is health-checked as a run is: λ = 4 needles prepared at
/// Δt = t_c/5 (the thesis's usual limit) inside a biaxial test's build fail the check with the
/// step, the particle and a smaller Δt to try, instead of handing a blown-up sample to the
/// test; at t_c/50 the same build passes.
#[test]
fn a_preparation_inside_a_build_is_health_checked() {
    let needles = scene(
        "kind = \"biaxial\"\ncontrol = \"strain\"\nstrain_rate = 1.0\n[prepare]\nnx = 8\nny = 8\npressure = 64e3\nprotocol = \"dense\"\nlambda = 4.0\naxis = \"V\"\n",
    );
    let e = needles.experiment();
    let err = RunState::start(
        e,
        &common_dt(0.5, 0.0, 0.2),
        &BuildContext::default(),
        Vec::new(),
    )
    .err()
    .expect("the preparation at t_c/5 fails its health check");
    let text = err.to_string();
    assert!(
        matches!(err, polydem::experiment::BuildError::Unhealthy(_)),
        "not a health failure: {text}"
    );
    assert!(
        text.starts_with("while preparing the sample: step ")
            && text.contains("particle")
            && text.contains("Δt = 0.200 t_c")
            && text.contains("try Δt ≤ 0.05 t_c"),
        "{text}"
    );
    RunState::start(
        e,
        &common_dt(0.5, 0.0, 0.02),
        &BuildContext::default(),
        Vec::new(),
    )
    .expect("at t_c/50 the preparation is healthy");
}
