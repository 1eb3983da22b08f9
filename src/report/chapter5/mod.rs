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

/// The runs of one sample that differ only in their lattice seed, their main-rule catalogues
/// pooled (Fig. 5.7a pools seeds): each run keeps its own E_k⁰ and its own Omori sequences, the
/// energies and the waiting times are put together.
pub struct Pooled {
    /// The sample, without the seed.
    pub label: String,
    /// The pooled runs' ids.
    pub runs: Vec<i64>,
    /// Gutenberg–Richter of the pooled energies.
    pub gr: crate::analysis::power_law::GutenbergRichter,
    /// Maximum-likelihood α of each run alone.
    pub alphas: Vec<f64>,
    /// Maximum-likelihood Omori p of the pooled waiting times (t in s).
    pub omori: Option<crate::analysis::omori::OmoriFit>,
}

/// Pool the main-rule catalogues of the runs that share every parameter but the seed, for the
/// samples with at least two such runs, in the order of their first run.
pub fn pool_seeds(reports: &[RunReport], main: LevelRule) -> Vec<Pooled> {
    let mut groups: Vec<(String, Vec<&RunReport>)> = Vec::new();
    for r in reports {
        let label = r.run.sample_label();
        match groups.iter_mut().find(|(l, _)| *l == label) {
            Some((_, g)) => g.push(r),
            None => groups.push((label, vec![r])),
        }
    }
    groups
        .into_iter()
        .filter(|(_, g)| g.len() > 1)
        .map(|(label, g)| {
            let mains: Vec<&RuleResult> = g.iter().filter_map(|r| r.main(main)).collect();
            let energies: Vec<f64> = mains
                .iter()
                .flat_map(|m| m.events.iter().map(|e| e.released_energy))
                .collect();
            let waits: Vec<f64> = mains
                .iter()
                .flat_map(|m| {
                    let timed: Vec<(f64, f64)> = m
                        .events
                        .iter()
                        .map(|e| (e.start_time, e.released_energy))
                        .collect();
                    crate::analysis::omori::waiting_times(&timed, 1.0).unwrap_or_default()
                })
                .collect();
            Pooled {
                label,
                runs: g.iter().map(|r| r.run.id).collect(),
                gr: stats::gutenberg_richter(&energies, g[0].run.id as u64),
                alphas: mains
                    .iter()
                    .filter_map(|m| m.gr.fit.as_ref().map(|f| f.alpha))
                    .collect(),
                omori: crate::analysis::omori::fit_waiting_times(&waits, None).ok(),
            }
        })
        .collect()
}

