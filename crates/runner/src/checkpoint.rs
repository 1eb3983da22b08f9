//! Checkpoint files: the run state with a header, written atomically.
//!
//! Layout: magic `PDMCKPT\0` (8 bytes), format version (u32 LE), payload length (u64 LE),
//! CRC-32 of the payload (u32 LE), payload (the run state of [`polydem_model::run_state`], bincode).
//! Format 1 held only the engine world; format 2 holds world, protocol and observers; format 3
//! adds to every pair's contact history the edge that last separated it; format 4 has format 3's
//! payload, written by the polygon kernel that clips within the slab where two grains can meet,
//! which would not continue a format-3 run bit for bit; format 5 likewise, written by the kernel
//! that builds a touching pair's overlap from the two boundary chains that face each other;
//! format 6 adds the crossings of each touching pair's overlap to its history; format 7 has
//! format 6's payload, written by the step that sums contact forces by blocks of bodies; format 8 keeps each
//! body's position, velocity and acceleration apart from its higher derivatives, which only
//! Gear's integrator carries. A
//! file is written to a temporary name in the same folder, fsynced, renamed into place and the
//! folder fsynced, so a crash leaves either the old set of files or the new one, never a half
//! file under a final name.

use polydem_model::state_encoding::{Saved, StateError};
use std::io::Write;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"PDMCKPT\0";
/// Format version of the header and payload.
pub const FORMAT_VERSION: u32 = 10;
const HEADER: usize = 8 + 4 + 8 + 4;

/// Why a checkpoint could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// File system failure (full or read-only disk, missing folder, …).
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause (in the message, not as a source: it would be printed twice).
        cause: std::io::Error,
    },
    /// Not a checkpoint file.
    #[error("{}: not a polydem checkpoint (bad magic)", path.display())]
    BadMagic {
        /// The file.
        path: PathBuf,
    },
    /// Written by another format version.
    #[error("{}: checkpoint format {found}, but this polydem reads format {FORMAT_VERSION}; finish the run with the polydem that wrote it (nothing was discarded)", path.display())]
    Version {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
    },
    /// Shorter (or longer) than its header says.
    #[error("{}: truncated checkpoint: {found} payload bytes, header says {expected}", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Payload bytes the header announces.
        expected: u64,
        /// Payload bytes present.
        found: u64,
    },
    /// Payload does not match its checksum.
    #[error("{}: checksum mismatch (file {expected:08x}, payload {found:08x}): the file is corrupt", path.display())]
    Checksum {
        /// The file.
        path: PathBuf,
        /// CRC in the header.
        expected: u32,
        /// CRC of the payload.
        found: u32,
    },
    /// Intact, but not the file the catalogue recorded for this run and step (another run's
    /// checkpoint copied into the folder, or an older file under the same name).
    #[error("{}: checksum {found} is not the {expected} recorded for this run and step: the file belongs to another run or attempt", path.display())]
    Foreign {
        /// The file.
        path: PathBuf,
        /// CRC the catalogue recorded.
        expected: String,
        /// CRC of the file's payload.
        found: String,
    },
    /// Payload does not decode.
    #[error("{}: {cause}", path.display())]
    State {
        /// The file.
        path: PathBuf,
        /// Cause (in the message).
        cause: StateError,
    },
}

impl CheckpointError {
    /// Whether the file is not there at all (as opposed to there and damaged).
    pub fn is_missing(&self) -> bool {
        matches!(self, Self::Io { cause, .. } if cause.kind() == std::io::ErrorKind::NotFound)
    }

    /// Whether the file is damaged or gone (truncated, bit-flipped, not a checkpoint, missing):
    /// the run may fall back to an older checkpoint. Anything else — another format version, a
    /// payload this build cannot decode, an I/O failure — is not the file's fault and must not
    /// cost the run its progress.
    pub fn is_damage(&self) -> bool {
        match self {
            Self::Truncated { .. }
            | Self::Checksum { .. }
            | Self::BadMagic { .. }
            | Self::Foreign { .. } => true,
            Self::Io { cause, .. } => cause.kind() == std::io::ErrorKind::NotFound,
            Self::Version { .. } | Self::State { .. } => false,
        }
    }
}

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    /// Final path (the catalogue stores only its file name: the folder follows the database).
    pub path: PathBuf,
    /// File size.
    pub bytes: u64,
    /// CRC-32 of the payload, hex.
    pub checksum: String,
}

/// File name of the checkpoint at `step` (inside the run's folder, [`run_dir`]).
pub fn file_name(step: u64) -> String {
    format!("ckpt-{step:012}.bin")
}

/// Whether `name` is a checkpoint file or a temporary of one.
pub fn is_checkpoint_file(name: &str) -> bool {
    (name.starts_with("ckpt-") && name.ends_with(".bin"))
        || (name.starts_with(".ckpt-") && name.ends_with(".tmp"))
}

