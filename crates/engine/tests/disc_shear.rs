//! The sheared disc cell flows: between its driven layers the gouge's mean velocity rises
//! monotonically from the bottom layer's to the top layer's, and the shear stress the gouge puts
//! on each layer opposes its motion and is steady once the start-up transient has passed.

use polydem_engine::scene::disc_shear;

/// Nominal shear rate (1/s): inertial number I ≈ 10⁻² at the packing's pressure, so that a
/// strain of one takes few steps.
const RATE: f64 = 10.0;

#[test]
fn sheared_disc_cell_has_a_monotone_profile_and_a_steady_shear_stress() {
    let mut w = disc_shear(512, 0.84, 0.01, RATE, 7).expect("disc shear cell");
    let lx = w.periodic().lx.expect("periodic in x");
    let steps_per_strain = (1.0 / (RATE * w.dt())).round() as u64;
    // Start-up: strain 0.3.
    w.run(3 * steps_per_strain / 10);
    let b = w.bodies();
    let free = || (0..b.len()).filter(|&k| !b.is_driven(k));
    let lo = free()
        .map(|k| b.position(k).y)
        .fold(f64::INFINITY, f64::min);
    let hi = free()
        .map(|k| b.position(k).y)
        .fold(f64::NEG_INFINITY, f64::max);
    const BINS: usize = 4;
    let mut sum = [0.0; BINS];
    let mut count = [0usize; BINS];
    // Shear stress on the top layer (the gouge drags it back: τ = −F_x/L_x) and on the bottom
    // one (F_x/L_x), over the first and second half of a strain of 0.7.
    let mut tau = [[0.0; 2]; 2];
    let window = 7 * steps_per_strain / 10;
    for s in 0..window {
        w.step();
        let half = usize::from(s >= window / 2);
        tau[half][0] += w.blocks()[0].force().x / lx;
        tau[half][1] -= w.blocks()[1].force().x / lx;
        if s % 20 == 0 {
            let b = w.bodies();
            for k in (0..b.len()).filter(|&k| !b.is_driven(k)) {
                let u = (b.position(k).y - lo) / (hi - lo);
                let bin = ((u * BINS as f64).floor().max(0.0) as usize).min(BINS - 1);
                sum[bin] += b.velocity(k).x;
                count[bin] += 1;
            }
        }
    }
    let v = w.blocks()[1].velocity_x();
    let profile: Vec<f64> = (0..BINS).map(|i| sum[i] / count[i] as f64).collect();
    assert!(
        profile.windows(2).all(|p| p[0] < p[1]),
        "mean v_x by height (bottom to top) is not increasing: {profile:?}"
    );
    assert!(
        -v < profile[0] && profile[0] < 0.0 && 0.0 < profile[BINS - 1] && profile[BINS - 1] < v,
        "the gouge does not move between the layers' velocities ∓{v}: {profile:?}"
    );
    let half = (window / 2) as f64;
    for (layer, name) in ["bottom", "top"].iter().enumerate() {
        let (first, second) = (tau[0][layer] / half, tau[1][layer] / half);
        assert!(
            first > 0.0 && second > 0.0,
            "shear stress on the {name} layer does not resist its motion: {first}, {second}"
        );
        assert!(
            (first / second - 1.0).abs() < 0.3,
            "shear stress on the {name} layer is not steady: {first} then {second} N/m"
        );
    }
}
