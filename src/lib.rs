//! polydem: the runner around the engine — command line, sample scenes, inspection, benchmarks.
//! The physics lives in the `polydem-engine` crate; this crate only reaches it through scene
//! config → world → step → measurements.

pub mod cli;
pub mod commands;
#[cfg(test)]
mod layer_rule;
pub mod report;

pub use polydem_draw::{plot, render, vtk};
pub use polydem_model::{
    analysis, event, experiment, message, observer, quantity, run_state, state_encoding, table,
};
pub use polydem_runner::{
    accuracy, checkpoint, cores, job, prepared, provenance, remote, scheduler, store, time_use,
    worker,
};

/// Log to stderr, filtered by `RUST_LOG` as comma-separated `target=level` directives or one
/// default level (default: info). A worker logs compact lines (no time, no colours): the
/// scheduler re-logs them with its own timestamps.
pub fn init_logging(worker: bool) {
    use tracing_subscriber::filter::Targets;
    use tracing_subscriber::prelude::*;
    let targets: Targets = std::env::var("RUST_LOG")
        .ok()
        .and_then(|directives| directives.parse().ok())
        .unwrap_or_else(|| Targets::new().with_default(tracing::Level::INFO));
    let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
    // A closed stderr (a pager or `tee` that went away) must not stop a scheduler: the layer
    // would otherwise report its failed write with `eprintln!`, which panics.
    let layer = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .log_internal_errors(false);
    let layer = if worker {
        layer
            .without_time()
            .with_target(false)
            .with_ansi(false)
            .boxed()
    } else {
        layer.with_ansi(tty).boxed()
    };
    let _ = tracing_subscriber::registry()
        .with(layer.with_filter(targets))
        .try_init();
}
