//! polydem's run model: what a run is, made of the engine's worlds and nothing of files or
//! databases. Its lower layer (base) holds the values every layer shares: quantities and rows
//! ([`quantity`], [`table`]), events ([`event`]), messages and the payload's parts
//! ([`message`], [`state_encoding`]). Above it sit the experiments of Chapters 3–6
//! ([`experiment`]), the observers that watch a run ([`observer`]), the state a run carries
//! between steps ([`run_state`]) and the statistics of their rows ([`analysis`]).

pub mod analysis;
pub mod event;
pub mod experiment;
pub mod message;
pub mod observer;
pub mod quantity;
pub mod run_state;
pub mod state_encoding;
pub mod table;
