//! The integration tests of the `polydem` binary and library, in one test binary: each module
//! was a test file of its own, and one binary links once where 28 linked the same dependencies
//! 28 times. The modules drive the real binary (`CARGO_BIN_EXE_polydem`) on the jobs in
//! `jobs/` and read back its database; `common` holds their shared helpers.
//!
//! `cargo nextest run` runs every test in its own process; `.config/nextest.toml` makes the
//! `slurm` module's tests take turns on their private cluster.

mod common;

mod accuracy;
mod analyze_packing;
mod bench_cli;
mod chapter3_bands;
mod chapter3_sliding;
mod chapter4_layers;
mod chapter4_report;
mod chapter5;
mod experiments;
mod inspect_cli;
mod job_files;
mod load;
mod manage;
mod packing_runs;
mod provenance;
mod quickstart;
mod regressions;
mod relaxation;
mod remote;
mod render;
mod runner;
mod scheduler;
mod serve;
mod shape_study;
mod slurm;
mod step_check;
mod store;
mod threads;
