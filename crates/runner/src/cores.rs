//! Claims on the machine's cores shared by every polydem worker of one user, whichever
//! `polydem run` started it: two studies started side by side each see all the cores free, and
//! their step teams, whose idle threads spin between a step's stages, then share cores and
//! lose speed, most where steps are short. Each core is a lock file in one folder; a worker takes as many
//! as it has threads with non-blocking `flock`, steps on no more threads than it got (at least
//! one), and the kernel releases the claims of a worker that exits or is killed. A worker that
//! found every core taken says so with a lock file of its own (`want-PID-N`); while one does, the
//! others give back all but one core at their next heartbeat ([`Claim::rebalance`]), and once
//! nobody waits they take free cores again, up to the threads they were given.

use std::fs::File;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

/// The folder of the claims: one per user in the temporary directory (`TMPDIR`), so that
/// another user's runs are not counted and a reboot clears it.
pub fn claims_dir() -> PathBuf {
    claims_dir_in(&std::env::temp_dir())
}

/// The folder of the claims of this user's workers whose temporary directory is `tmp`.
pub fn claims_dir_in(tmp: &Path) -> PathBuf {
    // SAFETY: getuid has no preconditions and cannot fail.
    let uid = unsafe { libc::getuid() };
    tmp.join(format!("polydem-cores-{uid}"))
}

/// The cores one worker holds; dropping it releases them.
#[derive(Debug)]
pub struct Claim {
    held: Vec<File>,
    cores: usize,
    wanted: usize,
    dir: PathBuf,
    /// Held (locked) while this worker has no core, so that the others give some back.
    waiting: Option<(File, PathBuf)>,
}

impl Claim {
    /// Threads to step on: the cores claimed, at least one (a worker that finds every core
    /// claimed still runs, on one thread).
    pub fn threads(&self) -> usize {
        self.held.len().max(1)
    }

    /// Cores claimed.
    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// The cores of the machine, claimed or not.
    pub fn cores(&self) -> usize {
        self.cores
    }

    /// Share the cores again, at a heartbeat: with another worker waiting for a core, keep one;
    /// with nobody waiting, take free cores up to the threads wanted; without a core, wait for
    /// one. Returns the threads to step on when they changed.
    pub fn rebalance(&mut self) -> Option<usize> {
        let before = self.threads();
        if self.others_waiting() {
            if self.held.len() > 1 {
                self.held.truncate(1);
            }
        } else {
            while self.held.len() < self.wanted {
                match take_free(&self.dir, self.cores) {
                    Some(file) => self.held.push(file),
                    None => break,
                }
            }
        }
        if self.held.is_empty() {
            if let Some(file) = take_free(&self.dir, self.cores) {
                self.held.push(file);
            } else if self.waiting.as_ref().is_none_or(|(_, p)| !p.exists()) {
                // Another worker may have taken the file for a stale one in the moment between
                // its creation and its lock: say it again.
                self.waiting = want(&self.dir).ok().flatten();
            }
        }
        if !self.held.is_empty() {
            if let Some((_, path)) = self.waiting.take() {
                let _ = std::fs::remove_file(path);
            }
        }
        let after = self.threads().min(self.wanted.max(1));
        (after != before.min(self.wanted.max(1))).then_some(after)
    }

    /// Whether another worker holds a `want-` file; stale ones (their worker gone) are removed.
    fn others_waiting(&self) -> bool {
        let Ok(entries) = std::fs::read_dir(&self.dir) else {
            return false;
        };
        let mine = self.waiting.as_ref().map(|(_, p)| p.clone());
        let mut waiting = false;
        for entry in entries.flatten() {
            let path = entry.path();
            let is_want = path
                .file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("want-"));
            if !is_want || Some(&path) == mine.as_ref() {
                continue;
            }
            match std::fs::OpenOptions::new().write(true).open(&path) {
                Ok(file) if try_lock(&file) => {
                    let _ = std::fs::remove_file(&path);
                }
                Ok(_) => waiting = true,
                Err(_) => {}
            }
        }
        waiting
    }
}

fn try_lock(file: &File) -> bool {
    // SAFETY: flock on a file descriptor we own.
    unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) == 0 }
}

/// A core of `cores` in `dir` that nobody holds, locked.
fn take_free(dir: &Path, cores: usize) -> Option<File> {
    (0..cores).find_map(|core| {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(dir.join(format!("core-{core}")))
            .ok()?;
        try_lock(&file).then_some(file)
    })
}

/// Claim up to `wanted` of `cores` cores in `dir`. A lock file that cannot be opened (a
/// read-only or full temporary folder) is an error for the caller to report; it then steps on
/// the threads it was given.
pub fn claim(dir: &Path, cores: usize, wanted: usize) -> std::io::Result<Claim> {
    claim_as(dir, cores, wanted, true)
}

