//! Unit tests of the analyses' charts, command line and fits.

use super::*;
use crate::report::chapter3::data::Row;
use clap::Parser;

/// Two runs of power-law energies (α = 2.5 above 1e-5 J) at unit intervals.
fn power_law_events() -> Events {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut events = Events::default();
    for run in [3, 5] {
        let list = (0..400)
            .map(|k| Event {
                time: k as f64,
                energy: 1e-5 * (1.0 - rng.random::<f64>()).powf(-1.0 / 1.5),
                strain: 0.0,
            })
            .collect();
        events.by_run.insert(run, list);
    }
    events
}

#[test]
fn the_gutenberg_richter_chart_has_each_run_and_the_pool_with_its_fit_in_its_colour() {
    let chart = gutenberg_richter_chart(&power_law_events(), 5);
    assert!(chart.log_x && chart.log_y);
    let data: Vec<&crate::plot::Series> = chart.series.iter().filter(|s| s.markers).collect();
    let fits: Vec<&crate::plot::Series> = chart.series.iter().filter(|s| s.dashed).collect();
    assert_eq!(data.len(), 3, "run 3, run 5, pooled");
    assert_eq!(fits.len(), 3);
    assert!(data[0].label.starts_with("run 3 (400 events)"));
    assert!(data[2].label.starts_with("pooled (800 events)"));
    for (d, f) in data.iter().zip(&fits) {
        assert_eq!(d.colour, f.colour, "{} and {}", d.label, f.label);
        // The fitted line is p(E) ∝ E^−α with α near 2.5, and it passes through the data.
        let (a, b) = (f.points[0], f.points[1]);
        let slope = (b.1 / a.1).ln() / (b.0 / a.0).ln();
        assert!((slope + 2.5).abs() < 0.25, "{}: slope {slope}", f.label);
        let near = d
            .points
            .iter()
            .min_by(|p, q| (p.0 / a.0).ln().abs().total_cmp(&(q.0 / a.0).ln().abs()))
            .expect("bins");
        let fit_there = a.1 * (near.0 / a.0).powf(slope);
        assert!(
            (near.1 / fit_there).ln().abs() < 0.5,
            "{}: density {} against the fit's {fit_there}",
            d.label,
            near.1
        );
    }
    let colours: std::collections::BTreeSet<_> =
        data.iter().map(|d| format!("{:?}", d.colour)).collect();
    assert_eq!(colours.len(), 3, "each run its own colour");
}

#[test]
fn the_omori_chart_has_one_density_per_run_and_the_pool() {
    let chart = omori_chart(&power_law_events(), 1.0);
    let markers: Vec<_> = chart.series.iter().filter(|s| s.markers).collect();
    assert_eq!(markers.len(), 3);
    assert!(markers.iter().all(|s| !s.points.is_empty()));
    assert!(markers[0].label.starts_with("run 3"));
    assert!(markers[2].label.starts_with("pooled"));
    // Each density with a fit is followed by its fitted curve c/(1+t)^p, dashed, which runs
    // through the binned density: within a factor 3 at the first, most populated, bin.
    for pair in chart.series.windows(2) {
        let (m, line) = (&pair[0], &pair[1]);
        if !m.markers || line.markers {
            continue;
        }
        assert!(line.label.contains(": p = "), "{}", line.label);
        assert!(
            line.points.windows(2).all(|w| w[1].1 < w[0].1),
            "decreasing"
        );
        let at = |t: f64| {
            line.points
                .iter()
                .min_by(|a, b| {
                    (a.0.ln() - t.ln())
                        .abs()
                        .total_cmp(&(b.0.ln() - t.ln()).abs())
                })
                .map(|p| p.1)
                .unwrap_or(f64::NAN)
        };
        let (t, d) = m.points[0];
        assert!(
            (at(t) / d).ln().abs() < 3f64.ln(),
            "{t}: {} against {d}",
            at(t)
        );
    }
    assert!(
        chart.series.iter().any(|s| !s.markers),
        "at least one fitted curve"
    );
    // Every density is positive: drawable on the log axes.
    assert!(chart
        .series
        .iter()
        .flat_map(|s| &s.points)
        .all(|p| p.0 > 0.0 && p.1 > 0.0));
}

