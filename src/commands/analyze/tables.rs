//! The analyses' results printed as tables, CSV or JSON.

use super::*;

/// The printed fields, in order (those a result has).
pub(super) const KEY_ORDER: [&str; 27] = [
    "events",
    "decades",
    "n_tail",
    "xmin",
    "alpha",
    "alpha_se",
    "ks",
    "gof_p",
    "lognormal_ratio",
    "lognormal_p",
    "c",
    "c_se",
    "c_tail",
    "c_tail_se",
    "sequences",
    "aftershocks",
    "p",
    "p_se",
    "time_scale",
    "increments",
    "p_event",
    "q_stiffness",
    "q_stiffness_se",
    "q_force_ratio",
    "q_force_ratio_se",
    "error",
    "run",
];

/// Results of one kind, printed as one table: their fields in `keys` order (those any result
/// has), a row per fit labelled `label`.
pub(super) struct Section {
    /// Printed above the table (table format only), if any.
    pub(super) title: Option<&'static str>,
    /// Printed fields, in order.
    pub(super) keys: &'static [&'static str],
    /// The fits.
    pub(super) fits: Vec<Fit>,
}

/// One fit: its run (`None` for a fit over several runs), its row label and its result.
pub(super) struct Fit {
    pub(super) run: Option<i64>,
    pub(super) label: String,
    pub(super) result: Value,
}

/// The avalanche analyses' results as one untitled section: "run N" rows, then "pooled".
/// The catalogue analyses' results as one section, labelled by run; a run that has not
/// finished says so in its label, and the pooled row says how many of its runs have not.
pub(super) fn catalogue_section(
    results: Results,
    unfinished: &BTreeMap<i64, String>,
) -> Vec<Section> {
    let runs = results.iter().filter(|(run, _)| run.is_some()).count();
    vec![Section {
        title: None,
        keys: &KEY_ORDER,
        fits: results
            .into_iter()
            .map(|(run, result)| Fit {
                run,
                label: match run {
                    None if unfinished.is_empty() => "pooled".to_string(),
                    None => format!("pooled ({} of {runs} runs unfinished)", unfinished.len()),
                    Some(r) => match unfinished.get(&r) {
                        Some(state) => format!("run {r} ({state})"),
                        None => format!("run {r}"),
                    },
                },
                result,
            })
            .collect(),
    }]
}

/// The scalar fields of each result, as tables (one per section, separated by a blank line),
/// CSV (one table over the fields of every section) or JSON (an array of the results, each
/// with its `run` and, for the packing analyses, its `label`).
pub(super) fn print(sections: &[Section], format: QueryFormat) -> anyhow::Result<()> {
    let mut out = Out::default();
    let labelled = sections.iter().any(|s| s.title.is_some());
    match format {
        QueryFormat::Json => {
            let list: Vec<Value> = sections
                .iter()
                .flat_map(|s| &s.fits)
                .map(|f| {
                    let mut v = f.result.clone();
                    v["run"] = f.run.map_or(Value::Null, |r| json!(r));
                    if labelled {
                        v["label"] = json!(f.label);
                    }
                    v
                })
                .collect();
            out.write(&format!("{}\n", serde_json::to_string_pretty(&list)?));
        }
        QueryFormat::Csv => {
            let mut keys: Vec<&str> = Vec::new();
            for s in sections {
                for k in s.keys {
                    if !keys.contains(k) && s.fits.iter().any(|f| has(&f.result, k)) {
                        keys.push(k);
                    }
                }
            }
            let fits: Vec<&Fit> = sections.iter().flat_map(|s| &s.fits).collect();
            for line in rows(&keys, &fits, true) {
                out.write(&line);
            }
        }
        QueryFormat::Table => {
            for (i, s) in sections.iter().enumerate() {
                let keys: Vec<&str> = s
                    .keys
                    .iter()
                    .copied()
                    .filter(|k| s.fits.iter().any(|f| has(&f.result, k)))
                    .collect();
                if i > 0 {
                    out.write("\n");
                }
                if let Some(title) = s.title {
                    out.write(&format!("{title}\n"));
                }
                let fits: Vec<&Fit> = s.fits.iter().collect();
                for line in rows(&keys, &fits, false) {
                    out.write(&line);
                }
            }
        }
    }
    out.finish()
}

/// Whether a result has a (non-null) value for `key`.
pub(super) fn has(result: &Value, key: &str) -> bool {
    result.get(key).is_some_and(|v| !v.is_null())
}

/// Header and rows of a table of `keys` (aligned, or comma-separated for CSV).
pub(super) fn rows(keys: &[&str], fits: &[&Fit], csv: bool) -> Vec<String> {
    let cell = |v: &Value, k: &str| match v.get(k) {
        Some(Value::Number(n)) if n.is_f64() => {
            format!("{:.4e}", n.as_f64().unwrap_or(0.0))
        }
        Some(Value::Number(n)) => n.to_string(),
        Some(Value::String(s)) => s.clone(),
        Some(Value::Bool(b)) => b.to_string(),
        _ => String::new(),
    };
    let mut table = vec![std::iter::once("selection".to_string())
        .chain(keys.iter().map(|k| k.to_string()))
        .collect::<Vec<_>>()];
    for f in fits {
        table.push(
            std::iter::once(f.label.clone())
                .chain(keys.iter().map(|k| cell(&f.result, k)))
                .collect(),
        );
    }
    let widths: Vec<usize> = (0..table[0].len())
        .map(|i| {
            table
                .iter()
                .map(|r| r[i].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    table
        .iter()
        .map(|r| {
            let line: Vec<String> = r
                .iter()
                .zip(&widths)
                .enumerate()
                .map(|(i, (c, &w))| match (csv, i) {
                    (true, _) => c.clone(),
                    (false, 0) => format!("{c:<w$}"),
                    (false, _) => format!("{c:>w$}"),
                })
                .collect();
            format!("{}\n", line.join(if csv { "," } else { "  " }))
        })
        .collect()
}
