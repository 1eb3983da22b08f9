//! `polydem serve`: a read-only web dashboard of one database: its jobs and runs with live
//! progress, a page per run (parameters, builds, its time series drawn by the project's own
//! plot code, its avalanches), and the catalogue's SQL box with CSV download.
//!
//! The database is opened read-only (SQLite's read-only flag, WAL reader), so the page runs
//! beside `polydem run` on the same file without blocking it or ever changing it. It binds to
//! localhost unless told otherwise, since the page has no login.

mod html;
mod pages;

use crate::cli::ServeArgs;
use crate::store::Store;
use anyhow::Context;
use axum::extract::{Path as UrlPath, Query, State};
use axum::http::{header, StatusCode};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// Longest a query from the SQL box may run before SQLite stops it.
pub const QUERY_LIMIT: Duration = Duration::from_secs(5);
/// Rows of a query result shown on the page (the CSV download has them all).
const ROWS_SHOWN: usize = 1000;

/// Serve the dashboard of `args.db` on `args.bind` until interrupted.
pub fn run(args: &ServeArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(&args.bind)
            .await
            .with_context(|| format!("--bind {}: cannot listen there", args.bind))?;
        let addr = listener.local_addr().context("reading the address bound")?;
        if !addr.ip().is_loopback() {
            note!(
                "warning: serving on {addr}, reachable from other machines: the dashboard has \
                 no login, so anyone who can reach it can read the whole database"
            );
        }
        note!(
            "serving {} read-only on http://{addr}/ (Ctrl-C stops)",
            args.db.display()
        );
        serve(listener, args.db.clone()).await
    })
}

/// Serve the dashboard of `db` on `listener` until the process is interrupted.
pub async fn serve(listener: tokio::net::TcpListener, db: PathBuf) -> anyhow::Result<()> {
    let app = router(Arc::new(Dashboard {
        db,
        store: tokio::sync::Mutex::new(None),
    }));
    axum::serve(listener, app)
        .with_graceful_shutdown(async {
            let _ = tokio::signal::ctrl_c().await;
        })
        .await
        .context("serving the dashboard")
}

/// What every request reads: the database and its read-only handle, opened on the first
/// request that finds the file (a dashboard may be started before the job that makes it).
struct Dashboard {
    db: PathBuf,
    store: tokio::sync::Mutex<Option<Store>>,
}

impl Dashboard {
    async fn store(&self) -> Result<Store, Failure> {
        let mut held = self.store.lock().await;
        if let Some(s) = held.as_ref() {
            return Ok(s.clone());
        }
        let store = super::status::open(&self.db)
            .await
            .map_err(|e| Failure::unavailable(format!("{e:#}")))?;
        *held = Some(store.clone());
        Ok(store)
    }
}

type Shared = Arc<Dashboard>;

fn router(state: Shared) -> Router {
    Router::new()
        .route("/", get(jobs_page))
        .route("/api/runs", get(runs_json))
        .route("/run/{id}", get(run_page))
        .route("/run/{id}/plot/{quantity}", get(run_plot))
        .route("/run/{id}/picture.svg", get(run_picture))
        .route("/catalogue", get(catalogue_page))
        .route("/catalogue.csv", get(catalogue_csv))
        .route("/catalogue/fit/{chart}", get(catalogue_fit))
        .fallback(|| async { Failure::not_found("no such page".into()) })
        .with_state(state)
}

/// A request that could not be answered: an error page with the reason, never a crash.
#[derive(Debug)]
struct Failure {
    status: StatusCode,
    message: String,
}

impl Failure {
    fn unavailable(message: String) -> Self {
        Self {
            status: StatusCode::SERVICE_UNAVAILABLE,
            message,
        }
    }
    fn not_found(message: String) -> Self {
        Self {
            status: StatusCode::NOT_FOUND,
            message,
        }
    }
    fn bad_request(message: String) -> Self {
        Self {
            status: StatusCode::BAD_REQUEST,
            message,
        }
    }
    fn internal(e: impl std::fmt::Display) -> Self {
        Self {
            status: StatusCode::INTERNAL_SERVER_ERROR,
            message: e.to_string(),
        }
    }
}

impl IntoResponse for Failure {
    fn into_response(self) -> Response {
        (self.status, Html(pages::error(self.status, &self.message))).into_response()
    }
}