#[test]
fn the_critical_state_chart_draws_the_fitted_line_through_the_steady_points_in_kn_per_m() {
    let run = |id, protocol: &str| PackingRun {
        id,
        kind: Some("biaxial".into()),
        mu: Some(0.5),
        protocol: Some(protocol.into()),
        ..PackingRun::default()
    };
    let runs = [run(1, "dense"), run(2, "loose"), run(3, "loose")];
    let (e_ref, n, p_ref, m) = (0.35, 0.02, 20e3, 0.86);
    let e = |p: f64| e_ref * (-n * p / p_ref).exp();
    let point = |run, p: f64| SteadyPoint {
        run,
        p0: None,
        p: Some(p),
        q: Some(m * p),
        e: Some(e(p)),
        fabric: None,
        z: None,
    };
    let points = [point(1, 20e3), point(2, 100e3), point(3, 400e3)];
    let mut csl = models::csl(&points);
    let fit = csl.fit.as_mut().expect("a line").as_mut().expect("fitted");
    assert!((fit.e_ref - e_ref).abs() < 1e-12 && (fit.n - n).abs() < 1e-12);
    assert_eq!(fit.p_ref, p_ref, "p′_ref: the lowest p′_cs without p₀");
    let ratio = models::stress_ratio(&points).expect("M");
    assert!((ratio.m - m).abs() < 1e-12);
    let charts = crate::report::chapter3::figures::critical_state_chart(&runs, &csl, Some(&ratio))
        .expect("charts");
    assert_eq!(charts.len(), 2, "e–p′ and q–p′");
    let [voids, stresses] = [&charts[0], &charts[1]];
    let markers: Vec<_> = voids.series.iter().filter(|s| s.markers).collect();
    assert_eq!(markers.len(), 2, "dense and loose");
    assert!(markers[0].label.starts_with("dense, μ = 0.5 (1 runs)"));
    assert_eq!(markers[1].points.len(), 2);
    let line = voids
        .series
        .iter()
        .find(|s| s.dashed)
        .expect("the fitted line");
    assert_eq!(line.colour, crate::plot::Colour::Black);
    for &(p, e_line) in &line.points {
        assert!((e_line - e(p * 1e3)).abs() < 1e-9, "in kN/m: {p}");
    }
    for s in &markers {
        for &(p, e_point) in &s.points {
            assert!((e_point - e(p * 1e3)).abs() < 1e-12);
        }
    }
    let line = stresses.series.iter().find(|s| s.dashed).expect("q = M p′");
    assert_eq!(line.points[0], (0.0, 0.0));
    assert!((line.points[1].1 - m * 400.0).abs() < 1e-9);
    assert!(line
        .label
        .contains(&format!("{:.1}°", (m / 2.0f64).asin().to_degrees())));

    let err =
        crate::report::chapter3::figures::critical_state_chart(&runs, &models::csl(&[]), None)
            .expect_err("nothing to draw");
    assert!(
        err.to_string().contains("no run reached a steady state"),
        "{err}"
    );
}

