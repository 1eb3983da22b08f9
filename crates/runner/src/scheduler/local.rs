//! The local launcher: worker processes (`polydem worker --db DB --run ID`, normally this
//! binary) started in their own process group, killed if the scheduler dies, stderr forwarded to
//! the log and its tail kept for the run's error text.

use super::launcher::Launcher;
use super::{Config, Message};
use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::process::Stdio;
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::sync::mpsc::UnboundedSender;

const TAIL_LINES: usize = 8;

/// Worker processes on this machine.
#[derive(Debug)]
pub struct LocalLauncher {
    program: PathBuf,
    db: PathBuf,
    env: Vec<(&'static str, String)>,
    pids: BTreeMap<i64, u32>,
}

impl LocalLauncher {
    /// Workers of `cfg.db`, started as `cfg.program` with this scheduler's build in their
    /// environment (they refuse to run as another build).
    pub fn new(cfg: &Config) -> Self {
        Self {
            program: cfg.program.clone(),
            db: cfg.db.clone(),
            env: crate::provenance::worker_env(cfg.allow_build_change),
            pids: BTreeMap::new(),
        }
    }
}

impl Launcher for LocalLauncher {
    fn launch(
        &mut self,
        run_id: i64,
        threads: usize,
        events: UnboundedSender<Message>,
    ) -> anyhow::Result<()> {
        let worker = Worker {
            program: &self.program,
            db: &self.db,
            env: &self.env,
        };
        if let Some(pid) = spawn(&worker, run_id, threads, events)? {
            self.pids.insert(run_id, pid);
        }
        Ok(())
    }

    fn stop(&mut self, run_id: i64) {
        if let Some(&pid) = self.pids.get(&run_id) {
            signal(pid, nix::sys::signal::Signal::SIGTERM);
        }
    }

    fn kill(&mut self, run_id: i64) {
        if let Some(&pid) = self.pids.get(&run_id) {
            signal(pid, nix::sys::signal::Signal::SIGKILL);
        }
    }

    fn forget(&mut self, run_id: i64) {
        self.pids.remove(&run_id);
    }
}

/// How a worker is started: the program, the database and the environment it is given.
struct Worker<'a> {
    program: &'a std::path::Path,
    db: &'a std::path::Path,
    env: &'a [(&'static str, String)],
}

/// Start `PROGRAM worker --threads N` for `run_id`; its exit is reported on `tx` with the worker's last
/// error line (or the last lines of its stderr). Returns its pid.
fn spawn(
    worker: &Worker<'_>,
    run_id: i64,
    threads: usize,
    tx: UnboundedSender<Message>,
) -> anyhow::Result<Option<u32>> {
    let (program, db) = (worker.program, worker.db);
    let mut cmd = tokio::process::Command::new(program);
    cmd.envs(worker.env.iter().map(|(k, v)| (*k, v)));
    cmd.arg("worker")
        .arg("--db")
        .arg(db)
        .arg("--run")
        .arg(run_id.to_string())
        .arg("--threads")
        .arg(threads.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .kill_on_drop(true)
        .process_group(0);
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: prctl and getppid are async-signal-safe. The parent-death signal kills the worker
    // when the scheduler dies; if it died between fork and prctl, the worker exits at once.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    let mut child = cmd
        .spawn()
        .map_err(|e| anyhow::anyhow!("cannot start the worker {}: {e}", program.display()))?;
    let pid = child.id();
    let stderr = child.stderr.take();
    tokio::spawn(async move {
        let mut tail = VecDeque::with_capacity(TAIL_LINES);
        let mut last_error: Option<String> = None;
        if let Some(err) = stderr {
            let mut lines = BufReader::new(err).lines();
            while let Ok(Some(line)) = lines.next_line().await {
                relog(&line, run_id);
                let l = line.trim_start();
                if l.starts_with("ERROR") || l.starts_with("error:") || l.contains("panicked") {
                    last_error = Some(line.clone());
                }
                if tail.len() == TAIL_LINES {
                    tail.pop_front();
                }
                tail.push_back(line);
            }
        }
        let status = child.wait().await;
        use std::os::unix::process::ExitStatusExt;
        let (code, signal) = match status {
            Ok(s) => (s.code(), s.signal()),
            Err(_) => (None, None),
        };
        // A worker killed by a signal said nothing about why: its last lines would only mislead.
        let stderr_tail = match (last_error, signal) {
            (Some(e), _) => e,
            (None, Some(_)) => String::new(),
            (None, None) => tail.into_iter().collect::<Vec<_>>().join("\n"),
        };
        let _ = tx.send(Message::Exited {
            run_id,
            code,
            signal,
            stderr_tail,
        });
    });
    Ok(pid)
}

/// One line of a worker's stderr, logged again at the worker's level without the worker's own
/// level word, naming the run once.
fn relog(line: &str, run_id: i64) {
    let l = line.trim_start();
    let (level, rest) = l.split_once(' ').unwrap_or(("", l));
    let rest = rest.trim_start();
    let named = rest.contains(&format!("run={run_id}"));
    match (level, named) {
        ("ERROR", true) => tracing::error!(target: "worker", "{rest}"),
        ("ERROR", false) => tracing::error!(target: "worker", run = run_id, "{rest}"),
        ("WARN", true) => tracing::warn!(target: "worker", "{rest}"),
        ("WARN", false) => tracing::warn!(target: "worker", run = run_id, "{rest}"),
        _ => tracing::debug!(target: "worker", run = run_id, "{l}"),
    }
}

fn signal(pid: u32, sig: nix::sys::signal::Signal) {
    let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid as i32), sig);
}
