//! The encoding of a run state as a checkpoint holds it: one versioned bincode payload of the
//! world, the protocol's bytes and each observer's name and bytes ([`Saved`]), and the
//! functions every part uses to write its own state into it. It knows no experiment and no
//! observer, so each of them (and the checkpoint files) can use it without importing the run
//! state that holds them.

use polydem_engine::World;
use serde::{Deserialize, Serialize};

/// A run state that cannot be encoded, decoded or put back together.
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    /// bincode could not encode a part.
    #[error("the run state does not encode: {0}")]
    Encode(#[from] bincode::error::EncodeError),
    /// The bytes are not a run state of this format.
    #[error("the run state does not decode: {0}")]
    Decode(#[from] bincode::error::DecodeError),
    /// Decoded, but bytes were left over.
    #[error("the run state has {0} trailing bytes")]
    Trailing(usize),
    /// One part's state does not fit the part that is to take it back.
    #[error("{part}: {reason}")]
    Part {
        /// Which part (a protocol or an observer).
        part: String,
        /// What does not fit.
        reason: String,
    },
    /// The saved observers are not the ones the run is configured with.
    #[error("the checkpoint holds the observers [{saved}] but the run has [{configured}]")]
    Observers {
        /// Names in the checkpoint.
        saved: String,
        /// Names the run's parameters give.
        configured: String,
    },
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_fixed_int_encoding()
}

/// Encode one part's state with the run state's encoding.
pub fn encode_part<T: Serialize>(value: &T) -> Result<Vec<u8>, StateError> {
    Ok(bincode::serde::encode_to_vec(value, config())?)
}

/// Decode one part's state written by [`encode_part`]; all bytes must be used.
pub fn decode_part<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Result<T, StateError> {
    let (value, used): (T, usize) = bincode::serde::decode_from_slice(bytes, config())?;
    if used != bytes.len() {
        return Err(StateError::Trailing(bytes.len() - used));
    }
    Ok(value)
}

/// A world alone as a run-state payload (no protocol, no observers): what the preparation
/// store keeps, readable with the checkpoint reader.
pub fn encode_world(world: &World) -> Result<Vec<u8>, StateError> {
    encode_part(&SavedRef {
        world,
        protocol: Vec::new(),
        observers: Vec::new(),
    })
}

/// The saved form of a run state, as a checkpoint holds it.
#[derive(Debug, Clone, Deserialize)]
pub struct Saved {
    /// The engine state.
    pub world: World,
    /// The protocol's own bytes.
    pub protocol: Vec<u8>,
    /// Each observer's name and bytes, in the run's order.
    pub observers: Vec<(String, Vec<u8>)>,
}

/// The same layout as [`Saved`], borrowing the world.
#[derive(Serialize)]
pub(crate) struct SavedRef<'a> {
    pub(crate) world: &'a World,
    pub(crate) protocol: Vec<u8>,
    pub(crate) observers: Vec<(String, Vec<u8>)>,
}

impl Saved {
    /// Decode a payload written by the run state's `save`.
    pub fn decode(bytes: &[u8]) -> Result<Self, StateError> {
        decode_part(bytes)
    }
}
