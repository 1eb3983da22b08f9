//! Which build made a result: every attempt of a run records the polydem version, the git
//! commit it was built from (and whether the tree had uncommitted changes), the SHA-256 of the
//! executable, the instruction set the step's hot loops ran in, the thread count and the host.
//!
//! The executable's hash is the identity that matters: two binaries built from the same commit
//! with other compilers or profiles differ there, and a binary rebuilt while a job runs is
//! caught by it. The scheduler hands its own hash to every worker it starts ([`BUILD_ENV`]);
//! a worker of another build refuses to run ([`check_scheduler_build`]), so that one sweep
//! never mixes builds. Each checkpoint row records the build that wrote it, and a worker
//! resuming a checkpoint of another build refuses unless the user allowed it
//! ([`ALLOW_CHANGE_ENV`], `--allow-build-change`), which the attempt then records.

use serde::{Deserialize, Serialize};
use std::io::Read;
use std::sync::OnceLock;

/// The environment variable through which the scheduler tells its workers its build: the
/// executable's SHA-256, then `@` and the executable file's `device:inode`.
pub const BUILD_ENV: &str = "POLYDEM_BUILD";

/// Set to `1` by a scheduler started with `--allow-build-change`: a worker may resume a
/// checkpoint written by another build (and records that it did).
pub const ALLOW_CHANGE_ENV: &str = "POLYDEM_ALLOW_BUILD_CHANGE";

/// What the binary's crate knows of the source it was built from (its build script asks git).
#[derive(Debug, Clone, Copy, Default)]
pub struct Source {
    /// The commit, `None` outside a git checkout.
    pub commit: Option<&'static str>,
    /// Whether tracked files differed from that commit; `None` when unknown.
    pub dirty: Option<bool>,
}

static SOURCE: OnceLock<Source> = OnceLock::new();

/// Record what the binary knows of its source; called once at start-up by the binary.
pub fn set_source(source: Source) {
    let _ = SOURCE.set(source);
}

/// One build of polydem, as an attempt records it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Build {
    /// The crate version.
    pub version: String,
    /// The git commit, where known.
    pub commit: Option<String>,
    /// Whether the tree had uncommitted changes to tracked files, where known.
    pub dirty: Option<bool>,
    /// SHA-256 of the executable file, hex.
    pub exe_sha256: String,
}

impl Build {
    /// `polydem 0.1.0, commit 1a2b3c4d (dirty), executable sha256 5e6f…`, for messages.
    pub fn describe(&self) -> String {
        let commit = match (&self.commit, self.dirty) {
            (Some(c), Some(true)) => format!("commit {} with uncommitted changes", short(c)),
            (Some(c), _) => format!("commit {}", short(c)),
            (None, _) => "no git commit".into(),
        };
        format!(
            "polydem {}, {commit}, executable sha256 {}",
            self.version,
            short(&self.exe_sha256)
        )
    }
}

fn short(hex: &str) -> &str {
    &hex[..hex.len().min(12)]
}

/// A build could not be identified, or is not the one expected.
#[derive(Debug, thiserror::Error)]
pub enum ProvenanceError {
    /// The executable could not be read to hash it.
    #[error("reading this executable ({path}) to identify the build: {cause}")]
    Executable {
        /// The path read.
        path: String,
        /// The error.
        cause: std::io::Error,
    },
    /// The worker is another build than the scheduler that started it.
    #[error(
        "this worker is {worker}, but the scheduler that started it is executable sha256 {scheduler}: \
         the binary was replaced (rebuilt?) while the job ran. Nothing was run. Stop the scheduler \
         (Ctrl-C checkpoints its runs) and start the same command again with the new build, or \
         run long jobs from a copy of the binary kept outside target/"
    )]
    SchedulerMismatch {
        /// This worker's build.
        worker: String,
        /// The scheduler's executable hash.
        scheduler: String,
    },
}

static THIS: OnceLock<Result<Build, String>> = OnceLock::new();

/// This process's build (the executable is hashed once per process).
pub fn this_build() -> Result<&'static Build, ProvenanceError> {
    THIS.get_or_init(|| hash_exe().map_err(|e| e.to_string()).map(with_source))
        .as_ref()
        .map_err(|e| ProvenanceError::Executable {
            path: "/proc/self/exe".into(),
            cause: std::io::Error::other(e.clone()),
        })
}

fn with_source(exe_sha256: String) -> Build {
    let source = SOURCE.get().copied().unwrap_or_default();
    Build {
        version: env!("CARGO_PKG_VERSION").into(),
        commit: source.commit.filter(|c| !c.is_empty()).map(str::to_owned),
        dirty: source.dirty,
        exe_sha256,
    }
}