/// The runs as `status --json` gives them, each with the strain of its latest sample.
async fn runs_value(store: &Store) -> Result<serde_json::Value, Failure> {
    let text = super::status::runs_json(store)
        .await
        .map_err(|e| Failure::unavailable(format!("{e:#}")))?;
    let mut runs: serde_json::Value = serde_json::from_str(&text).map_err(Failure::internal)?;
    let (_, strains) = store
        .query(
            "SELECT r.id, (SELECT s.strain FROM samples s WHERE s.run_id = r.id \
             ORDER BY s.step DESC LIMIT 1) FROM runs r",
        )
        .await
        .map_err(Failure::internal)?;
    let strain_of = |id: i64| {
        strains
            .iter()
            .find(|row| row.first().and_then(|v| v.as_i64()) == Some(id))
            .and_then(|row| row.get(1).cloned())
            .unwrap_or(serde_json::Value::Null)
    };
    for run in runs.as_array_mut().into_iter().flatten() {
        let id = run.get("id").and_then(|v| v.as_i64()).unwrap_or(-1);
        if let Some(o) = run.as_object_mut() {
            o.insert("strain".into(), strain_of(id));
        }
    }
    Ok(runs)
}

async fn jobs_page(State(d): State<Shared>) -> Result<Html<String>, Failure> {
    let store = d.store().await?;
    let runs = runs_value(&store).await?;
    Ok(Html(pages::jobs(&d.db.display().to_string(), &runs)))
}

async fn runs_json(State(d): State<Shared>) -> Result<Response, Failure> {
    let store = d.store().await?;
    let runs = runs_value(&store).await?;
    Ok((
        [(header::CONTENT_TYPE, "application/json")],
        runs.to_string(),
    )
        .into_response())
}

/// The quantities a run page draws against strain, where the run sampled them.
const RUN_PLOTS: [&str; 5] = [
    "kinetic_energy",
    "shear_force/normal_force",
    "void_ratio",
    "coordination",
    "sliding_fraction",
];

async fn run_page(
    State(d): State<Shared>,
    UrlPath(id): UrlPath<i64>,
) -> Result<Html<String>, Failure> {
    let store = d.store().await?;
    let run = store
        .run(id)
        .await
        .map_err(|e| Failure::not_found(format!("run {id}: {e}")))?;
    let attempts = store.attempts(id).await.map_err(Failure::internal)?;
    let sampled: Vec<&str> = store
        .sampled_quantities(id)
        .await
        .map_err(Failure::internal)?
        .iter()
        .map(|q| q.column())
        .collect();
    let plots: Vec<&str> = RUN_PLOTS
        .iter()
        .copied()
        .filter(|q| q.split('/').all(|c| sampled.contains(&c)))
        .filter(|_| sampled.contains(&"strain"))
        .collect();
    let avalanches = store
        .query(&format!(
            "SELECT start_step, start_strain, duration, peak_kinetic_energy, released_energy, \
             friction_drop FROM avalanches WHERE run_id = {id} ORDER BY start_step LIMIT 200"
        ))
        .await
        .map_err(Failure::internal)?;
    let picture = run.last_checkpoint_step.is_some();
    Ok(Html(pages::run(
        &run,
        &attempts,
        &plots,
        picture,
        &avalanches,
    )))
}

