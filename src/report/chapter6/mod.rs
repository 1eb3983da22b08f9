//! `polydem report chapter6`: the thesis's Chapter 6 (Secs. 6.2–6.3, Figs. 6.5–6.9) computed
//! from a database's two-particle relaxation runs and written as one markdown page with its
//! figures, next to the thesis's numbers.
//!
//! The relaxation time t_R of each run is fitted to its E_k envelope (Eq. 6.2); a model (every
//! parameter but Δt, per spring) converges to the closed-form Δt → 0 limit or, where its contact
//! slid, to its smallest step's t_R, and its admissible step T_t (Eq. 6.3) is the largest Δt/t_c
//! from which down t_R stays within the tolerance. Each of the thesis's findings is a row of the
//! side-by-side table, with polydem's value, its uncertainty and the measured reason where they
//! differ.

pub mod data;
pub mod figures;
pub mod models;

use super::num;
use crate::analysis::relaxation::FitWindow;
use data::RelaxationRun;
use models::Model;
use polydem_engine::measure::envelope::DecayFit;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The report of a selection of relaxation runs.
pub struct Report {
    /// The runs.
    pub runs: Vec<RelaxationRun>,
    /// Each run's fit, where its envelope gave one.
    pub fits: Vec<Option<DecayFit>>,
    /// The models, with what they converge to.
    pub models: Vec<Model>,
    /// The relative tolerance of "converged".
    pub tolerance: f64,
    /// The fitted span of each envelope.
    pub window: FitWindow,
}

/// A class of models the thesis discusses apart: the shape, the loading and whether the moving
/// particle rotates.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub struct Class {
    /// `disc` or `polygon`.
    pub shape: String,
    /// `thesis` or `central`.
    pub loading: String,
    /// Whether j rotates.
    pub rotation: bool,
}

impl Class {
    fn of(run: &RelaxationRun) -> Self {
        let text = |k: &str| {
            run.about
                .get(k)
                .and_then(|v| v.as_str())
                .unwrap_or("?")
                .to_string()
        };
        let rotation = match run.about.get("rotation") {
            Some(serde_json::Value::Bool(b)) => *b,
            Some(v) => v.as_i64().is_some_and(|r| r != 0),
            None => false,
        };
        Self {
            shape: text("shape"),
            loading: text("loading"),
            rotation,
        }
    }

    fn label(&self) -> String {
        format!(
            "{}s, {} loading, {}",
            self.shape,
            self.loading,
            if self.rotation {
                "with rotation"
            } else {
                "no rotation"
            }
        )
    }
}

/// What one class and spring measured over its models (the k_n and μ of the selection).
#[derive(Debug, Clone, Serialize)]
pub struct ClassSummary {
    /// The class.
    pub class: Class,
    /// `cundall` or `geometric`.
    pub tangential: String,
    /// Models of the class judged against the closed-form limit (the contact held).
    pub models: usize,
    /// The smallest and largest T_t (Δt/t_c) over those models; `None` where none converged
    /// within the steps run.
    pub admissible: Option<(f64, f64)>,
    /// The next larger step run above the smallest T_t: T_t lies in [admissible, above).
    pub above: Option<f64>,
    /// The largest Δt/t_c run.
    pub max_dt: f64,
    /// The largest |t_R/limit − 1| over every step run.
    pub worst_error: Option<f64>,
    /// The largest relative spread of t_R/t_c across the models at one Δt/t_c (the collapse of
    /// Fig. 6.5b when the models differ in k_n).
    pub collapse: Option<f64>,
    /// The Cundall spring's first-order slope (t_R/limit − 1)/(Δt/t_c), fitted over the steps
    /// with |error| < 0.1, and what k_t t_c/(2 m_r ν_t) predicts (both negative).
    pub slope: Option<(f64, f64)>,
    /// The order p of |error| ∝ (Δt/t_c)^p between the two smallest steps with an error above
    /// 10⁻⁶ (Cundall).
    pub order: Option<f64>,
}

