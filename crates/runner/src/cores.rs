//! Claims on the machine's cores shared by every polydem worker of one user, whichever
//! `polydem run` started it: two studies started side by side each see all the cores free, and
//! their step teams, whose idle threads spin between a step's stages, then share cores and
//! run at less than half speed. Each core is a lock file in one folder; a worker takes as many
//! as it has threads with non-blocking `flock`, steps on no more threads than it got (at least
//! one), and the kernel releases the claims of a worker that exits or is killed.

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
}

/// Claim up to `wanted` of `cores` cores in `dir`. A lock file that cannot be opened (a
/// read-only or full temporary folder) is an error for the caller to report; it then steps on
/// the threads it was given.
pub fn claim(dir: &Path, cores: usize, wanted: usize) -> std::io::Result<Claim> {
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
    Ok(Claim { held, cores })
}

/// Cores of `cores` that other processes hold in `dir` now (for `bench`, which warns that its
/// figures are not a quiet machine's).
pub fn claimed_by_others(dir: &Path, cores: usize) -> usize {
    match claim(dir, cores, cores) {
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
    fn an_unwritable_folder_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("not-a-folder");
        std::fs::write(&file, b"").unwrap();
        assert!(claim(&file, 2, 1).is_err());
    }
}
