//! `polydem report chapter5`: the thesis's Chapter 5 (Secs. 5.3–5.6, Figs. 5.5–5.14) computed
//! from a database's slow-shear runs and written as one markdown page with its figures, next to
//! the thesis's numbers.
//!
//! Every run's catalogue is rebuilt from its recorded signal ([`crate::analysis::catalogue`])
//! under each definition of E_k⁰ ([`stats::LevelRule`]), so that the page shows what each
//! definition does to the same simulation; the online catalogue is compared with the
//! rebuilt one under its own rule.

pub mod data;
mod figures;
pub mod stats;

use data::RunData;
use stats::{LevelRule, Levels, RuleResult};
use std::fmt::Write as _;
use std::path::Path;

/// The thesis's numbers (Secs. 5.4–5.6) for a sample, by shape.
struct Thesis {
    c: &'static str,
    p: &'static str,
    q: &'static str,
    ratio: &'static str,
}

fn thesis(run: &RunData) -> Thesis {
    match (run.lambda == 1.0, run.axis.as_str()) {
        (true, _) => Thesis {
            c: "0.87",
            p: "1.57",
            q: "−42.1",
            ratio: "0.39 ± 0.05",
        },
        (false, "H") => Thesis {
            c: "0.82–0.89",
            p: "0.83",
            q: "−30.78",
            ratio: "≈ 0.48 ± 0.04",
        },
        _ => Thesis {
            c: "0.82–0.89",
            p: "1.61",
            q: "−28.6",
            ratio: "≈ 0.48 ± 0.063",
        },
    }
}

/// One run's whole report.
pub struct RunReport {
    /// The run.
    pub run: RunData,
    /// Its three levels.
    pub levels: Levels,
    /// Its catalogue under each rule that could be measured, every reading.
    pub rules: Vec<RuleResult>,
    /// The main rule's catalogue read every 2nd, 4th, 8th reading.
    pub strides: Vec<RuleResult>,
    /// Sec. 5.6 under the main rule.
    pub weakening: Option<stats::Weakening>,
    /// α and p against the end of the strain window.
    pub convergence: Vec<stats::WindowFit>,
    /// The online catalogue rebuilt under its own level: (online events, rebuilt events, equal
    /// energies and times, the offline median rule gives the online level bit for bit).
    pub online_check: Option<(usize, usize, bool, bool)>,
}

impl RunReport {
    /// The main rule's result.
    pub fn main(&self, rule: LevelRule) -> Option<&RuleResult> {
        self.rules.iter().find(|r| r.rule == rule)
    }
}

/// Compute the report of one run, the main rule `main`; `given` an E_k⁰ of the user's (J).
pub fn analyse(run: RunData, main: LevelRule, layers: usize, given: Option<f64>) -> RunReport {
    let levels = stats::levels(&run, layers, given);
    let window = stats::detection_window(&run).to_vec();
    let seed = run.id as u64;
    let rules: Vec<RuleResult> = LevelRule::ALL
        .iter()
        .filter_map(|&rule| {
            let level = levels.of(rule)?;
            Some(stats::rule_result(
                &window,
                run.interval,
                rule,
                level,
                1,
                seed,
            ))
        })
        .collect();
    let main_level = levels.of(main);
    let strides = main_level
        .map(|level| {
            [2, 4, 8]
                .iter()
                .map(|&s| stats::rule_result(&window, run.interval, main, level, s, seed))
                .collect()
        })
        .unwrap_or_default();
    let main_events = rules
        .iter()
        .find(|r| r.rule == main)
        .map(|r| r.events.clone())
        .unwrap_or_default();
    let weakening = stats::weakening(&window, &main_events, 12);
    let mut ends: Vec<f64> = (1..)
        .map(|k| run.discard_strain + 0.2 * k as f64)
        .take_while(|&e| e < run.strain_reached + 1e-9)
        .collect();
    if ends.last().is_none_or(|&e| e < run.strain_reached - 0.05) {
        ends.push(run.strain_reached);
    }
    let convergence = stats::convergence(&main_events, &ends);
    let online_check = run.online.first().map(|first| {
        let rebuilt = crate::analysis::catalogue::detect(&window, first.threshold, run.interval, 1);
        let same = rebuilt.len() == run.online.len()
            && rebuilt
                .iter()
                .zip(&run.online)
                .all(|(a, b)| a.released_energy == b.energy && a.start_time == b.time);
        let level = levels.median == Some(first.threshold);
        (run.online.len(), rebuilt.len(), same, level)
    });
    RunReport {
        run,
        levels,
        rules,
        strides,
        weakening,
        convergence,
        online_check,
    }
}