/// The whole page's numbers, also printed by `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Runs in the selection.
    pub runs: usize,
    /// Runs whose envelope gave a fit.
    pub fitted: usize,
    /// Per class and spring.
    pub classes: Vec<ClassSummary>,
    /// Per class: the geometric spring's smallest T_t over Cundall's, and whether it is only a
    /// lower bound (the geometric spring converged at its largest step run).
    pub ratios: Vec<(Class, f64, bool)>,
    /// Models whose contact slid (the limit not reached at the smallest step): (model, spring,
    /// t_R at the smallest step in t_c).
    pub slid: Vec<(String, String, Option<f64>)>,
}

/// Fit every run and find its model's convergence.
pub fn analyse(runs: Vec<RelaxationRun>, window: FitWindow, tolerance: f64) -> Report {
    let fits = models::fits(&runs, window);
    let models = models::models(&runs, &fits, tolerance);
    Report {
        runs,
        fits,
        models,
        tolerance,
        window,
    }
}

impl Report {
    /// The class of a model (that of its first run).
    fn class(&self, m: &Model) -> Class {
        Class::of(&self.runs[m.members[0]])
    }

    /// The models of one class and spring that were judged against the closed-form limit.
    fn held(&self, class: &Class, tangential: &str) -> Vec<&Model> {
        self.models
            .iter()
            .filter(|m| {
                m.tangential == tangential && m.judged_by_limit() && &self.class(m) == class
            })
            .collect()
    }

    /// Every class present, in order.
    fn classes(&self) -> Vec<Class> {
        let mut c: Vec<Class> = self.models.iter().map(|m| self.class(m)).collect();
        c.sort();
        c.dedup();
        c
    }

    /// The page's numbers.
    pub fn summary(&self) -> Summary {
        let mut classes = Vec::new();
        let mut ratios = Vec::new();
        for class in self.classes() {
            let mut smallest = [None, None];
            for (k, spring) in ["cundall", "geometric"].into_iter().enumerate() {
                let held = self.held(&class, spring);
                if held.is_empty() {
                    continue;
                }
                let s = self.class_summary(&class, spring, &held);
                smallest[k] = s.admissible.map(|a| (a.0, s.max_dt));
                classes.push(s);
            }
            if let [Some((c, _)), Some((g, g_max))] = smallest {
                ratios.push((class.clone(), g / c, g >= g_max));
            }
        }
        let slid = self
            .models
            .iter()
            .filter(|m| !m.judged_by_limit())
            .map(|m| {
                let t = m
                    .points
                    .iter()
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map(|p| p.1);
                (m.group.clone(), m.tangential.clone(), t)
            })
            .collect();
        Summary {
            runs: self.runs.len(),
            fitted: self.fits.iter().filter(|f| f.is_some()).count(),
            classes,
            ratios,
            slid,
        }
    }