/// Write `payload` (an encoded run state) atomically as the checkpoint of `step` in `dir`
/// (created if needed).
pub fn write(dir: &Path, step: u64, payload: &[u8]) -> Result<Written, CheckpointError> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| CheckpointError::Io {
            path,
            cause: source,
        }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let path = dir.join(file_name(step));
    let crc = crc32fast::hash(payload);
    let mut bytes = Vec::with_capacity(HEADER + payload.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc.to_le_bytes());
    bytes.extend_from_slice(payload);
    let tmp = dir.join(format!(".ckpt-{step:012}.tmp"));
    {
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(&bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
    }
    std::fs::rename(&tmp, &path).map_err(io(&path))?;
    if let Ok(d) = std::fs::File::open(dir) {
        d.sync_all().map_err(io(dir))?;
    }
    Ok(Written {
        path,
        bytes: bytes.len() as u64,
        checksum: format!("{crc:08x}"),
    })
}

/// Read and verify a checkpoint, check that its payload's CRC is `expected` (the checksum the
/// catalogue recorded when the file was committed, hex), and decode its run state. An intact
/// file of another run or attempt is [`CheckpointError::Foreign`]: the run falls back as from a
/// damaged file, it never continues another trajectory.
pub fn read_recorded(path: &Path, expected: &str) -> Result<Saved, CheckpointError> {
    read_checked(path, Some(expected))
}

/// Read and verify a checkpoint and decode its run state.
pub fn read(path: &Path) -> Result<Saved, CheckpointError> {
    read_checked(path, None)
}

fn read_checked(path: &Path, expected: Option<&str>) -> Result<Saved, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_owned(),
        cause: source,
    })?;
    let p = || path.to_owned();
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        if bytes.len() < HEADER && bytes.starts_with(&MAGIC[..bytes.len().min(8)]) {
            return Err(CheckpointError::Truncated {
                path: p(),
                expected: 0,
                found: bytes.len() as u64,
            });
        }
        return Err(CheckpointError::BadMagic { path: p() });
    }
    let word = |a: usize, b: usize| -> [u8; 8] {
        let mut w = [0u8; 8];
        w[..b - a].copy_from_slice(&bytes[a..b]);
        w
    };
    let version = u32::from_le_bytes(word(8, 12)[..4].try_into().unwrap_or([0; 4]));
    if version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            path: p(),
            found: version,
        });
    }
    let len = u64::from_le_bytes(word(12, 20));
    let crc = u32::from_le_bytes(word(20, 24)[..4].try_into().unwrap_or([0; 4]));
    let payload = &bytes[HEADER..];
    if payload.len() as u64 != len {
        return Err(CheckpointError::Truncated {
            path: p(),
            expected: len,
            found: payload.len() as u64,
        });
    }
    let found = crc32fast::hash(payload);
    if found != crc {
        return Err(CheckpointError::Checksum {
            path: p(),
            expected: crc,
            found,
        });
    }
    if let Some(expected) = expected {
        let found = format!("{crc:08x}");
        if !found.eq_ignore_ascii_case(expected) {
            return Err(CheckpointError::Foreign {
                path: p(),
                expected: expected.to_string(),
                found,
            });
        }
    }
    Saved::decode(payload).map_err(|cause| CheckpointError::State { path: p(), cause })
}

/// Take a run folder's exclusive lock (`DIR/lock`, flock, without waiting), creating the folder
/// and the lock file if missing: whoever holds it is the only process that writes (or removes)
/// the run's checkpoints and rows. The kernel releases it when the process ends, however it
/// ends. `None`: another process holds it.
pub fn lock_run(dir: &Path) -> Result<Option<std::fs::File>, CheckpointError> {
    use std::os::fd::AsRawFd;
    let io = |path: &Path| {
        let path = path.to_owned();
        move |cause| CheckpointError::Io { path, cause }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let path = dir.join("lock");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(io(&path))?;
    // SAFETY: flock on a file descriptor we own.
    if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
        return Ok(Some(file));
    }
    let e = std::io::Error::last_os_error();
    if e.kind() == std::io::ErrorKind::WouldBlock {
        Ok(None)
    } else {
        Err(io(&path)(e))
    }
}

/// Folder of a run's checkpoints: beside the database, never inside it
/// (`jobs/polydem.db` → `jobs/polydem.runs/run-7/`).
pub fn run_dir(db: &Path, run_id: i64) -> PathBuf {
    // The folder follows the file, not the name it was reached by: through a symbolic link two
    // schedulers would otherwise lock and checkpoint one database's runs in two folders.
    let db = std::fs::canonicalize(db).unwrap_or_else(|_| db.to_path_buf());
    let stem = db
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "polydem".into());
    db.with_file_name(format!("{stem}.runs"))
        .join(format!("run-{run_id}"))
}