fn num(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "–".into(),
    }
}

fn sci(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.2e}"),
        _ => "–".into(),
    }
}

fn pm(v: Option<(f64, f64)>, digits: usize) -> String {
    match v {
        Some((x, s)) if x.is_finite() => format!("{x:.digits$} ± {s:.digits$}"),
        _ => "–".into(),
    }
}

/// Write the report of `reports` into `out` (the markdown `chapter5.md` and its figures),
/// `command` being the command line that made it.
pub fn write(
    reports: &[RunReport],
    main: LevelRule,
    out: &Path,
    command: &str,
) -> anyhow::Result<std::path::PathBuf> {
    std::fs::create_dir_all(out)?;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Chapter 5 reproduced: avalanches in the periodic shear cell\n"
    );
    let _ = writeln!(
        md,
        "Made by `{command}` (polydem {}). Main definition of E_k⁰: `{}`; the other \
         definitions are shown beside it. Thesis numbers from Secs. 5.4–5.6.\n",
        env!("CARGO_PKG_VERSION"),
        main.name()
    );
    let _ = writeln!(md, "## Runs\n");
    let _ = writeln!(
        md,
        "| run | sample | γ̇ (1/s) | Δt (s) | spring | status | γ reached | wall time | readings Δt (s) |\n|---|---|---|---|---|---|---|---|---|"
    );
    for r in reports {
        let x = &r.run;
        let _ = writeln!(
            md,
            "| {} | {} | {:.3e} | {} | {} | {} | {:.3} | {} | {:.3} |",
            x.id,
            x.label(),
            x.shear_rate,
            x.dt,
            x.tangential,
            x.status,
            x.strain_reached,
            x.wall_seconds
                .map_or("–".into(), |s| format!("{:.0} min", s / 60.0)),
            x.interval
        );
    }

    let _ = writeln!(md, "\n## Thesis against polydem\n");
    let _ = writeln!(
        md,
        "Main definition `{}`, every reading. c: the thesis's least-squares line through all \
         log bins (5 per decade); c_tail: the Poisson-weighted line through the bins above the \
         maximum-likelihood x_min; α: maximum likelihood above x_min (c ≈ α − 1). p: Omori by \
         maximum likelihood with t in s, by least squares through the log-binned n(t), and (p tail) by \
         maximum likelihood over the decay past the peak of n(t), t ≥ t_min chosen by the KS distance. q tail: \
         the slope of P(A_E | Δτ/Δγ) per decade of stiffness over the bins from the most \
         populated one up, in the units of P(A_E | x): events per increment, as the thesis defines \
         P(A_E).\n",
        main.name()
    );
    let _ = writeln!(
        md,
        "| sample | events | decades | c (thesis) | c | c_tail | α − 1 | p (thesis) | p ML | p binned | p tail (t_min s) | q (thesis) | q tail | F_s/F_n at failure (thesis) | F_s/F_n at failure |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in reports {
        let t = thesis(&r.run);
        let Some(m) = r.main(main) else {
            let _ = writeln!(
                md,
                "| {} | no level | | | | | | | | | | | | |",
                r.run.label()
            );
            continue;
        };
        let w = r.weakening.as_ref();
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.run.label(),
            m.gr.n,
            m.gr.decades,
            t.c,
            pm(m.gr.c_all.as_ref().map(|c| (c.c, c.c_se)), 2),
            pm(m.gr.c_tail.as_ref().map(|c| (c.c, c.c_se)), 2),
            pm(m.gr.fit.as_ref().map(|f| (f.alpha - 1.0, f.alpha_se)), 2),
            t.p,
            pm(m.omori.ml.as_ref().map(|f| (f.p, f.p_se)), 2),
            pm(m.omori.binned, 2),
            m.omori.tail.as_ref().map_or("–".into(), |f| format!(
                "{:.2} ± {:.2} ({:.0})",
                f.alpha, f.alpha_se, f.xmin
            )),
            t.q,
            pm(w.and_then(|w| w.q_tail.as_ref()).map(|q| (q.q, q.q_se)), 3),
            t.ratio,
            w.and_then(|w| w.ratio_at_failure)
                .map_or("–".into(), |(m, s)| format!("{m:.3} ± {s:.3}")),
        );
    }

    let _ = writeln!(md, "\n## E_k⁰: the three definitions (Sec. 5.3)\n");
    let _ = writeln!(
        md,
        "`profile`: the kinetic energy of the mean velocity profile measured from the kept \
         states' displacements over the steady window (the thesis's definition); `affine`: the \
         same for the linear profile γ̇ (y − y_c); `median`: 3 × the median E_k over the \
         calibration strain (the online default); `given`: `--threshold`. 'above' is the fraction of readings above the \
         level: near 1 the level lies under the floor of E_k between events and events merge.\n"
    );
    let _ = writeln!(
        md,
        "| sample | rule | E_k⁰ (J) | above | events | E_r min … max (J) | α ± se (x_min) | GoF p | R vs lognormal (p; the lognormal's σ) | p ML |\n|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in reports {
        for m in &r.rules {
            let e = &m.gr;
            let (lo, hi) = m
                .events
                .iter()
                .map(|e| e.released_energy)
                .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.3} | {} | {} … {} | {} | {} | {} | {} |",
                r.run.label(),
                m.rule.name(),
                sci(Some(m.level)),
                m.above,
                m.events.len(),
                sci(Some(lo)),
                sci(Some(hi)),
                e.fit.as_ref().map_or("–".into(), |f| format!(
                    "{:.2} ± {:.2} ({:.1e}, {} events)",
                    f.alpha, f.alpha_se, f.xmin, f.n_tail
                )),
                num(e.gof_p, 2),
                e.lognormal.as_ref().map_or("–".into(), |l| format!(
                    "{:.2} ({:.2}; σ = {:.2})",
                    l.ratio, l.p, l.sigma
                )),
                pm(m.omori.ml.as_ref().map(|f| (f.p, f.p_se)), 2),
            );
        }
        if let Some((online, rebuilt, same, level)) = r.online_check {
            let _ = writeln!(
                md,
                "| {} | online catalogue | {} | | {online} | rebuilt from the samples: {rebuilt} events, {}; {} | | | | |",
                r.run.label(),
                sci(r.run.online.first().map(|e| e.threshold)),
                if same { "identical E_r and times" } else { "different" },
                if level { "the median rule gives the online E_k⁰" } else { "the median rule's E_k⁰ differs from the online one" }
            );
        }
    }

    let _ = writeln!(md, "\n## The reading interval (Eq. 5.2)\n");
    let _ = writeln!(
        md,
        "E_r = Σ E_k over an event's readings, so it depends on the interval between readings; \
         the same run under the main rule, read every k-th reading:\n"
    );
    let _ = writeln!(
        md,
        "| sample | interval (s) | events | median E_r (J) | α ± se | c |\n|---|---|---|---|---|---|"
    );
    for r in reports {
        for m in r.main(main).into_iter().chain(&r.strides) {
            let mut e: Vec<f64> = m.events.iter().map(|e| e.released_energy).collect();
            e.sort_by(f64::total_cmp);
            let _ = writeln!(
                md,
                "| {} | {:.2} | {} | {} | {} | {} |",
                r.run.label(),
                r.run.interval * m.stride as f64,
                m.events.len(),
                sci(e.get(e.len() / 2).copied()),
                pm(m.gr.fit.as_ref().map(|f| (f.alpha, f.alpha_se)), 2),
                pm(m.gr.c_all.as_ref().map(|c| (c.c, c.c_se)), 2),
            );
        }
    }

    let _ = writeln!(md, "\n## Omori: the unit of t (Eq. 5.3)\n");
    let _ = writeln!(
        md,
        "n(t) = c/(1+t)^p is not scale-free: the 1 fixes a time unit, which the thesis does not \
         state. p by maximum likelihood (untruncated, and truncated at the longest waiting time) \
         with t in s, in readings and in the thesis's increments dt = dγ/γ̇ (128 s at its rate), \
         main rule:\n\n| sample | unit (s) | aftershocks | p ML | p ML truncated |\n|---|---|---|---|---|"
    );
    for r in reports {
        let Some(m) = r.main(main) else { continue };
        let timed: Vec<(f64, f64)> = m
            .events
            .iter()
            .map(|e| (e.start_time, e.released_energy))
            .collect();
        let t_max = crate::analysis::omori::waiting_times(&timed, 1.0)
            .unwrap_or_default()
            .into_iter()
            .fold(0.0, f64::max);
        for unit in [1.0, r.run.interval, stats::DGAMMA / r.run.shear_rate] {
            if !(unit > 0.0 && unit.is_finite()) {
                continue;
            }
            let fit = crate::analysis::omori::fit(&timed, unit, None).ok();
            let truncated = (t_max > 0.0)
                .then(|| crate::analysis::omori::fit(&timed, unit, Some(t_max)).ok())
                .flatten();
            let _ = writeln!(
                md,
                "| {} | {:.3} | {} | {} | {} |",
                r.run.label(),
                unit,
                m.omori.aftershocks,
                pm(fit.as_ref().map(|f| (f.p, f.p_se)), 2),
                pm(truncated.as_ref().map(|f| (f.p, f.p_se)), 2),
            );
        }
    }

    let _ = writeln!(md, "\n## Convergence with the strain window\n");
    let _ = writeln!(
        md,
        "Events from the end of calibration to γ_end, main rule:\n\n| sample | γ_end | events | α ± se | p ML |\n|---|---|---|---|---|"
    );
    for r in reports {
        for w in &r.convergence {
            let _ = writeln!(
                md,
                "| {} | {:.2} | {} | {} | {} |",
                r.run.label(),
                w.end,
                w.events,
                pm(w.alpha.as_ref().map(|f| (f.alpha, f.alpha_se)), 2),
                pm(w.omori.as_ref().map(|f| (f.p, f.p_se)), 2),
            );
        }
    }

    let _ = writeln!(md, "\n## Weakening and stability (Sec. 5.6)\n");
    let _ = writeln!(
        md,
        "Increments dγ = {}; P(A_E) = events / increments as the thesis defines it.\n\n| sample | increments | events | P(A_E) | q ± se (per decade, all bins) | q tail | slope of P(A_E given F_s/F_n) | F_s/F_n at failure | r(n_s, stiffness) | r(log E_r, stiffness) |\n|---|---|---|---|---|---|---|---|---|---|",
        stats::DGAMMA
    );
    for r in reports {
        if let Some(w) = &r.weakening {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.3} | {} | {} | {} | {} | {} | {} |",
                r.run.label(),
                w.increments,
                w.events,
                w.p_event,
                pm(w.q.as_ref().map(|q| (q.q, q.q_se)), 3),
                pm(w.q_tail.as_ref().map(|q| (q.q, q.q_se)), 3),
                pm(w.ratio_slope, 2),
                w.ratio_at_failure
                    .map_or("–".into(), |(m, s)| format!("{m:.3} ± {s:.3}")),
                num(w.r_sliding_stiffness, 2),
                num(w.r_energy_stiffness, 2),
            );
        }
    }

    let _ = writeln!(md, "\n## Figures\n");
    for (file, caption) in figures::write_all(reports, main, out)? {
        let _ = writeln!(md, "![{caption}]({file})\n\n*{caption}*\n");
    }
    let path = out.join("chapter5.md");
    std::fs::write(&path, md)?;
    Ok(path)
}