    fn class_summary(&self, class: &Class, spring: &str, held: &[&Model]) -> ClassSummary {
        let admissible: Vec<f64> = held.iter().filter_map(|m| m.admissible()).collect();
        let lo = admissible.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = admissible.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let max_dt = held.iter().map(|m| m.max_dt).fold(0.0, f64::max);
        let mut steps: Vec<f64> = held
            .iter()
            .flat_map(|m| m.points.iter().map(|p| p.0))
            .collect();
        steps.sort_by(f64::total_cmp);
        steps.dedup();
        let above = (!admissible.is_empty())
            .then(|| steps.iter().copied().find(|&s| s > lo * (1.0 + 1e-9)))
            .flatten();
        // (Δt/t_c, relative error against the limit) of every held model's runs.
        let errors: Vec<(f64, f64)> = held
            .iter()
            .flat_map(|m| {
                let l = m.limit.unwrap_or(f64::NAN);
                m.points.iter().map(move |&(dt, t)| (dt, t / l - 1.0))
            })
            .collect();
        let worst_error = errors.iter().map(|e| e.1.abs()).reduce(f64::max);
        // Fig. 6.5b's collapse is over k_n: models of one μ, which differ in k_n alone.
        let mut by_mu: BTreeMap<Option<u64>, Vec<&Model>> = BTreeMap::new();
        for m in held.iter().copied() {
            let mu = self.runs[m.members[0]]
                .about
                .get("mu")
                .and_then(|v| v.as_f64())
                .map(f64::to_bits);
            by_mu.entry(mu).or_default().push(m);
        }
        let collapse = by_mu
            .values()
            .flat_map(|group| {
                steps.iter().filter_map(move |&s| {
                    let at: Vec<f64> = group
                        .iter()
                        .flat_map(|m| m.points.iter())
                        .filter(|p| (p.0 / s - 1.0).abs() < 1e-9)
                        .map(|p| p.1)
                        .collect();
                    let (a, b) = at
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| {
                            (a.min(t), b.max(t))
                        });
                    (at.len() > 1).then(|| (b - a) / a)
                })
            })
            .reduce(f64::max);
        let (slope, order) = if spring == "cundall" {
            let mut first_order: Vec<f64> = errors
                .iter()
                .filter(|e| e.1.abs() < 0.1 && e.1 != 0.0)
                .map(|e| e.1 / e.0)
                .collect();
            let predicted = held
                .first()
                .and_then(|m| self.runs[m.members[0]].cundall_slope);
            let slope = (!first_order.is_empty())
                .then(|| crate::observer::avalanches::median(&mut first_order))
                .zip(predicted.map(|p| -p));
            let mut small: Vec<(f64, f64)> = held
                .first()
                .map(|m| {
                    let l = m.limit.unwrap_or(f64::NAN);
                    m.points
                        .iter()
                        .map(|&(dt, t)| (dt, (t / l - 1.0).abs()))
                        .filter(|e| e.1 > 1e-6)
                        .collect()
                })
                .unwrap_or_default();
            small.sort_by(|a, b| a.0.total_cmp(&b.0));
            let order = (small.len() >= 2)
                .then(|| (small[1].1 / small[0].1).ln() / (small[1].0 / small[0].0).ln());
            (slope, order)
        } else {
            (None, None)
        };
        ClassSummary {
            class: class.clone(),
            tangential: spring.to_string(),
            models: held.len(),
            admissible: (!admissible.is_empty()).then_some((lo, hi)),
            above,
            max_dt,
            worst_error,
            collapse,
            slope,
            order,
        }
    }
}

/// Write the page (`chapter6.md`) and its figures into `out`; returns the page's path.
pub fn write(report: &Report, out: &Path, command: &str) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(out)?;
    let summary = report.summary();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Chapter 6 reproduced: the relaxation test and the choice of Δt\n\n\
         Made by {} from {} relaxation runs ({} fitted; E_k \
         envelope fitted from {} to {} e-folds below its largest peak, \"converged\" = within \
         {} of the reference). Their step loops took {:.0} s in all, of which the engine's step \
         {:.0} s. Thesis numbers from Secs. 6.2–6.3, Figs. 6.5–6.9.\n",
        super::made_by(command),
        summary.runs,
        summary.fitted,
        report.window.from,
        report.window.to,
        num(report.tolerance),
        report
            .runs
            .iter()
            .filter_map(|r| r.wall_seconds.map(|w| w.0))
            .sum::<f64>(),
        report
            .runs
            .iter()
            .filter_map(|r| r.wall_seconds.map(|w| w.1))
            .sum::<f64>(),
    );
    section_thesis(&mut md, &summary);
    section_t_r(&mut md, report);
    section_slid(&mut md, &summary);
    let figures = figures::write_all(report, out)?;
    super::finish_page(md, figures, out, "chapter6.md")
}

