//! `polydem serve` over HTTP: the pages of a database that a job is writing, live progress,
//! the catalogue's SQL box with its CSV (checked against `polydem query`), and the page's
//! safety: text from the database shown as text, writes refused and the file unchanged, a
//! runaway query stopped, a missing or corrupt database an error page and not a crash.

use crate::common::records;
use crate::common::*;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// A running `polydem serve` on a port the system chose, stopped when dropped.
struct Server {
    child: Child,
    base: String,
}

impl Server {
    fn start(db: &Path) -> Self {
        let mut child = polydem()
            .arg("serve")
            .arg("--db")
            .arg(db)
            .arg("--bind")
            .arg("127.0.0.1:0")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start polydem serve");
        let stderr = child.stderr.take().expect("stderr");
        let mut lines = BufReader::new(stderr).lines();
        let base = loop {
            let line = lines
                .next()
                .expect("serve printed its address")
                .expect("read");
            if let Some(at) = line.find("http://") {
                break line[at..]
                    .split_whitespace()
                    .next()
                    .expect("url")
                    .trim_end_matches('/')
                    .to_string();
            }
        };
        std::thread::spawn(move || for _ in lines {});
        Self { child, base }
    }

    /// Status and body of `GET path`.
    fn get(&self, path: &str) -> (u16, String) {
        match ureq::get(&format!("{}{path}", self.base)).call() {
            Ok(r) => (r.status(), r.into_string().expect("body")),
            Err(ureq::Error::Status(code, r)) => (code, r.into_string().expect("body")),
            Err(e) => panic!("GET {path}: {e}"),
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A job running in the background, stopped as a user stops it (SIGTERM: its workers
/// checkpoint and exit) when dropped, also when a test fails.
struct Running(Child);

impl Drop for Running {
    fn drop(&mut self) {
        signal(self.0.id(), nix::sys::signal::Signal::SIGTERM);
        let _ = self.0.wait();
    }
}

fn url(sql: &str) -> String {
    sql.bytes()
        .map(|b| {
            if b.is_ascii_alphanumeric() {
                (b as char).to_string()
            } else {
                format!("%{b:02X}")
            }
        })
        .collect()
}

/// The smoke job with a description that holds markup, `steps` long.
fn hostile_job(dir: &Path, steps: u64) -> std::path::PathBuf {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/jobs/smoke-sweep.toml"
    ))
    .expect("smoke job")
    .replace("steps = 6000", &format!("steps = {steps}"));
    let text = text
        .lines()
        .map(|l| {
            if l.starts_with("description") {
                "description = \"<script>alert('x')</script> & co\"".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    write_job(dir, "hostile", &text)
}

/// [`hostile_job`] running in `dir` on one worker, long enough for the tests to watch it, once
/// it has made its first steps: its database and the running job.
fn running_job(dir: &Path) -> (std::path::PathBuf, Running) {
    let db = dir.join("d.db");
    let job = hostile_job(dir, 200_000);
    let mut run = polydem();
    run.arg("run").arg(&job).arg("--db").arg(&db).args([
        "--workers",
        "1",
        "--threads",
        "1",
        "--yes",
    ]);
    let mut running = Running(background(run));
    assert!(
        wait_for_progress(&db, &mut running.0, Duration::from_secs(120)),
        "the job never made progress"
    );
    (db, running)
}

#[test]
fn the_dashboard_follows_a_running_job_and_shows_its_text_as_text() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (db, _running) = running_job(dir.path());
    let server = Server::start(&db);

    // Progress changes between two reads of the live endpoint, without a reload.
    let step = |s: &Server| -> u64 {
        let (code, body) = s.get("/api/runs");
        assert_eq!(code, 200, "{body}");
        let runs: serde_json::Value = serde_json::from_str(&body).expect("json");
        runs.as_array().expect("array")[0]["step"]
            .as_u64()
            .expect("step")
    };
    let first = step(&server);
    let clock = Instant::now();
    let mut later = first;
    while later == first && clock.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(500));
        later = step(&server);
    }
    assert!(later > first, "the step did not advance: {first} → {later}");

    let (code, page) = server.get("/");
    assert_eq!(code, 200);
    assert!(page.contains("data-cell=\"state\">running"), "{page}");
    assert!(
        page.contains("&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt; &amp; co"),
        "the description is escaped: {page}"
    );
    assert!(!page.contains("<script>alert"), "{page}");
    // Samples and the kept state arrive with the run's first checkpoint.
    let clock = Instant::now();
    let run_page = loop {
        let (code, page) = server.get("/run/1");
        assert_eq!(code, 200);
        if page.contains("src=\"/run/1/picture.svg\"") || clock.elapsed() > Duration::from_secs(120)
        {
            break page;
        }
        std::thread::sleep(Duration::from_millis(500));
    };
    assert!(!run_page.contains("<script>alert"), "{run_page}");
    assert!(
        run_page.contains("src=\"/run/1/plot/void_ratio.svg\""),
        "{run_page}"
    );
    let (code, svg) = server.get("/run/1/plot/void_ratio.svg");
    assert_eq!(code, 200);
    assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{svg}");
    // The packing is drawn from the run's newest kept state.
    let (code, picture) = server.get("/run/1/picture.svg");
    assert_eq!(code, 200, "{picture}");
    assert!(picture.contains("<svg"), "{picture}");
    assert!(
        picture.matches("<polygon").count() >= 256,
        "every grain of the 16×16 cell is drawn"
    );
    assert_eq!(server.get("/run/99").0, 404);
    assert_eq!(server.get("/run/1/plot/no_such_column.svg").0, 404);
}

#[test]
fn the_sql_box_reads_refuses_writes_and_stops_runaway_queries() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("d.db");
    let job = hostile_job(dir.path(), 3000);
    ok(run_job(&job, &db));
    let before = samples(&db);
    let server = Server::start(&db);

    let sql = "SELECT run_id, step, strain, void_ratio FROM samples ORDER BY run_id, step";
    let (code, page) = server.get(&format!("/catalogue?sql={}", url(sql)));
    assert_eq!(code, 200);
    let rows = count(&db, "SELECT count(*) FROM samples");
    assert!(
        page.contains(&format!("<p id=\"query-rows\">{rows} row(s)")),
        "{page}"
    );
    // The CSV download is what `polydem query --format csv` prints.
    let (code, csv) = server.get(&format!("/catalogue.csv?sql={}", url(sql)));
    assert_eq!(code, 200);
    let expected = query(&db, sql);
    assert_eq!(
        csv.replace("\r\n", "\n").trim_end(),
        expected.replace("\r\n", "\n").trim_end()
    );

    for write in [
        "DROP TABLE samples",
        "DELETE FROM runs",
        "UPDATE runs SET status = 'failed'",
    ] {
        let (code, page) = server.get(&format!("/catalogue?sql={}", url(write)));
        assert_eq!(code, 200);
        assert!(
            page.contains("id=\"query-error\">refused: the dashboard is read-only"),
            "{write}: {page}"
        );
    }
    assert_eq!(samples(&db), before, "the database is unchanged");

    let runaway =
        "WITH RECURSIVE c(x) AS (SELECT 1 UNION ALL SELECT x + 1 FROM c) SELECT count(*) FROM c";
    let clock = Instant::now();
    let (code, page) = server.get(&format!("/catalogue?sql={}", url(runaway)));
    assert_eq!(code, 200);
    assert!(page.contains("ran past its limit of 5 s"), "{page}");
    assert!(clock.elapsed() < Duration::from_secs(30));
    // The page holds the SQL as text.
    let (_, page) = server.get(&format!(
        "/catalogue?sql={}",
        url("SELECT '</textarea><b>x'")
    ));
    assert!(page.contains("&lt;/textarea&gt;&lt;b&gt;x"), "{page}");
    assert!(!page.contains("<b>x"), "{page}");
}

#[test]
fn a_missing_or_corrupt_database_is_an_error_page_and_the_server_stays_up() {
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("none.db");
    let server = Server::start(&missing);
    let (code, page) = server.get("/");
    assert_eq!(code, 503);
    assert!(page.contains("no database at"), "{page}");
    assert!(!missing.exists(), "serve never creates the database");

    let corrupt = dir.path().join("corrupt.db");
    std::fs::write(&corrupt, vec![0x5a_u8; 8192]).expect("write");
    let bad = Server::start(&corrupt);
    for path in ["/", "/api/runs", "/catalogue?sql=SELECT%201"] {
        let (code, page) = bad.get(path);
        assert_eq!(code, 503, "{path}: {page}");
        assert!(page.contains(&corrupt.display().to_string()), "{page}");
    }
    assert_eq!(
        std::fs::read(&corrupt).expect("read"),
        vec![0x5a_u8; 8192],
        "the file is left as it was"
    );
    assert_eq!(server.get("/").0, 503, "still answering");
}

/// Chromium and ChromeDriver, installed by `scripts/browser-up.sh` where they are missing and
/// this is root (as CI is); `None`, with the reason printed, where neither can be had.
fn browser() -> Option<(String, String)> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/browser-up.sh");
    let out = std::process::Command::new(script).output().ok()?;
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    let mut paths = text.lines().map(str::to_string);
    match (out.status.success(), paths.next(), paths.next()) {
        (true, Some(chromium), Some(driver)) => Some((chromium, driver)),
        _ => {
            eprintln!(
                "SKIPPED: no Chromium/ChromeDriver and scripts/browser-up.sh could not install \
                 them: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            None
        }
    }
}

/// A ChromeDriver on a free port, stopped when dropped.
struct Driver {
    child: Child,
    url: String,
}

impl Driver {
    fn start(path: &str) -> Self {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
            .port();
        let child = std::process::Command::new(path)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver");
        let url = format!("http://127.0.0.1:{port}");
        let clock = Instant::now();
        while ureq::get(&format!("{url}/status")).call().is_err() {
            assert!(
                clock.elapsed() < Duration::from_secs(30),
                "chromedriver did not start"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        Self { child, url }
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The element `css` selects once the page shows it (at most 20 s), or a failure that shows
/// the page.
async fn found(c: &fantoccini::Client, css: &str) -> fantoccini::elements::Element {
    match c
        .wait()
        .at_most(Duration::from_secs(20))
        .for_element(fantoccini::Locator::Css(css))
        .await
    {
        Ok(e) => e,
        Err(e) => panic!(
            "{css} not on the page ({e}): {}",
            c.source().await.unwrap_or_default()
        ),
    }
}

#[test]
fn in_a_real_browser_progress_updates_queries_answer_and_nothing_is_executed_or_written() {
    let Some((chromium, driver_path)) = browser() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let (db, _running) = running_job(dir.path());
    let server = Server::start(&db);
    let driver = Driver::start(&driver_path);
    let screenshot = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("dashboard.png");

    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    rt.block_on(async {
        use fantoccini::{ClientBuilder, Locator};
        let mut caps = serde_json::Map::new();
        caps.insert(
            "goog:chromeOptions".into(),
            serde_json::json!({
                "binary": chromium,
                "args": ["--headless=new", "--no-sandbox", "--disable-gpu",
                         "--disable-dev-shm-usage", "--window-size=1200,800"],
            }),
        );
        let c = ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
            .capabilities(caps)
            .connect(&driver.url)
            .await
            .expect("a Chromium session");
        c.goto(&format!("{}/", server.base))
            .await
            .expect("jobs page");

        // The description holding <script> is shown as text and runs nothing: the page's own
        // polling script is its only script element.
        let description = c
            .find(Locator::Css(".description"))
            .await
            .expect("description")
            .text()
            .await
            .expect("text");
        assert_eq!(description, "<script>alert('x')</script> & co");
        let scripts = c
            .execute("return document.querySelectorAll('script').length", vec![])
            .await
            .expect("script count");
        assert_eq!(scripts, serde_json::json!(1));

        // The step cell changes without a reload: a mark left on the window survives.
        c.execute("window.polydemMark = 42", vec![])
            .await
            .expect("mark");
        let cell = Locator::Css("#run-1 [data-cell=\"step\"]");
        let first = c
            .find(cell)
            .await
            .expect("step cell")
            .text()
            .await
            .expect("text");
        let clock = Instant::now();
        let mut now = first.clone();
        while now == first && clock.elapsed() < Duration::from_secs(60) {
            tokio::time::sleep(Duration::from_millis(500)).await;
            now = c
                .find(cell)
                .await
                .expect("cell")
                .text()
                .await
                .expect("text");
        }
        assert_ne!(now, first, "the progress never changed on the page");
        let mark = c
            .execute("return window.polydemMark", vec![])
            .await
            .expect("mark");
        assert_eq!(mark, serde_json::json!(42), "the page was reloaded");
        let png = c.screenshot().await.expect("screenshot");
        std::fs::write(&screenshot, png).expect("write the screenshot");

        // A query typed into the SQL box, its table read back.
        let ask = |sql: &'static str| {
            let c = c.clone();
            let base = server.base.clone();
            async move {
                c.goto(&format!("{base}/catalogue"))
                    .await
                    .expect("catalogue");
                let field = c
                    .find(Locator::Css("textarea[name=sql]"))
                    .await
                    .expect("SQL box");
                field.clear().await.expect("clear");
                field.send_keys(sql).await.expect("type");
                c.find(Locator::Css("button[type=submit]"))
                    .await
                    .expect("button")
                    .click()
                    .await
                    .expect("submit");
            }
        };
        ask("SELECT id, 10 * id AS ten FROM runs ORDER BY id").await;
        let rows = found(&c, "#query-rows").await.text().await.expect("text");
        assert!(rows.starts_with("2 row(s)"), "{rows}");
        let cells = c.find_all(Locator::Css("table td")).await.expect("cells");
        let mut texts = Vec::new();
        for td in cells {
            texts.push(td.text().await.expect("text"));
        }
        assert_eq!(texts, ["1", "10", "2", "20"]);

        ask("DROP TABLE samples").await;
        let refusal = found(&c, "#query-error").await.text().await.expect("text");
        assert!(refusal.starts_with("refused"), "{refusal}");
        c.close().await.expect("close the session");
    });
    assert!(
        count(&db, "SELECT count(*) FROM samples") > 0,
        "the samples are still there"
    );
    assert!(screenshot.exists());
}

/// A catalogue of 400 avalanches whose released energies follow a power law of exponent 1.8
/// (the quantiles of p(E) ∝ E^−1.8 above 10⁻⁶ J, in a scrambled order): the catalogue page
/// draws the selection's Gutenberg–Richter fit, which finds that exponent, and its Omori chart,
/// and says why where a selection is empty or not SQL.
#[test]
fn the_catalogue_page_draws_the_fits_of_a_selection() {
    use polydem::event::Avalanche;
    use polydem::quantity::{Quantity, Sample};
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("c.db");
    let n = 400_u64;
    let alpha = 1.8;
    records::runtime().block_on(async {
        let store = polydem::store::Store::open(&db).await.expect("open");
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/jobs/smoke-sweep.toml"
        ))
        .expect("smoke job");
        let id = records::record_job(&store, "synthetic", &text).await[0].0;
        let observed = (0..n)
            .map(|k| {
                let u = ((k * 263) % n) as f64 / n as f64 + 0.5 / n as f64;
                let start = 1000 + 100 * k;
                polydem::observer::avalanches::row(&Avalanche {
                    start_step: start,
                    end_step: start + 50,
                    start_time: start as f64 * 1e-3,
                    duration: 0.05,
                    start_strain: start as f64 * 1e-5,
                    peak_kinetic_energy: 1e-7,
                    released_energy: 1e-6 * u.powf(-1.0 / (alpha - 1.0)),
                    energy_integral: 1e-9,
                    interval: 1e-3,
                    threshold: 1e-8,
                    friction_drop: 0.01,
                    stored_energy_drop: 1e-4,
                    sliding_before: 0.1,
                    sliding_after: 0.05,
                    stiffness_before: None,
                })
            })
            .collect();
        let samples: Vec<Sample> = (0..=n + 20)
            .map(|k| {
                let step = 100 * k;
                let mut s = Sample::at(step);
                s.set(Quantity::Time, step as f64 * 1e-3)
                    .set(Quantity::Strain, step as f64 * 1e-5)
                    .set(Quantity::KineticEnergy, 1e-9);
                s
            })
            .collect();
        let tables = polydem::table::Tables {
            observed,
            ..Default::default()
        };
        records::commit(&store, id, &samples, &tables).await;
        store.close().await;
    });
    let server = Server::start(&db);
    let selection = url("run_id = 1");
    let (code, page) = server.get(&format!("/catalogue?where={selection}"));
    assert_eq!(code, 200);
    assert!(
        page.contains(&format!("<p id=\"fit-events\">{n} avalanche(s) selected")),
        "{page}"
    );
    assert!(
        page.contains("src=\"/catalogue/fit/gutenberg-richter.svg?where=run_id%20%3D%201\""),
        "{page}"
    );
    let (code, svg) = server.get(&format!(
        "/catalogue/fit/gutenberg-richter.svg?where={selection}"
    ));
    assert_eq!(code, 200, "{svg}");
    let fitted: f64 = svg
        .split("α = ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no fitted α in the chart: {svg}"));
    assert!(
        (fitted - alpha).abs() < 0.1,
        "α = {fitted}, made with {alpha}"
    );
    let (code, svg) = server.get(&format!("/catalogue/fit/omori.svg?where={selection}"));
    assert_eq!(code, 200, "{svg}");
    assert!(svg.contains("Omori"), "{svg}");

    let (_, page) = server.get(&format!("/catalogue?where={}", url("run_id = 99")));
    assert!(
        page.contains("id=\"fit-error\">no avalanches match"),
        "{page}"
    );
    let (_, page) = server.get(&format!("/catalogue?where={}", url("no_such_column = 1")));
    assert!(
        page.contains("id=\"fit-error\"") && page.contains("no_such_column"),
        "{page}"
    );
    assert_eq!(
        server
            .get(&format!(
                "/catalogue/fit/omori.svg?where={}",
                url("run_id = 99")
            ))
            .0,
        400
    );
}
