//! The dashboard's pages as HTML text. Every value from the database is escaped
//! ([`escape`]); the pages' only script polls `/api/runs` and writes what it reads as text.

use super::html::{escape, page, url_value};
use crate::commands::status::duration;
use crate::store::{AttemptRow, RunRow};
use axum::http::StatusCode;
use serde_json::Value;
use std::fmt::Write as _;

/// A query's column names and rows.
pub type Rows = (Vec<String>, Vec<Vec<Value>>);

/// The page of a request that failed: its status and the reason.
pub fn error(status: StatusCode, message: &str) -> String {
    page(
        &status.to_string(),
        &format!(
            "<h1>{}</h1><p class=\"error\">{}</p>",
            escape(&status.to_string()),
            escape(message)
        ),
    )
}

/// A field of a run as `status --json` gives it.
fn field<'a>(run: &'a Value, key: &str) -> &'a Value {
    run.get(key).unwrap_or(&Value::Null)
}

fn number(v: &Value) -> Option<f64> {
    v.as_f64()
}

/// A run's swept values as `key=value` pairs.
fn swept(run: &Value) -> String {
    match field(run, "swept") {
        Value::Object(m) => m
            .iter()
            .map(|(k, v)| match v {
                Value::String(s) => format!("{k}={s}"),
                other => format!("{k}={other}"),
            })
            .collect::<Vec<_>>()
            .join(" "),
        _ => String::new(),
    }
}

/// The cells of a run's row, by the names the page's script updates.
fn cells(run: &Value) -> Vec<(&'static str, String)> {
    let progress = number(field(run, "progress")).unwrap_or(0.0);
    let rate = number(field(run, "rate"));
    vec![
        (
            "state",
            field(run, "state").as_str().unwrap_or("").to_string(),
        ),
        ("progress", format!("{:.1} %", 100.0 * progress)),
        (
            "step",
            format!(
                "{}/{}",
                field(run, "step").as_u64().unwrap_or(0),
                field(run, "total_steps").as_u64().unwrap_or(0)
            ),
        ),
        (
            "strain",
            number(field(run, "strain")).map_or("-".into(), |g| format!("{g:.4}")),
        ),
        ("rate", rate.map_or("-".into(), |r| format!("{r:.0}"))),
        ("eta", duration(number(field(run, "eta")))),
        (
            "attempts",
            field(run, "attempts").as_u64().unwrap_or(0).to_string(),
        ),
    ]
}

/// The jobs page: each job's runs with state, progress, step, strain, steps/s, ETA and
/// attempts, refreshed every two seconds from `/api/runs` without a reload.
pub fn jobs(db: &str, runs: &Value) -> String {
    let runs: &[Value] = runs.as_array().map_or(&[], |a| a.as_slice());
    let mut body = format!("<h1>{}</h1>", escape(db));
    if runs.is_empty() {
        body.push_str("<p>No runs yet: <code>polydem run JOB.toml --db …</code> adds them.</p>");
    }
    let mut job: Option<&str> = None;
    for r in runs {
        let name = field(r, "job_name").as_str().unwrap_or("");
        if job != Some(name) {
            if job.is_some() {
                body.push_str("</table>");
            }
            job = Some(name);
            let description = field(r, "params")
                .pointer("/job/description")
                .and_then(Value::as_str)
                .unwrap_or("");
            let _ = write!(
                body,
                "<h2>{}</h2><p class=\"description\">{}</p><table><tr><th>run</th><th>swept</th><th>state</th>\
                 <th colspan=\"2\">progress</th><th>step</th><th>strain</th><th>steps/s</th>\
                 <th>ETA</th><th>attempts</th></tr>",
                escape(name),
                escape(description)
            );
        }
        let id = field(r, "id").as_i64().unwrap_or(0);
        let progress = number(field(r, "progress")).unwrap_or(0.0).clamp(0.0, 1.0);
        let _ = write!(
            body,
            "<tr id=\"run-{id}\"><td class=\"n\"><a href=\"/run/{id}\">{id}</a></td><td>{}</td>",
            escape(&swept(r))
        );
        for (name, text) in cells(r) {
            if name == "progress" {
                let _ = write!(
                    body,
                    "<td><span class=\"bar\"><span data-bar style=\"width:{:.1}%\"></span></span></td>",
                    100.0 * progress
                );
            }
            let _ = write!(
                body,
                "<td class=\"n\" data-cell=\"{name}\">{}</td>",
                escape(&text)
            );
        }
        body.push_str("</tr>");
    }
    if job.is_some() {
        body.push_str("</table>");
    }
    body.push_str(&format!(
        "<p id=\"updated\">{} run(s)</p><script>{SCRIPT}</script>",
        runs.len()
    ));
    page(db, &body)
}

