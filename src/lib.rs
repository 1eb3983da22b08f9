//! polydem: the runner around the engine — command line, sample scenes, inspection, benchmarks.
//! The physics lives in the `polydem-engine` crate; this crate only reaches it through scene
//! config → world → step → measurements.

pub mod accuracy;
pub mod analysis;
pub mod checkpoint;
pub mod cli;
pub mod commands;
pub mod event;
pub mod experiment;
pub mod job;
#[cfg(test)]
mod layer_rule;
pub mod message;
pub mod observer;
pub mod plot;
pub mod prepared;
pub mod quantity;
pub mod remote;
pub mod render;
pub mod report;
pub mod run_state;
pub mod scheduler;
pub mod state_encoding;
pub mod store;
pub mod table;
pub mod vtk;
pub mod worker;

/// Log to stderr with `RUST_LOG` filtering (default: info). A worker logs compact lines (no time,
/// no colours): the scheduler re-logs them with its own timestamps.
pub fn init_logging(worker: bool) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    let _ = if worker {
        builder
            .without_time()
            .with_target(false)
            .with_ansi(false)
            .try_init()
    } else {
        builder.with_ansi(tty).try_init()
    };
}