/// SHA-256 of the running executable. `/proc/self/exe` is the file this process runs even
/// when its path has since been replaced.
fn hash_exe() -> Result<String, ProvenanceError> {
    use sha2::Digest;
    let path = "/proc/self/exe";
    let err = |cause| ProvenanceError::Executable {
        path: path.into(),
        cause,
    };
    let mut file = std::fs::File::open(path).map_err(err)?;
    let mut hasher = sha2::Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = file.read(&mut buf).map_err(err)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect())
}

/// `device:inode` of the running executable.
fn exe_file() -> Option<String> {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::metadata("/proc/self/exe").ok()?;
    Some(format!("{}:{}", m.dev(), m.ino()))
}

/// The value of [`BUILD_ENV`] that a scheduler gives its workers.
pub fn scheduler_token() -> Result<String, ProvenanceError> {
    let build = this_build()?;
    Ok(format!(
        "{}@{}",
        build.exe_sha256,
        exe_file().unwrap_or_default()
    ))
}

/// The environment a scheduler gives each worker it starts: its build ([`BUILD_ENV`]) and,
/// where the user passed `--allow-build-change`, [`ALLOW_CHANGE_ENV`]. A scheduler that
/// cannot hash its own executable says so and gives no build (its workers then do not check).
pub fn worker_env(allow_build_change: bool) -> Vec<(&'static str, String)> {
    let mut env = Vec::new();
    match scheduler_token() {
        Ok(token) => env.push((BUILD_ENV, token)),
        Err(e) => tracing::warn!("workers will not be checked against this build: {e}"),
    }
    if allow_build_change {
        env.push((ALLOW_CHANGE_ENV, "1".into()));
    }
    env
}

/// In a worker: refuse to run if the scheduler that started it ([`BUILD_ENV`]) is another
/// build. The same executable file (device and inode) is the same build without hashing, as a
/// running executable cannot be written; otherwise the hashes decide (a copy of the same
/// binary is the same build).
pub fn check_scheduler_build() -> Result<(), ProvenanceError> {
    let Ok(token) = std::env::var(BUILD_ENV) else {
        return Ok(());
    };
    let (hash, file) = token.split_once('@').unwrap_or((token.as_str(), ""));
    if !file.is_empty() && exe_file().as_deref() == Some(file) {
        // The same file: seed this process's build with the scheduler's hash.
        let _ = THIS.set(Ok(with_source(hash.to_owned())));
        return Ok(());
    }
    let build = this_build()?;
    if build.exe_sha256 == hash {
        Ok(())
    } else {
        Err(ProvenanceError::SchedulerMismatch {
            worker: build.describe(),
            scheduler: short(hash).to_owned(),
        })
    }
}

/// Whether the user allowed resuming checkpoints of another build ([`ALLOW_CHANGE_ENV`]).
pub fn build_change_allowed() -> bool {
    std::env::var(ALLOW_CHANGE_ENV).is_ok_and(|v| v == "1")
}

/// This machine's host name.
pub fn host() -> String {
    nix::unistd::gethostname()
        .ok()
        .and_then(|h| h.into_string().ok())
        .unwrap_or_else(|| "unknown".into())
}

/// One attempt of a run, as the `attempts` table records it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Attempt {
    /// The build that ran it.
    pub build: Build,
    /// The instruction set of the step's hot loops (`avx2` or `baseline`).
    pub isa: String,
    /// Threads the step ran on.
    pub threads: usize,
    /// The host it ran on.
    pub host: String,
    /// The worker's process id.
    pub pid: u32,
    /// The step it started from.
    pub start_step: u64,
    /// Where it resumed a checkpoint written by another build (allowed by the user), that
    /// build's executable hash (`unknown` for a checkpoint from before builds were recorded).
    pub resumed_other_build: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_executable_hash_is_the_sha256_of_the_file() {
        use sha2::Digest;
        let bytes = std::fs::read("/proc/self/exe").expect("read exe");
        let want: String = sha2::Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert_eq!(this_build().expect("build").exe_sha256, want);
        assert_eq!(want.len(), 64);
    }

    #[test]
    fn a_description_names_version_commit_and_hash() {
        let b = Build {
            version: "0.1.0".into(),
            commit: Some("0123456789abcdef0123".into()),
            dirty: Some(true),
            exe_sha256: "ab".repeat(32),
        };
        assert_eq!(
            b.describe(),
            "polydem 0.1.0, commit 0123456789ab with uncommitted changes, executable sha256 abababababab"
        );
    }
}