/// Mean and sample standard deviation.
fn mean_sd(x: &[f64]) -> Option<(f64, f64)> {
    if x.len() < 2 {
        return None;
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Some((mean, var.sqrt()))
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
    section_runs(&mut md, reports);
    section_thesis(&mut md, reports, main);
    section_seeds(&mut md, reports, main);
    section_levels(&mut md, reports);
    section_intervals(&mut md, reports, main);
    section_omori_units(&mut md, reports, main);
    section_omori_ends(&mut md, reports, main);
    section_convergence(&mut md, reports);
    section_weakening(&mut md, reports);
    let _ = writeln!(md, "\n## Figures\n");
    for (file, caption) in figures::write_all(reports, main, out)? {
        let _ = writeln!(md, "![{caption}]({file})\n\n*{caption}*\n");
    }
    let path = out.join("chapter5.md");
    std::fs::write(&path, md)?;
    Ok(path)
}

/// The runs: sample, rate, Δt, spring, how far each got.
fn section_runs(md: &mut String, reports: &[RunReport]) {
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
}

/// The thesis's c, p, q and F_s/F_n at failure (Secs. 5.4–5.6) beside this run's under the main rule.
fn section_thesis(md: &mut String, reports: &[RunReport], main: LevelRule) {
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
}

/// The seeds of one sample pooled (Fig. 5.7a), when there are any.
fn section_seeds(md: &mut String, reports: &[RunReport], main: LevelRule) {
    let pooled = pool_seeds(reports, main);
    if !pooled.is_empty() {
        let _ = writeln!(md, "\n## Seeds pooled (Fig. 5.7a)\n");
        let _ = writeln!(
            md,
            "The runs of a sample that differ only in the lattice seed, main rule: the events of \
             all seeds in one Gutenberg–Richter fit, the waiting times of each run's own Omori \
             sequences in one fit, and the spread of the seeds' own α (mean ± standard \
             deviation), which is the uncertainty a single run's ± se does not show.\n"
        );
        let _ = writeln!(
            md,
            "| sample | runs | events | decades | c | c_tail | α ± se (pooled) | α per seed | α mean ± sd over seeds | p ML (pooled) |\n|---|---|---|---|---|---|---|---|---|---|"
        );
        for p in &pooled {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.1} | {} | {} | {} | {} | {} | {} |",
                p.label,
                p.runs
                    .iter()
                    .map(|id| id.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                p.gr.n,
                p.gr.decades,
                pm(p.gr.c_all.as_ref().map(|c| (c.c, c.c_se)), 2),
                pm(p.gr.c_tail.as_ref().map(|c| (c.c, c.c_se)), 2),
                pm(p.gr.fit.as_ref().map(|f| (f.alpha, f.alpha_se)), 2),
                p.alphas
                    .iter()
                    .map(|a| format!("{a:.2}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                pm(mean_sd(&p.alphas), 2),
                pm(p.omori.as_ref().map(|f| (f.p, f.p_se)), 2),
            );
        }
    }
}

/// Every definition of E_k⁰ (Sec. 5.3) and the catalogue each gives, with the online check.
fn section_levels(md: &mut String, reports: &[RunReport]) {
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
}

/// The catalogue read at every k-th reading: E_r of Eq. 5.2 depends on the interval.
fn section_intervals(md: &mut String, reports: &[RunReport], main: LevelRule) {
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
}

/// Omori's p in three units of t: the 1 of Eq. 5.3 fixes one, which the thesis does not state.
fn section_omori_units(md: &mut String, reports: &[RunReport], main: LevelRule) {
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
}

/// Omori's p with waiting times counted from the mainshock's start and from its end (Sec. 5.5).
fn section_omori_ends(md: &mut String, reports: &[RunReport], main: LevelRule) {
    let _ = writeln!(
        md,
        "\n## Omori: waiting times from the mainshock's start or its end\n"
    );
    let _ = writeln!(
        md,
        "Sec. 5.5 counts \"the time after the mainshock\" without saying from which end of it. \
         Counting from the end takes away each mainshock's duration from its aftershocks' \
         waiting times. Main rule, t in s:\n\n| sample | median mainshock duration (s) | p ML from the start | from the end | p past the peak, from the start | from the end |\n|---|---|---|---|---|---|"
    );
    for r in reports {
        let Some(m) = r.main(main) else { continue };
        let tail = |f: &Option<crate::analysis::power_law::PowerLawFit>| {
            f.as_ref().map_or("–".into(), |f| {
                format!("{:.2} ± {:.2} (t ≥ {:.0} s)", f.alpha, f.alpha_se, f.xmin)
            })
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            r.run.label(),
            m.omori
                .mainshock_duration
                .map_or("–".into(), |d| format!("{d:.2}")),
            pm(m.omori.ml.as_ref().map(|f| (f.p, f.p_se)), 2),
            pm(m.omori.ml_from_end.as_ref().map(|f| (f.p, f.p_se)), 2),
            tail(&m.omori.tail),
            tail(&m.omori.tail_from_end),
        );
    }
}

/// α and p as the strain window grows.
fn section_convergence(md: &mut String, reports: &[RunReport]) {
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
}

/// Sec. 5.6: P(A_E), its decay with the stiffness, F_s/F_n at failure.
fn section_weakening(md: &mut String, reports: &[RunReport]) {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::event::Avalanche;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn run(id: i64, mu: f64, seed: u64) -> RunData {
        RunData {
            id,
            lambda: 1.0,
            axis: "H".into(),
            mu,
            seed,
            ny: 16,
            nx: 16,
            shear_rate: data::THESIS_SHEAR_RATE,
            dt: 0.005,
            tangential: "cundall".into(),
            eps_n: Some(data::THESIS_EPS_N),
            background_damping: 0.0,
            status: "done".into(),
            wall_seconds: None,
            discard_strain: 0.2,
            calibrate_strain: 0.0,
            length: 0.16,
            signal: Vec::new(),
            interval: 0.19,
            online: Vec::new(),
            states: Vec::new(),
            height_range: (0.0, 0.16),
            strain_reached: 1.0,
        }
    }

    /// A report whose main-rule catalogue is `n` power-law energies (α = 1.8 above 10⁻⁹ J)
    /// at exponentially distributed gaps.
    fn report(run: RunData, n: usize, rng: &mut ChaCha8Rng) -> RunReport {
        let mut t = 0.0;
        let events: Vec<Avalanche> = (0..n)
            .map(|_| {
                t += -(1.0 - rng.random::<f64>()).ln() * 50.0;
                let e = 1e-9 * (1.0 - rng.random::<f64>()).powf(-1.0 / 0.8);
                Avalanche {
                    start_step: 0,
                    end_step: 0,
                    start_time: t,
                    duration: 1.0,
                    start_strain: 0.5,
                    peak_kinetic_energy: e,
                    released_energy: e,
                    energy_integral: e,
                    interval: 0.19,
                    threshold: 1e-9,
                    friction_drop: 0.0,
                    stored_energy_drop: 0.0,
                    sliding_before: 0.0,
                    sliding_after: 0.0,
                    stiffness_before: None,
                }
            })
            .collect();
        let energies: Vec<f64> = events.iter().map(|e| e.released_energy).collect();
        let rule = RuleResult {
            rule: LevelRule::Profile,
            level: 1e-9,
            above: 0.5,
            stride: 1,
            gr: stats::gutenberg_richter(&energies, run.id as u64),
            omori: stats::omori_stats(&events),
            events,
        };
        RunReport {
            run,
            levels: Levels {
                profile: None,
                affine: None,
                median: None,
                given: None,
            },
            rules: vec![rule],
            strides: Vec::new(),
            weakening: None,
            convergence: Vec::new(),
            online_check: None,
        }
    }

    #[test]
    fn seeds_of_one_sample_are_pooled_and_other_samples_are_not() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let reports = vec![
            report(run(1, 0.5, 1), 600, &mut rng),
            report(run(2, 5.0, 1), 600, &mut rng),
            report(run(3, 0.5, 2), 900, &mut rng),
            report(
                RunData {
                    nx: 32,
                    ny: 32,
                    ..run(4, 0.5, 3)
                },
                600,
                &mut rng,
            ),
        ];
        assert_eq!(reports[3].run.label(), "λ = 1, μ = 0.5, seed 3, 32 × 32");
        let pooled = pool_seeds(&reports, LevelRule::Profile);
        assert_eq!(pooled.len(), 1, "only μ = 0.5 at 16 × 16 has two seeds");
        let p = &pooled[0];
        assert_eq!(p.label, "λ = 1, μ = 0.5");
        assert_eq!(p.runs, vec![1, 3]);
        assert_eq!(p.gr.n, 1500);
        let alone: Vec<f64> = [&reports[0], &reports[2]]
            .iter()
            .map(|r| r.rules[0].gr.fit.as_ref().expect("fit").alpha)
            .collect();
        assert_eq!(p.alphas, alone);
        let f = p.gr.fit.as_ref().expect("pooled fit");
        assert!((f.alpha - 1.8).abs() < 3.0 * f.alpha_se, "{f:?}");
        let se_alone = reports[2].rules[0].gr.fit.as_ref().expect("fit").alpha_se;
        assert!(f.alpha_se < se_alone, "pooling must narrow the error");
        // Each run's sequences are kept apart: the pooled Omori fit sees the sum of the runs'
        // aftershocks, not sequences spanning two runs.
        let aftershocks: usize = [&reports[0], &reports[2]]
            .iter()
            .map(|r| r.rules[0].omori.aftershocks)
            .sum();
        let omori = p.omori.as_ref().expect("pooled Omori");
        assert_eq!(omori.n_aftershocks, aftershocks, "{omori:?}");
    }
}