/// The side-by-side table: each finding of the thesis, polydem's value, the difference and the
/// reason.
fn section_thesis(md: &mut String, s: &Summary) {
    let _ = writeln!(md, "{}", super::SIDE_BY_SIDE);
    let find = |shape: &str, rotation: bool, spring: &str| {
        s.classes.iter().find(|c| {
            c.class.shape == shape && c.class.rotation == rotation && c.tangential == spring
        })
    };
    let same = |lo: f64, hi: f64| hi <= lo * (1.0 + 1e-9);
    let bracket = |c: &ClassSummary| match (c.admissible, c.above) {
        (Some((lo, hi)), Some(above)) if same(lo, hi) => {
            format!("{} (below {})", num(lo), num(above))
        }
        (Some((lo, hi)), None) if same(lo, hi) => {
            format!("≥ {} (the largest step run)", num(lo))
        }
        (Some((lo, hi)), _) => format!("{} … {} over {} models", num(lo), num(hi), c.models),
        (None, _) => "not within the steps run".to_string(),
    };
    let factor = |c: &ClassSummary, thesis: f64| {
        c.admissible.map_or("–".to_string(), |(lo, _)| {
            format!("× {}", num(lo / thesis))
        })
    };
    let law = |c: &ClassSummary| {
        c.slope.map_or(String::new(), |(m, p)| {
            format!(
                " The measured error is {} Δt/t_c, the extra damping k_t Δt/2 of Cundall's \
                 increment predicts {}: T_t = tolerance/{}.",
                num(m),
                num(p),
                num(-p)
            )
        })
    };
    if let Some(c) = find("disc", true, "cundall") {
        let _ = writeln!(
            md,
            "| T_t, Cundall, discs with rotation (Fig. 6.5) | 10⁻³ | {} | {} | With rotation the \
             tangential frequency and 1/t_R grow by the same factor, so the relative error per \
             Δt/t_c is that without rotation.{} The thesis's rotation-on runs used a loading \
             under which a free disc rolls off (docs/jobs.md), so they are not the same test. |",
            bracket(c),
            factor(c, 1e-3),
            law(c)
        );
    }
    if let Some(c) = find("disc", false, "cundall") {
        let _ = writeln!(
            md,
            "| T_t, Cundall, discs without rotation (Fig. 6.6a) | 10⁻⁴ | {} | {} | {} |",
            bracket(c),
            factor(c, 1e-4),
            law(c).trim()
        );
    }
    if let Some(c) = find("polygon", false, "cundall") {
        let _ = writeln!(
            md,
            "| T_t, Cundall, face-to-face hexagons without rotation (Fig. 6.9, squares) | t_R \
             depends on Δt as for discs | {} | {} | A face-to-face contact slides like a disc \
             contact: the same error law.{} |",
            bracket(c),
            find("disc", false, "cundall")
                .and_then(|d| Some(format!(
                    "× {} of the discs' T_t",
                    num(c.admissible?.0 / d.admissible?.0)
                )))
                .unwrap_or_else(|| "–".into()),
            law(c)
        );
    }
    for c in s.classes.iter().filter(|c| c.tangential == "geometric") {
        let _ = writeln!(
            md,
            "| t_R with the geometric spring, {} (Figs. 6.8, 6.9 circles) | independent of Δt | \
             within {} of the limit at every Δt/t_c ≤ {}; T_t {} | none | Its increment is \
             computed from two predicted positions, with Gear's error, not Cundall's v_t Δt. |",
            c.class.label(),
            c.worst_error.map_or("–".into(), num),
            num(c.max_dt),
            bracket(c)
        );
    }
    for (class, ratio, lower) in &s.ratios {
        let _ = writeln!(
            md,
            "| ratio of admissible steps, geometric/Cundall, {} | \"considerably larger\" (no \
             number) | {}{} | | |",
            class.label(),
            if *lower { "≥ " } else { "" },
            num(*ratio)
        );
    }
    for c in s.classes.iter().filter(|c| c.tangential == "cundall") {
        if let Some(p) = c.order {
            let _ = writeln!(
                md,
                "| order of the Cundall spring's t_R error in Δt, {} (Sec. 6.3) | (Δt)² per \
                 step (Eq. 2.5) | {} (between the two smallest steps) | | A local error of (Δt)² \
                 over t_R/Δt steps is a global error of first order. |",
                c.class.label(),
                num(p)
            );
        }
    }
    for c in s.classes.iter().filter(|c| c.models > 1) {
        if let Some(spread) = c.collapse {
            let _ = writeln!(
                md,
                "| t_R/t_c collapses over k_n at one Δt/t_c, {}, {} (Fig. 6.5b) | yes | largest \
                 relative spread {} over {} models | | |",
                c.tangential,
                c.class.label(),
                num(spread),
                c.models
            );
        }
    }
    let _ = writeln!(md);
}

