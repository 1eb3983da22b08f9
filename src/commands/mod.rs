//! One file per subcommand.

/// `eprintln!` that survives a closed stderr: a scheduler whose terminal, pager or `tee` went
/// away keeps running its workers instead of panicking (the tracing log ignores such errors
/// too, see `init_logging`).
macro_rules! note {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

pub mod accuracy;
pub mod analyze;
pub mod bench;
pub mod cancel;
pub mod export;
pub mod export_vtk;
pub mod forget;
pub mod inspect;
pub mod jobs;
pub mod output;
pub mod plot;
pub mod query;
pub mod render;
pub mod report;
pub mod run;
pub mod serve;
pub mod shear;
pub mod status;

use crate::cli::{Cli, Command, Inspect};

/// Run a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    // Past the file-size limit (`ulimit -f`) a write fails with EFBIG, which is reported with
    // the file it was for, instead of SIGXFSZ ending the process without a word. Workers
    // inherit the setting.
    // SAFETY: setting a signal to be ignored installs no handler; nothing else runs yet.
    let _ = unsafe {
        nix::sys::signal::signal(
            nix::sys::signal::Signal::SIGXFSZ,
            nix::sys::signal::SigHandler::SigIgn,
        )
    };
    crate::provenance::set_source(crate::provenance::Source {
        commit: Some(env!("POLYDEM_GIT_COMMIT")),
        dirty: match env!("POLYDEM_GIT_STATE") {
            "dirty" => Some(true),
            "clean" => Some(false),
            _ => None,
        },
    });
    match cli.command {
        Command::Inspect {
            what: Inspect::Contact { file },
        } => inspect::contact(&file),
        Command::Shear(args) => shear::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Run(args) => run::run(&args),
        Command::Resume(args) => run::resume(&args),
        Command::Status(args) => status::run(&args),
        Command::Query(args) => query::run(&args),
        Command::Analyze(args) => analyze::run(&args),
        Command::Worker(args) => crate::worker::main(&args),
        Command::Jobs(args) => jobs::run(&args),
        Command::Cancel(args) => cancel::run(&args),
        Command::Forget(args) => forget::run(&args),
        Command::Export(args) => export::run(&args),
        Command::Accuracy(args) => accuracy::run(&args),
        Command::Render(args) => render::run(&args),
        Command::Plot(args) => plot::run(&args),
        Command::Report(args) => report::run(&args),
        Command::Serve(args) => serve::run(&args),
    }
}