/// [`claim`], saying that it waits for a core when it got none only when `waits`.
fn claim_as(dir: &Path, cores: usize, wanted: usize, waits: bool) -> std::io::Result<Claim> {
    std::fs::create_dir_all(dir)?;
    let mut held = Vec::new();
    for core in 0..cores {
        if held.len() >= wanted {
            break;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(dir.join(format!("core-{core}")))?;
        // SAFETY: flock on a file descriptor we own.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
            held.push(file);
        } else {
            let e = std::io::Error::last_os_error();
            if e.kind() != std::io::ErrorKind::WouldBlock {
                return Err(e);
            }
        }
    }
    let mut claim = Claim {
        held,
        cores,
        wanted,
        dir: dir.to_owned(),
        waiting: None,
    };
    if waits && claim.held.is_empty() {
        claim.waiting = want(dir)?;
    }
    Ok(claim)
}

/// A new `want-` file in `dir`, locked: this worker waits for a core.
fn want(dir: &Path) -> std::io::Result<Option<(File, PathBuf)>> {
    let path = dir.join(format!(
        "want-{}-{}",
        std::process::id(),
        WAITS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)?;
    Ok(try_lock(&file).then_some((file, path)))
}

/// Numbers the `want-` files of one process (tests hold several claims in one).
static WAITS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

impl Drop for Claim {
    fn drop(&mut self) {
        if let Some((_, path)) = self.waiting.take() {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// Cores of `cores` that other processes hold in `dir` now (for `bench`, which warns that its
/// figures are not a quiet machine's).
pub fn claimed_by_others(dir: &Path, cores: usize) -> usize {
    match claim_as(dir, cores, cores, false) {
        Ok(c) => cores - c.held(),
        Err(_) => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn claims_add_up_to_the_cores_and_are_released_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let first = claim(dir.path(), 4, 3).unwrap();
        assert_eq!(first.threads(), 3);
        // flock claims are per open file, so a second claim in one process competes as a
        // second worker would.
        let second = claim(dir.path(), 4, 3).unwrap();
        assert_eq!(second.held(), 1);
        assert_eq!(claimed_by_others(dir.path(), 4), 4);
        let third = claim(dir.path(), 4, 2).unwrap();
        assert_eq!((third.held(), third.threads()), (0, 1));
        drop(first);
        assert_eq!(claimed_by_others(dir.path(), 4), 1);
        let fourth = claim(dir.path(), 4, 8).unwrap();
        assert_eq!(fourth.threads(), 3);
        drop((second, fourth));
        assert_eq!(claimed_by_others(dir.path(), 4), 0);
    }

    #[test]
    fn a_waiting_worker_gets_a_core_and_the_cores_come_back_when_it_leaves() {
        let dir = tempfile::tempdir().unwrap();
        let mut first = claim(dir.path(), 2, 2).unwrap();
        assert_eq!(first.threads(), 2);
        let mut second = claim(dir.path(), 2, 2).unwrap();
        assert_eq!(second.held(), 0);
        // Nothing is free until the first gives a core back.
        assert_eq!(second.rebalance(), None);
        assert_eq!(first.rebalance(), Some(1));
        // It stepped on one thread without a core, and does so with one.
        assert_eq!(second.rebalance(), None);
        assert_eq!(second.held(), 1);
        // Nobody waits now, and nothing is free: both stay.
        assert_eq!(first.rebalance(), None);
        assert_eq!(second.rebalance(), None);
        assert_eq!(claimed_by_others(dir.path(), 2), 2);
        drop(second);
        assert_eq!(first.rebalance(), Some(2));
        assert_eq!(claimed_by_others(dir.path(), 2), 2);
        // No `want-` file is left behind.
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with("want-"))
            .collect();
        assert!(left.is_empty(), "{left:?}");
    }

    #[test]
    fn a_waiting_worker_whose_want_file_was_removed_says_so_again() {
        let dir = tempfile::tempdir().unwrap();
        let first = claim(dir.path(), 1, 1).unwrap();
        let mut second = claim(dir.path(), 1, 1).unwrap();
        let wants = || {
            std::fs::read_dir(dir.path())
                .unwrap()
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.to_string_lossy().contains("want-"))
                .collect::<Vec<_>>()
        };
        for w in wants() {
            std::fs::remove_file(w).unwrap();
        }
        assert_eq!(second.rebalance(), None);
        assert_eq!(wants().len(), 1, "the want- file is made again");
        // The holder of the only core keeps it (one is all it has), and still sees the waiter.
        assert!(first.others_waiting());
        drop(first);
        assert_eq!(second.rebalance(), None);
        assert_eq!(second.held(), 1);
        assert!(wants().is_empty());
    }

    #[test]
    fn an_unwritable_folder_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("not-a-folder");
        std::fs::write(&file, b"").unwrap();
        assert!(claim(&file, 2, 1).is_err());
    }
}
