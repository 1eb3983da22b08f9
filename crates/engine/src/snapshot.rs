//! Serialisation of the whole state, and a hash of it for bitwise comparisons.
//!
//! The encoding is bincode of the serde form of [`World`]: every body with all integrator
//! derivatives, the pair list in its (sorted) order with every tangential spring, walls, blocks,
//! loads, step. Decoding gives a world that continues bitwise identically. The world holds no
//! random stream: randomness is used only while a scene is built, by the builder's own seeded
//! generator.

use crate::world::World;

/// Failure to decode a snapshot.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// The bytes are not a valid encoding of a world.
    #[error("snapshot does not decode: {0}")]
    Decode(#[from] bincode::error::DecodeError),
    /// Serialisation failed.
    #[error("snapshot does not encode: {0}")]
    Encode(#[from] bincode::error::EncodeError),
    /// Decoded, but bytes were left over.
    #[error("snapshot has {0} trailing bytes")]
    Trailing(usize),
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_fixed_int_encoding()
}

/// Encode the whole state.
pub fn encode(w: &World) -> Result<Vec<u8>, SnapshotError> {
    Ok(bincode::serde::encode_to_vec(w, config())?)
}

/// Decode a state written by [`encode`].
pub fn decode(bytes: &[u8]) -> Result<World, SnapshotError> {
    let (w, used): (World, usize) = bincode::serde::decode_from_slice(bytes, config())?;
    if used != bytes.len() {
        return Err(SnapshotError::Trailing(bytes.len() - used));
    }
    Ok(w)
}

/// FNV-1a 64-bit hash of the encoded state: equal hashes ⇔ (practically) bitwise equal states.
pub fn state_hash(w: &World) -> Result<u64, SnapshotError> {
    Ok(fnv1a(&encode(w)?))
}

/// FNV-1a 64-bit hash of bytes.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}