#[test]
fn command_line_defaults_are_the_library_defaults() {
    let cli =
        crate::cli::Cli::try_parse_from(["polydem", "analyze", "critical-state"]).expect("parses");
    let crate::cli::Command::Analyze(args) = cli.command else {
        panic!("not analyze")
    };
    let Analysis::CriticalState(a) = args.analysis else {
        panic!("not critical-state")
    };
    assert_eq!(a.steady.tolerance, critical_state::DEFAULT_TOLERANCE);
    assert_eq!(a.steady.window, critical_state::DEFAULT_MIN_SPAN);
    assert!(a.select.r#where.is_none());
}

#[test]
fn a_run_of_one_pressure_has_phi_from_c_zero() {
    let row = |strain: f64, p: f64, q: f64| Row {
        strain: Some(strain),
        p: Some(p),
        q: Some(q),
        ..Row::default()
    };
    let run = PackingRun {
        id: 1,
        kind: Some("biaxial".into()),
        p0: Some(100e3),
        p0_source: Some("parameter".into()),
        mu: Some(0.5),
        rows: vec![
            row(0.0, 100e3, 0.0),
            row(0.05, 150e3, 100e3),
            row(0.1, 140e3, 70e3),
        ],
        ..PackingRun::default()
    };
    let sections = mohr_coulomb_fits(&[run]);
    let peak = &sections[0].fits[0].result;
    assert_eq!(peak["peak_strain"], json!(0.05));
    assert_eq!(peak["sigma_1"], json!(200e3));
    assert_eq!(peak["sigma_2"], json!(100e3));
    let group = &sections[1].fits[0].result;
    let phi = group["phi_peak"].as_f64().expect("phi");
    assert!((phi - (1.0f64 / 3.0).asin().to_degrees()).abs() < 1e-9);
    assert_eq!(group["cohesion_assumed_zero"], json!(true));
    assert!(group["note"].is_string());
    assert!(sections[2].fits[0].result["error"].is_string());
}

/// A frictionless sample's sin φ fluctuates about its mean with no peak above it: the mean of
/// the deviator stress past ε₁ = 0.02 gives the thesis's φ at φ_micro = 0, the largest sample
/// lies above it by the fluctuations.
#[test]
fn phi_mean_averages_the_deviator_stress_past_the_elastic_rise() {
    // σ₂ = 100 kPa; σ₁ − σ₂ alternates 15 and 25 kPa from ε₁ = 0.02 on, after a rise that the
    // mean must leave out.
    let mut rows = vec![Row {
        strain: Some(0.01),
        sigma_1: Some(190e3),
        sigma_2: Some(100e3),
        ..Row::default()
    }];
    for k in 0..20 {
        let dev = if k % 2 == 0 { 15e3 } else { 25e3 };
        rows.push(Row {
            strain: Some(0.02 + 0.01 * k as f64),
            sigma_1: Some(100e3 + dev),
            sigma_2: Some(100e3),
            sin_phi: Some(dev / (200e3 + dev)),
            ..Row::default()
        });
    }
    rows[0].sin_phi = Some(90e3 / 290e3);
    let run = PackingRun {
        id: 1,
        kind: Some("biaxial".into()),
        p0: Some(100e3),
        p0_source: Some("parameter".into()),
        mu: Some(0.0),
        rows,
        ..PackingRun::default()
    };
    let sections = mohr_coulomb_fits(&[run]);
    let peak = &sections[0].fits[0].result;
    let expected = (20e3f64 / 220e3).asin().to_degrees();
    let phi_mean = peak["phi_mean"].as_f64().expect("phi_mean");
    assert!(
        (phi_mean - expected).abs() < 1e-9,
        "{phi_mean} against {expected}"
    );
    // The sin φ of the samples past 0.02: 15/215 and 25/225, half each.
    let (a, b) = (15.0 / 215.0, 25.0 / 225.0);
    let sd = ((a - b) / 2.0f64).abs() * (20.0f64 / 19.0).sqrt();
    let got = peak["sin_phi_sd"].as_f64().expect("sd");
    assert!((got - sd).abs() < 1e-12, "{got} against {sd}");
    // The peak is the elastic rise's sample, far above the mean.
    assert_eq!(peak["peak_strain"], json!(0.01));
    assert!(peak["phi_mobilised"].as_f64().expect("peak") > phi_mean + 5.0);
    // The group of its μ carries the mean of its runs' φ_mean: here the one run's.
    assert_eq!(sections[1].fits[0].result["phi_mean"], json!(phi_mean));
    assert!(sections[1].fits[0].result["phi_mean_se"].is_null());
}