/// Polls the runs and writes their cells as text; a run the page does not show yet reloads it.
const SCRIPT: &str = r#"
function dur(s){if(s==null)return "-";if(s<120)return s.toFixed(0)+" s";if(s<7200)return (s/60).toFixed(0)+" min";if(s<172800)return (s/3600).toFixed(1)+" h";return (s/86400).toFixed(1)+" d";}
async function poll(){
  try{
    const runs=await (await fetch("/api/runs")).json();
    for(const r of runs){
      const row=document.getElementById("run-"+r.id);
      if(!row){location.reload();return;}
      const set=(k,v)=>{const c=row.querySelector('[data-cell="'+k+'"]');if(c)c.textContent=v;};
      set("state",r.state);
      set("progress",(100*r.progress).toFixed(1)+" %");
      set("step",r.step+"/"+r.total_steps);
      set("strain",r.strain==null?"-":r.strain.toFixed(4));
      set("rate",r.rate==null?"-":r.rate.toFixed(0));
      set("eta",dur(r.eta));
      set("attempts",String(r.attempts));
      row.querySelector("[data-bar]").style.width=(100*Math.min(1,Math.max(0,r.progress))).toFixed(1)+"%";
    }
    document.getElementById("updated").textContent=runs.length+" run(s), updated "+new Date().toLocaleTimeString();
  }catch(e){document.getElementById("updated").textContent="could not update: "+e;}
}
setInterval(poll,2000);
"#;

/// A query result as an HTML table, at most `limit` rows.
fn result_table(columns: &[String], rows: &[Vec<Value>], limit: usize) -> String {
    let mut t = String::from("<table><tr>");
    for c in columns {
        let _ = write!(t, "<th>{}</th>", escape(c));
    }
    t.push_str("</tr>");
    for row in rows.iter().take(limit) {
        t.push_str("<tr>");
        for v in row {
            let class = if v.is_number() { " class=\"n\"" } else { "" };
            let _ = write!(
                t,
                "<td{class}>{}</td>",
                escape(&crate::commands::query::table_cell(v))
            );
        }
        t.push_str("</tr>");
    }
    t.push_str("</table>");
    t
}

/// One run: its swept values and parameters, its attempts with their builds, its time series
/// against strain, its newest kept packing with force chains (`picture`: it has one), and its
/// first avalanches.
pub fn run(
    run: &RunRow,
    attempts: &[AttemptRow],
    plots: &[&str],
    picture: bool,
    avalanches: &Rows,
) -> String {
    let params = serde_json::from_str::<Value>(&run.params_json)
        .ok()
        .and_then(|v| serde_json::to_string_pretty(&v).ok())
        .unwrap_or_else(|| run.params_json.clone());
    let mut body = format!(
        "<h1>run {} of {}</h1><p>{} · {} of {} steps · {} attempt(s){}</p>",
        run.id,
        escape(&run.job_name),
        escape(run.status.as_str()),
        run.step,
        run.total_steps,
        run.attempts,
        run.error
            .as_deref()
            .map(|e| format!(" · <span class=\"error\">{}</span>", escape(e)))
            .unwrap_or_default()
    );
    let _ = write!(body, "<p>swept: <code>{}</code></p>", escape(&run.run_key));
    body.push_str("<h2>time series</h2>");
    if plots.is_empty() {
        body.push_str("<p>No samples yet.</p>");
    }
    for q in plots {
        let _ = write!(
            body,
            "<img alt=\"{} against strain\" src=\"/run/{}/plot/{}.svg\">",
            escape(q),
            run.id,
            url_value(q)
        );
    }
    body.push_str("<h2>packing</h2>");
    if picture {
        let _ = write!(
            body,
            "<p>The newest kept state (step {}): force chains, grains coloured by their \
             rotation.</p><img alt=\"packing of run {}\" src=\"/run/{}/picture.svg\">",
            run.last_checkpoint_step.unwrap_or(0),
            run.id,
            run.id
        );
    } else {
        body.push_str("<p>No kept state yet.</p>");
    }
    body.push_str("<h2>avalanches</h2>");
    let (columns, rows) = avalanches;
    if rows.is_empty() {
        body.push_str("<p>None recorded.</p>");
    } else {
        body.push_str(&result_table(columns, rows, rows.len()));
        let _ = write!(
            body,
            "<p><a href=\"/catalogue?sql={}\">all of them in the catalogue</a></p>",
            url_value(&format!(
                "SELECT * FROM avalanches WHERE run_id = {} ORDER BY start_step",
                run.id
            ))
        );
    }
    body.push_str("<h2>attempts</h2>");
    if attempts.is_empty() {
        body.push_str("<p>None recorded.</p>");
    } else {
        body.push_str("<ol>");
        for a in attempts {
            let _ = write!(body, "<li>{}</li>", escape(&a.describe()));
        }
        body.push_str("</ol>");
    }
    let _ = write!(body, "<h2>parameters</h2><pre>{}</pre>", escape(&params));
    page(&format!("run {}", run.id), &body)
}