async fn run_plot(
    State(d): State<Shared>,
    UrlPath((id, quantity)): UrlPath<(i64, String)>,
) -> Result<Response, Failure> {
    let store = d.store().await?;
    let run = store
        .run(id)
        .await
        .map_err(|e| Failure::not_found(format!("run {id}: {e}")))?;
    let quantity = quantity.trim_end_matches(".svg");
    let log_y = quantity == "kinetic_energy";
    let chart = super::plot::quantity_chart(
        &store,
        std::slice::from_ref(&run),
        quantity,
        crate::cli::PlotAxis::Strain,
        log_y,
    )
    .await
    .map_err(|e| Failure::not_found(format!("{e:#}")))?;
    let svg = chart.to_svg((640, 360)).map_err(Failure::internal)?;
    Ok(([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response())
}

async fn run_picture(
    State(d): State<Shared>,
    UrlPath(id): UrlPath<i64>,
) -> Result<Response, Failure> {
    let store = d.store().await?;
    store
        .run(id)
        .await
        .map_err(|e| Failure::not_found(format!("run {id}: {e}")))?;
    match super::render::newest_picture(&store, &d.db, id, 800).await {
        Ok(Some(svg)) => Ok(([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response()),
        Ok(None) => Err(Failure::not_found(format!(
            "run {id} has no kept state yet: it has not written a checkpoint"
        ))),
        Err(e) => Err(Failure::internal(format!("{e:#}"))),
    }
}

/// The catalogue page's query string: the SQL box, and the selection of events whose fits
/// are drawn (an SQL condition over the `catalogue` view, as `analyze --where`).
#[derive(Debug, serde::Deserialize)]
struct Sql {
    sql: Option<String>,
    #[serde(rename = "where")]
    selection: Option<String>,
}

impl Sql {
    fn selection(&self) -> Option<&str> {
        self.selection.as_deref().filter(|s| !s.trim().is_empty())
    }
}

/// The Gutenberg–Richter (`gutenberg-richter.svg`) or Omori (`omori.svg`) chart of the
/// selection.
async fn catalogue_fit(
    State(d): State<Shared>,
    UrlPath(chart): UrlPath<String>,
    Query(q): Query<Sql>,
) -> Result<Response, Failure> {
    use super::analyze::CatalogueFit;
    let fit = match chart.as_str() {
        "gutenberg-richter.svg" => CatalogueFit::GutenbergRichter,
        "omori.svg" => CatalogueFit::Omori,
        _ => return Err(Failure::not_found(format!("no chart {chart}"))),
    };
    let store = d.store().await?;
    let chart = super::analyze::catalogue_chart(&store, q.selection(), fit)
        .await
        .map_err(|e| Failure::bad_request(format!("{e:#}")))?
        .ok_or_else(|| Failure::not_found("the selection holds no avalanche".into()))?;
    let svg = chart.to_svg((640, 420)).map_err(Failure::internal)?;
    Ok(([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response())
}

/// A query's result, or why there is none.
type QueryResult = Result<pages::Rows, String>;

async fn run_query(store: &Store, sql: &str) -> QueryResult {
    match store.query_within(sql, Some(QUERY_LIMIT)).await {
        Ok(result) => Ok(result),
        Err(crate::store::StoreError::WriteRefused { message, .. }) => Err(format!(
            "refused: the dashboard is read-only, as `polydem query` is, and this statement \
             writes ({message}); the database changes only through polydem run/resume"
        )),
        Err(e) => Err(e.to_string()),
    }
}

async fn catalogue_page(
    State(d): State<Shared>,
    Query(q): Query<Sql>,
) -> Result<Html<String>, Failure> {
    let store = d.store().await?;
    let sql = q.sql.clone().unwrap_or_default();
    let result = if sql.trim().is_empty() {
        None
    } else {
        Some(run_query(&store, &sql).await)
    };
    let fits = match q.selection() {
        None => None,
        Some(selection) => Some((
            selection,
            super::analyze::catalogue_events(&store, Some(selection))
                .await
                .map(|n| (n > 0).then_some(n))
                .map_err(|e| format!("{e:#}")),
        )),
    };
    Ok(Html(pages::catalogue(
        &sql,
        result.as_ref(),
        ROWS_SHOWN,
        fits.as_ref().map(|(s, n)| (*s, n)),
    )))
}

async fn catalogue_csv(State(d): State<Shared>, Query(q): Query<Sql>) -> Result<Response, Failure> {
    let store = d.store().await?;
    let sql = q.sql.unwrap_or_default();
    if sql.trim().is_empty() {
        return Err(Failure::bad_request("no SQL given (?sql=…)".into()));
    }
    let (columns, rows) = run_query(&store, &sql)
        .await
        .map_err(Failure::bad_request)?;
    let mut csv = String::new();
    let line = |cells: Vec<String>| cells.join(",") + "\r\n";
    csv.push_str(&line(
        columns
            .iter()
            .map(|c| super::query::csv_field(&serde_json::Value::String(c.clone())))
            .collect(),
    ));
    for row in &rows {
        csv.push_str(&line(row.iter().map(super::query::csv_field).collect()));
    }
    Ok((
        [
            (header::CONTENT_TYPE, "text/csv; charset=utf-8"),
            (
                header::CONTENT_DISPOSITION,
                "attachment; filename=\"query.csv\"",
            ),
        ],
        csv,
    )
        .into_response())
}