/// t_R/t_c against Δt/t_c per class and spring: one value where the models agree, else their
/// range, with the error against the limit.
fn section_t_r(md: &mut String, report: &Report) {
    let _ = writeln!(
        md,
        "## t_R/t_c against Δt/t_c\n\nt_R in units of t_c (its relative error against the \
         closed-form Δt → 0 limit), over the models whose contact held (the k_n and μ of the \
         selection; a range where they differ).\n"
    );
    let mut columns: Vec<(Class, String, Vec<&Model>)> = Vec::new();
    for class in report.classes() {
        for spring in ["cundall", "geometric"] {
            let held = report.held(&class, spring);
            if !held.is_empty() {
                columns.push((class.clone(), spring.to_string(), held));
            }
        }
    }
    if columns.is_empty() {
        let _ = writeln!(md, "No model reached its closed-form limit.\n");
        return;
    }
    let mut steps: Vec<f64> = columns
        .iter()
        .flat_map(|c| c.2.iter().flat_map(|m| m.points.iter().map(|p| p.0)))
        .collect();
    steps.sort_by(|a, b| b.total_cmp(a));
    steps.dedup_by(|a, b| (*a / *b - 1.0).abs() < 1e-9);
    let _ = write!(md, "| Δt/t_c |");
    for (class, spring, _) in &columns {
        let _ = write!(md, " {}, {spring} |", class.label());
    }
    let _ = write!(md, "\n|---|");
    for _ in &columns {
        let _ = write!(md, "---|");
    }
    let _ = writeln!(md);
    for s in steps {
        let _ = write!(md, "| {} |", num(s));
        for (_, _, held) in &columns {
            let at: Vec<(f64, f64)> = held
                .iter()
                .flat_map(|m| {
                    let l = m.limit.unwrap_or(f64::NAN);
                    m.points
                        .iter()
                        .filter(|p| (p.0 / s - 1.0).abs() < 1e-9)
                        .map(move |p| (p.1, p.1 / l - 1.0))
                })
                .collect();
            if at.is_empty() {
                let _ = write!(md, " – |");
                continue;
            }
            let (a, b) = at
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
                    (a.min(t.0), b.max(t.0))
                });
            let e = at
                .iter()
                .map(|t| t.1)
                .fold(0.0, |m: f64, x| if x.abs() > m.abs() { x } else { m });
            if (b - a) <= 1e-9 * a.abs() {
                let _ = write!(md, " {} ({}) |", num(a), num(e));
            } else {
                let _ = write!(md, " {}–{} ({}) |", num(a), num(b), num(e));
            }
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(md);
}

/// The models whose contact slid, judged against their smallest step.
fn section_slid(md: &mut String, s: &Summary) {
    if s.slid.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "## Contacts that slid\n\nThese models did not reach the closed-form limit at their \
         smallest step (the limit assumes a contact that never slides; with μ small against the \
         load the spring slips during the first swing), so they are judged against that step:\n\n\
         | model | spring | t_R/t_c at the smallest step |\n|---|---|---|"
    );
    for (model, spring, t) in &s.slid {
        let _ = writeln!(
            md,
            "| {model} | {spring} | {} |",
            t.map_or("no fit".into(), num)
        );
    }
    let _ = writeln!(md);
}