/// Events in a selection, or why it cannot be read.
pub type Selected<'a> = (&'a str, &'a Result<Option<usize>, String>);

/// The catalogue's SQL box and, once a query was sent, its result (the first `limit` rows) with
/// a link to all of it as CSV, or why there is none; then the selection box and, once a
/// selection was sent, its Gutenberg–Richter and Omori charts with their fits.
pub fn catalogue(
    sql: &str,
    result: Option<&Result<Rows, String>>,
    limit: usize,
    fits: Option<Selected<'_>>,
) -> String {
    let mut body = format!(
        "<h1>catalogue</h1><form method=\"get\" action=\"/catalogue\">\
         <textarea name=\"sql\" rows=\"5\">{}</textarea><br>\
         <button type=\"submit\">run</button> read-only, stopped after {} s</form>",
        escape(if sql.is_empty() {
            "SELECT run_id, count(*) AS events, max(released_energy) AS largest FROM avalanches GROUP BY run_id"
        } else {
            sql
        }),
        super::QUERY_LIMIT.as_secs()
    );
    match result {
        None => {}
        Some(Err(why)) => {
            let _ = write!(
                body,
                "<p class=\"error\" id=\"query-error\">{}</p>",
                escape(why)
            );
        }
        Some(Ok((columns, rows))) => {
            let _ = write!(
                body,
                "<p id=\"query-rows\">{} row(s){} · <a href=\"/catalogue.csv?sql={}\">CSV</a></p>",
                rows.len(),
                if rows.len() > limit {
                    format!(", the first {limit} shown")
                } else {
                    String::new()
                },
                url_value(sql)
            );
            body.push_str(&result_table(columns, rows, limit));
        }
    }
    let selection = fits.map_or("", |f| f.0);
    let _ = write!(
        body,
        "<h2>fits of a selection</h2><form method=\"get\" action=\"/catalogue\">\
         <input type=\"hidden\" name=\"sql\" value=\"{}\">\
         <input name=\"where\" size=\"60\" value=\"{}\" \
         placeholder=\"a condition over the catalogue view, e.g. lambda = 1 AND seed = 1\"> \
         <button type=\"submit\">fit</button></form>",
        escape(sql),
        escape(selection)
    );
    match fits {
        None => {}
        Some((_, Err(why))) => {
            let _ = write!(
                body,
                "<p class=\"error\" id=\"fit-error\">{}</p>",
                escape(why)
            );
        }
        Some((_, Ok(None))) => {
            body.push_str(
                "<p class=\"error\" id=\"fit-error\">The selection holds no avalanche.</p>",
            );
        }
        Some((s, Ok(Some(n)))) => {
            let q = url_value(s);
            let _ = write!(
                body,
                "<p id=\"fit-events\">{n} avalanche(s) selected (the fits of \
                 <code>polydem analyze gutenberg-richter</code> and <code>omori</code>)</p>\
                 <img alt=\"Gutenberg–Richter\" src=\"/catalogue/fit/gutenberg-richter.svg?where={q}\">\
                 <img alt=\"Omori\" src=\"/catalogue/fit/omori.svg?where={q}\">"
            );
        }
    }
    page("catalogue", &body)
}
