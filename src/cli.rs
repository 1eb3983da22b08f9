//! Command-line types (clap). Nothing else in the crate depends on clap.

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

pub use crate::worker::WorkerArgs;

/// polydem: 2D DEM of polygon and disc packings (after Peña, Stuttgart 2008).
#[derive(Debug, Parser)]
#[command(name = "polydem", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Inspect engine computations on small inputs.
    Inspect {
        /// What to inspect.
        #[command(subcommand)]
        what: Inspect,
    },
    /// Run the Chapter 5 slow-shear cell for a number of steps and print its state.
    Shear(ShearArgs),
    /// Measure particle-steps per second of the standard benchmark scenes.
    Bench(BenchArgs),
    /// Expand a job file's sweep into runs (idempotently) and run what is unfinished.
    Run(RunArgs),
    /// Continue the interrupted or unfinished runs of every job in the database.
    Resume(ResumeArgs),
    /// List runs with state, progress and error.
    Status(StatusArgs),
    /// Run read-only SQL against the database.
    Query(QueryArgs),
    /// A read-only web dashboard of the database: jobs and runs with live progress, each run's
    /// time series and avalanches, and the catalogue's SQL box.
    Serve(ServeArgs),
    /// Statistics of the avalanche catalogue (Gutenberg–Richter, Omori, failure probability) and
    /// of packings (critical state, Mohr–Coulomb), per run and pooled.
    Analyze(AnalyzeArgs),
    /// Internal: run one run of the database as a worker process (started by the scheduler).
    #[command(hide = true)]
    Worker(WorkerArgs),
    /// List the jobs of the database: versions and runs by state.
    Jobs(JobsArgs),
    /// Cancel runs so that run/resume never start them again (or undo that with --undo).
    Cancel(CancelArgs),
    /// Delete runs with their samples, checkpoints and folders from the database.
    Forget(ForgetArgs),
    /// Write one run's time series with its parameters as CSV or JSON.
    Export(ExportArgs),
    /// Choose Δt: run one run of a job, shortened, at a ladder of Δt/t_c for each integrator ×
    /// tangential model, and report speed against error (thesis Chapter 6).
    Accuracy(Box<AccuracyArgs>),
    /// Draw a run's state (a kept frame or checkpoint) as PNG or SVG: particles coloured by a
    /// field, walls, periodic images, force chains, contact strain, principal axes.
    Render(Box<RenderArgs>),
    /// Plot sampled quantities of a selection of runs against strain, step or time, one line
    /// per run with its swept values in the legend (PNG or SVG).
    Plot(Box<PlotArgs>),
    /// Write a chapter of the thesis computed from the database as a markdown page with its
    /// figures, next to the thesis's numbers.
    Report(ReportArgs),
}

/// Default database of every command: `jobs/polydem.db` in the current folder, shared by every
/// job; `--db` or the environment variable `POLYDEM_DB` choose another.
pub const DEFAULT_DB: &str = "jobs/polydem.db";

/// One worker per core available to this process.
fn default_workers() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `polydem run`
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Job file (TOML).
    pub job: PathBuf,
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Worker processes running at once (default: the number of cores).
    #[arg(long, default_value_t = default_workers())]
    pub workers: usize,
    /// Also retry runs that are `failed`.
    #[arg(long)]
    pub retry_failed: bool,
    /// Start without asking even when the estimate of CPU time, memory or checkpoint storage is
    /// large.
    #[arg(long)]
    pub yes: bool,
    /// Print the job's runs, time steps and estimate (CPU and wall time, memory, checkpoints)
    /// and stop: nothing is started and the database is not written.
    #[arg(long, conflicts_with = "yes")]
    pub estimate: bool,
    /// Only the runs of the sweep with these values of a swept key, `KEY=VALUE[,VALUE…]`
    /// (repeatable; all must hold), e.g. `--only scene.prepare.seed=1` to run one seed of a
    /// study first. They are the job's own runs: running the whole job later continues from them.
    #[arg(long, value_name = "KEY=VALUE")]
    pub only: Vec<crate::job::only::Only>,
    /// Threads each run steps on, overriding the job's `[run] threads` (default: that key, else
    /// the scheduler's share of the free cores). Never more than the free cores: a larger count
    /// is cut down, with a warning. Results are bitwise the same on any count.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub threads: Option<u64>,
    /// Where the workers run: `local` processes, or `slurm` batch jobs (with the job file's
    /// `[launcher]` options; this process stays to ingest their results).
    #[arg(long, value_enum, default_value_t = LauncherKind::Local)]
    pub launcher: LauncherKind,
    /// Restart from step 0, deleting their samples, the unfinished runs whose recorded
    /// checkpoint files are all missing (a database copied or moved without its `.runs`
    /// folder). Without it, such runs stop the command before anything starts or changes.
    #[arg(long)]
    pub recompute: bool,
    /// Let runs continue from checkpoints written by another build of polydem (a rebuilt or
    /// upgraded binary). Without it such a run is left as it is, with a message naming both
    /// builds; with it, the attempt records the build it continued.
    #[arg(long)]
    pub allow_build_change: bool,
}

/// Where `polydem run` runs its workers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LauncherKind {
    /// Worker processes on this machine.
    Local,
    /// Slurm batch jobs, one per run, on the cluster's nodes.
    Slurm,
}

/// `polydem resume`
#[derive(Debug, clap::Args)]
pub struct ResumeArgs {
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Worker processes running at once (default: the number of cores).
    #[arg(long, default_value_t = default_workers())]
    pub workers: usize,
    /// Also retry runs that are `failed`.
    #[arg(long)]
    pub retry_failed: bool,
    /// Threads each run steps on, overriding the recorded `[run] threads` (as for `polydem run`).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub threads: Option<u64>,
    /// Where the workers run, as for `polydem run`; `slurm` uses the `[launcher]` table of the
    /// newest recorded version of each unfinished run's job (they must agree).
    #[arg(long, value_enum, default_value_t = LauncherKind::Local)]
    pub launcher: LauncherKind,
    /// Restart from step 0, deleting their samples, the unfinished runs whose recorded
    /// checkpoint files are all missing (a database copied or moved without its `.runs`
    /// folder). Without it, such runs stop the command before anything starts or changes.
    #[arg(long)]
    pub recompute: bool,
    /// Let runs continue from checkpoints written by another build of polydem (a rebuilt or
    /// upgraded binary). Without it such a run is left as it is, with a message naming both
    /// builds; with it, the attempt records the build it continued.
    #[arg(long)]
    pub allow_build_change: bool,
}

/// `polydem status`
#[derive(Debug, clap::Args)]
pub struct StatusArgs {
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Print JSON instead of a table (parameters as JSON objects).
    #[arg(long)]
    pub json: bool,
    /// Only the runs of this job (by name).
    #[arg(long)]
    pub job: Option<String>,
    /// Only runs with this status (queued, running, done, failed, interrupted, stale); may be
    /// repeated.
    #[arg(long = "status", value_name = "STATUS")]
    pub statuses: Vec<String>,
    /// Only this run, with each of its attempts: the build that ran it (version, git commit,
    /// executable hash), instruction set, threads, host and the step it started from.
    #[arg(long = "run", value_name = "ID")]
    pub run: Option<i64>,
}

/// Output format of `polydem query`.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum QueryFormat {
    /// Aligned text table.
    Table,
    /// Comma-separated values with a header line.
    Csv,
    /// A JSON array of objects.
    Json,
}

/// `polydem query`
#[derive(Debug, clap::Args)]
pub struct QueryArgs {
    /// The SQL (read-only).
    pub sql: String,
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value_t = QueryFormat::Table)]
    pub format: QueryFormat,
}

/// `polydem serve`
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Database (opened read-only; it may be written by a running job meanwhile).
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Address to listen on. Only localhost by default: the page has no login, so another
    /// address lets anyone who can reach it read the database.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub bind: String,
}

/// `polydem inspect …`
#[derive(Debug, Subcommand)]
pub enum Inspect {
    /// Contact geometry of two polygons given in a JSON file (world-frame vertices and `kn`).
    Contact {
        /// JSON file: `{"polygon_i": [[x,y],…], "polygon_j": [[x,y],…], "kn": N/m}`.
        file: PathBuf,
    },
}

/// Aspect-ratio stretch axis.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Axis {
    /// Horizontal (along the shear direction).
    H,
    /// Vertical.
    V,
}

/// Tangential spring model.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Tangential {
    /// Cundall–Strack (Eq. 2.5).
    Cundall,
    /// The thesis's geometric increment (Sec. 6.3).
    Geometric,
}

/// Integrator.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum IntegratorArg {
    /// Gear 5th-order predictor–corrector.
    Gear,
    /// Velocity Verlet.
    Verlet,
}

/// `polydem shear`
#[derive(Debug, clap::Args)]
pub struct ShearArgs {
    /// Steps to run.
    #[arg(long, default_value_t = 10_000)]
    pub steps: u64,
    /// Lattice size n (n × n particles).
    #[arg(long, default_value_t = 16)]
    pub size: usize,
    /// Aspect ratio λ.
    #[arg(long, default_value_t = 1.0)]
    pub lambda: f64,
    /// Stretch axis.
    #[arg(long, value_enum, default_value_t = Axis::H)]
    pub axis: Axis,
    /// Friction coefficient μ.
    #[arg(long, default_value_t = 0.5)]
    pub mu: f64,
    /// Tessellation seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Tangential model.
    #[arg(long, value_enum, default_value_t = Tangential::Cundall)]
    pub tangential: Tangential,
    /// Integrator.
    #[arg(long, value_enum, default_value_t = IntegratorArg::Gear)]
    pub integrator: IntegratorArg,
    /// Print a sample line every this many steps (0: only at the end).
    #[arg(long, default_value_t = 0)]
    pub every: u64,
}

/// `polydem bench`
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Steps measured per scene (after warm-up), in five blocks of which the fastest is reported.
    #[arg(long, default_value_t = 1000)]
    pub steps: u64,
    /// Only the scene of this exact name, or else the scenes whose name contains this. The scaling family (`scale-polygons-N`,
    /// `scale-discs-N`, N = 10³ … 10⁶, with memory per particle) runs only when this names it,
    /// e.g. `--only scale`.
    #[arg(long)]
    pub only: Option<String>,
    /// Testing: instead of timing, write the disc scene selected by `--only` as a LAMMPS twin
    /// (`scene.data` and `scene.vars` in this folder) for `scripts/bench-vs-lammps.sh`.
    #[arg(long, hide = true, value_name = "DIR", requires = "only")]
    pub write_lammps: Option<PathBuf>,
    /// Print JSON instead of a table: the same rows, with version, date and core count.
    #[arg(long)]
    pub json: bool,
    /// Threads to step each scene on; a comma-separated list (e.g. `1,2`) measures each scene
    /// on each count and adds the speedup over the first count.
    #[arg(long, value_delimiter = ',', default_value = "1", value_parser = clap::value_parser!(u64).range(1..))]
    pub threads: Vec<u64>,
    /// Instruction sets of the step's hot loops to measure, `baseline` and/or `avx2`, e.g.
    /// `baseline,avx2` for what the AVX2 copy buys (each thread count on each set; the speedup
    /// is over the first). Default: the best this CPU runs. The results are bitwise the same.
    #[arg(long, value_delimiter = ',')]
    pub isa: Vec<polydem_engine::isa::InstructionSet>,
}

/// `polydem jobs`
#[derive(Debug, clap::Args)]
pub struct JobsArgs {
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Which runs `cancel` and `forget` act on: every run of a job, or runs by id.
#[derive(Debug, clap::Args)]
#[group(required = true, multiple = false)]
pub struct RunSelection {
    /// Every run of the job of this name (all its versions; `polydem jobs` lists the names).
    #[arg(long, value_name = "NAME")]
    pub job: Option<String>,
    /// These runs (`polydem status` lists the ids): `--run 3 4` or `--run 3 --run 4`.
    #[arg(long = "run", value_name = "ID", num_args = 1..)]
    pub runs: Vec<i64>,
}

/// `polydem cancel`
#[derive(Debug, clap::Args)]
pub struct CancelArgs {
    /// The runs.
    #[command(flatten)]
    pub select: RunSelection,
    /// Undo an earlier cancel: the runs become runnable again where they stopped.
    #[arg(long)]
    pub undo: bool,
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
}

/// `polydem forget`
#[derive(Debug, clap::Args)]
pub struct ForgetArgs {
    /// The runs.
    #[command(flatten)]
    pub select: RunSelection,
    /// Do not ask for confirmation (required when stdin is not a terminal).
    #[arg(long)]
    pub yes: bool,
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
}

/// Output format of `polydem export`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExportFormat {
    /// `# key = value` header lines (run and parameters), a header row, one row per sample.
    Csv,
    /// One object: `run`, `params`, `columns` and `samples` (an array of rows).
    Json,
}

/// `polydem export`
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct ExportArgs {
    /// Another kind of export than the time series.
    #[command(subcommand)]
    pub what: Option<ExportWhat>,
    /// The run id (`polydem status` lists them).
    #[arg(required = true)]
    pub run: Option<i64>,
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value_t = ExportFormat::Csv)]
    pub format: ExportFormat,
    /// Write to this file (replaced only once the export is complete) instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// Exports other than the time series.
#[derive(Debug, Subcommand)]
pub enum ExportWhat {
    /// ParaView files of a run's kept states: `particles-STEP.vtp` (polygons with per-particle
    /// fields), `contacts-STEP.vtp` (lines with forces) and the time series `particles.pvd`,
    /// `contacts.pvd`.
    Vtk(VtkArgs),
}

/// `polydem export vtk`
#[derive(Debug, clap::Args)]
pub struct VtkArgs {
    /// The run id (`polydem status` lists them).
    pub run: i64,
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Folder to write to (default `run-N-vtk`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// The x axis of `polydem plot`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlotAxis {
    /// The experiment's strain (γ of a shear cell; ε₁ of a biaxial test).
    Strain,
    /// Step number.
    Step,
    /// Simulated time (s).
    Time,
}

/// `polydem report`
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// Which chapter.
    #[command(subcommand)]
    pub chapter: ReportChapter,
}

/// The chapters `polydem report` can write.
#[derive(Debug, Subcommand)]
pub enum ReportChapter {
    /// Chapter 5 (Secs. 5.3–5.6): the avalanche catalogue of every slow-shear run under each
    /// definition of E_k⁰, Gutenberg–Richter both ways, Omori, the failure probabilities, the
    /// reading interval and the strain window, with the figures (docs/chapter5.md).
    Chapter5(Chapter5Args),
    /// Chapter 6 (Secs. 6.2–6.3): the two-particle relaxation test, t_R against Δt/t_c for
    /// both springs, the admissible steps T_t beside the thesis's, the error law and which Δt to
    /// pick, with the figures (docs/chapter6/).
    Chapter6(Chapter6Args),
    /// Chapter 3 (Sec. 3.3): biaxial tests beside the thesis: the preparations' void ratios,
    /// the critical state of dense and loose samples (the line of Eq. 3.6, M and φ_cs of
    /// Eq. 3.7, Z, the anisotropy line of Fig. 3.12), the Mohr–Coulomb envelopes and the friction
    /// law of Fig. 3.15, with the figures (docs/chapter3/).
    Chapter3(Chapter3Args),
    /// Chapter 4 (Secs. 4.1–4.3): isotropic compressions, biaxial tests and shear cells of
    /// stretched grains beside the thesis: e_min/e_max and Z against λ, the stretch axis's
    /// effect on density and fabric, peak, dilation and reorientation in biaxial tests, the
    /// shear cells' steady states, directions, rotation profiles and PDFs, and the
    /// seven trends in λ of Sec. 4.3.5 as checks that pass or fail, with the figures
    /// (docs/chapter4/).
    Chapter4(Chapter4Args),
}

/// `polydem report chapter4`
#[derive(Debug, clap::Args)]
pub struct Chapter4Args {
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// SQL condition over the columns of the `packing_runs` view (default: every isotropic
    /// compression, biaxial test and shear cell, `kind IN ('prepare', 'biaxial',
    /// 'shear_cell')`; biaxial tests count when the selection has one of stretched grains).
    #[arg(long = "where", value_name = "SQL")]
    pub r#where: Option<String>,
    /// The shear strain γ from which a shear cell is in its steady state.
    #[arg(long, default_value_t = crate::report::chapter4::STEADY_FROM)]
    pub from: f64,
    /// Folder of the page (chapter4.md) and its figures.
    #[arg(long, default_value = "chapter4-report")]
    pub out: PathBuf,
    /// Also print the page's numbers as JSON on stdout (after the page's path).
    #[arg(long)]
    pub json: bool,
}

/// `polydem report chapter3`
#[derive(Debug, clap::Args)]
pub struct Chapter3Args {
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// SQL condition over the columns of the `packing_runs` view, as for `analyze
    /// critical-state --where` (default: every biaxial run, `kind = 'biaxial'`).
    #[arg(long = "where", value_name = "SQL")]
    pub r#where: Option<String>,
    /// The steady-state rule of the critical state.
    #[command(flatten)]
    pub steady: SteadyArgs,
    /// Folder of the page (chapter3.md) and its figures.
    #[arg(long, default_value = "chapter3-report")]
    pub out: PathBuf,
    /// Also print the page's numbers as JSON on stdout (after the page's path).
    #[arg(long)]
    pub json: bool,
}

/// The definition of E_k⁰ a report's main tables use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LevelArg {
    /// The kinetic energy of the measured mean velocity profile (thesis Sec. 5.3).
    Profile,
    /// The kinetic energy of the affine profile γ̇ (y − y_c).
    Affine,
    /// 3 × the median E_k over the calibration strain (the online default).
    Median,
    /// The value of `--threshold`.
    Given,
}

/// `polydem report chapter5`
#[derive(Debug, clap::Args)]
pub struct Chapter5Args {
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Only the runs of this job (default: every slow-shear run with `[avalanches]`).
    #[arg(long)]
    pub job: Option<String>,
    /// Only these runs (comma-separated ids).
    #[arg(long, value_delimiter = ',')]
    pub runs: Vec<i64>,
    /// The definition of E_k⁰ of the main tables (all three are shown side by side).
    #[arg(long, value_enum, default_value = "profile")]
    pub level: LevelArg,
    /// A stationary level E_k⁰ of your own (J), shown beside the measured ones (`--level given`
    /// makes it the main one).
    #[arg(long)]
    pub threshold: Option<f64>,
    /// Layers of the velocity profile (default: the tiling's free rows, ny − 2).
    #[arg(long)]
    pub layers: Option<usize>,
    /// Folder of the page (chapter5.md) and its figures.
    #[arg(long, default_value = "chapter5-report")]
    pub out: PathBuf,
}

/// `polydem report chapter6`
#[derive(Debug, clap::Args)]
pub struct Chapter6Args {
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// SQL condition over the columns of the `relaxation_runs` view, as for `analyze
    /// relaxation --where` (default: every relaxation run).
    #[arg(long = "where", value_name = "SQL")]
    pub r#where: Option<String>,
    /// The fit.
    #[command(flatten)]
    pub fit: RelaxationFitArgs,
    /// Folder of the page (chapter6.md) and its figures.
    #[arg(long, default_value = "chapter6-report")]
    pub out: PathBuf,
    /// Also print the page's numbers as JSON on stdout (after the page's path).
    #[arg(long)]
    pub json: bool,
}

/// `polydem plot`
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// What to plot.
    #[command(subcommand)]
    pub what: PlotWhat,
}

/// The plots of `polydem plot`.
#[derive(Debug, Subcommand)]
pub enum PlotWhat {
    /// A sampled quantity against strain, step or time, one line per run with its swept values
    /// in the legend.
    Series(PlotSeriesArgs),
    /// A layer profile recorded at the job's `snapshots` (`profiles`: rotation_mean,
    /// rotation_abs_mean, velocity_x, …) against height, one line per run.
    Profile(PlotSnapshotArgs),
    /// A distribution recorded at the job's `snapshots` (`distributions`): the polar ones
    /// (normal_polar, branch_polar, orientation_polar) as closed curves ρ(θ), the others
    /// (rotation_pdf) as densities against their variable.
    Distribution(PlotSnapshotArgs),
}

/// Which runs a plot shows and where it goes.
#[derive(Debug, clap::Args)]
pub struct PlotRuns {
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Runs of the job with this name.
    #[arg(long, conflicts_with = "runs")]
    pub job: Option<String>,
    /// These runs, e.g. `--runs 1,2,5`.
    #[arg(long, value_delimiter = ',')]
    pub runs: Vec<i64>,
    /// Output file, PNG or SVG by its extension.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Image size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "900x560")]
    pub size: String,
}

/// `polydem plot series`
#[derive(Debug, clap::Args)]
pub struct PlotSeriesArgs {
    /// The sampled quantity on the y axis: a column of `samples`, e.g. `sin_phi`, `void_ratio`,
    /// `coordination`, `kinetic_energy`, `sliding_fraction`; or the difference `A-B` or ratio
    /// `A/B` of two, e.g. `fabric_yy-fabric_xx` (F₁₁ − F₂₂ of a biaxial test) or
    /// `shear_force/normal_force`.
    pub quantity: String,
    /// Runs and output.
    #[command(flatten)]
    pub select: PlotRuns,
    /// The x axis.
    #[arg(long, value_enum, default_value_t = PlotAxis::Strain)]
    pub x: PlotAxis,
    /// Logarithmic y axis (e.g. for kinetic_energy).
    #[arg(long)]
    pub log_y: bool,
}

/// `polydem plot profile|distribution`
#[derive(Debug, clap::Args)]
pub struct PlotSnapshotArgs {
    /// The recorded name, e.g. `rotation_mean` or `normal_polar`.
    pub name: String,
    /// Runs and output.
    #[command(flatten)]
    pub select: PlotRuns,
    /// The snapshot nearest this strain (default: each run's last).
    #[arg(long)]
    pub strain: Option<f64>,
}

/// Image file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ImageFormat {
    /// Raster image (the SVG rasterised).
    Png,
    /// Vector drawing.
    Svg,
}

/// What colours the particles in `polydem render`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ColourBy {
    /// Nothing: grey.
    None,
    /// Rotation accumulated since the run's first kept state (°).
    Rotation,
    /// Kinetic energy of each particle (J, logarithmic).
    KineticEnergy,
    /// Orientation θᵖ of the long axis (°, cyclic).
    Orientation,
    /// Stripe of the particle's height in the run's first kept state.
    Layer,
    /// Stripe of the particle's x in the run's first kept state: sheared, the stripes tilt
    /// with the displacement profile and kink at a shear band.
    Column,
}

/// Tensors whose principal axes `polydem render --axes` draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AxesArg {
    /// Mean fabric tensor ⟨F⟩.
    Fabric,
    /// Mean inertia tensor ⟨I⟩.
    Inertia,
    /// Stress tensor σ.
    Stress,
}

/// `polydem render`
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// The run id (`polydem status` lists them).
    #[arg(required_unless_present = "checkpoint")]
    pub run: Option<i64>,
    /// Draw this checkpoint file instead of a run of the database.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["run", "all", "step", "strain", "animate"])]
    pub checkpoint: Option<PathBuf>,
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// The kept state at this step (default: the newest).
    #[arg(long, conflicts_with_all = ["strain", "all", "animate"])]
    pub step: Option<u64>,
    /// The kept state whose strain is nearest to this.
    #[arg(long, conflicts_with_all = ["all", "animate"])]
    pub strain: Option<f64>,
    /// Every kept state, oldest first, as numbered frames in the folder `--out`.
    #[arg(long)]
    pub all: bool,
    /// Every kept state, oldest first, as one animated PNG (APNG, which browsers play) written
    /// to FILE; the frames share one view and one colour scale.
    #[arg(long, value_name = "FILE")]
    pub animate: Option<PathBuf>,
    /// Frames per second of `--animate`.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u16).range(1..=100))]
    pub fps: u16,
    /// Colour the particles by this field.
    #[arg(long = "color", value_enum, default_value_t = ColourBy::Rotation)]
    pub colour: ColourBy,
    /// Stripes of `--color layer` and `--color column`.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u16).range(1..=64))]
    pub layers: u16,
    /// Draw the force network (centroid to centroid, width ∝ |f|).
    #[arg(long)]
    pub forces: bool,
    /// Draw contact dots with diameter ∝ elastic deformation.
    #[arg(long)]
    pub strain_dots: bool,
    /// Principal axes to draw, e.g. `--axes fabric,stress`.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub axes: Vec<AxesArg>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(100..=20000))]
    pub width: u32,
    /// Output file (or folder with `--all`); default `run-N-step-S.png`.
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,
    /// Image format (default: from the file's extension, else PNG).
    #[arg(long, value_enum)]
    pub format: Option<ImageFormat>,
}

impl RenderArgs {
    /// The drawing options these arguments ask for.
    pub fn options(&self) -> crate::render::Options {
        use crate::render::{Axes, Field};
        crate::render::Options {
            field: match self.colour {
                ColourBy::None => Field::None,
                ColourBy::Rotation => Field::Rotation,
                ColourBy::KineticEnergy => Field::KineticEnergy,
                ColourBy::Orientation => Field::Orientation,
                ColourBy::Layer => Field::Layer,
                ColourBy::Column => Field::Column,
            },
            layers: usize::from(self.layers),
            forces: self.forces,
            strain_dots: self.strain_dots,
            axes: self
                .axes
                .iter()
                .map(|a| match a {
                    AxesArg::Fabric => Axes::Fabric,
                    AxesArg::Inertia => Axes::Inertia,
                    AxesArg::Stress => Axes::Stress,
                })
                .collect(),
            width: self.width,
        }
    }

    /// The format for the file `out`: `--format`, else its extension, else PNG.
    pub fn format_for(&self, out: &std::path::Path) -> ImageFormat {
        self.format
            .unwrap_or_else(|| match out.extension().and_then(|e| e.to_str()) {
                Some(e) if e.eq_ignore_ascii_case("svg") => ImageFormat::Svg,
                _ => ImageFormat::Png,
            })
    }
}

/// `polydem analyze …`
#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// Which analysis.
    #[command(subcommand)]
    pub analysis: Analysis,
}

/// The analyses: of the avalanche catalogue (selection over the `catalogue` view) and of packing
/// runs (selection over the `packing_runs` view).
#[derive(Debug, Subcommand)]
pub enum Analysis {
    /// Distribution of the released energy E_r: maximum-likelihood power law (α ± se, x_min by
    /// the Kolmogorov–Smirnov distance) and the thesis's log-binned exponent c (Sec. 5.4).
    GutenbergRichter(GutenbergRichterArgs),
    /// Mainshock/aftershock sequences and the fit of n(t) = c/(1+t)^p to the waiting times
    /// (Eq. 5.3, Sec. 5.5).
    Omori(OmoriArgs),
    /// P(A_E | Δτ/Δγ) and P(A_E | F_s/F_n) by Bayes (Eq. 5.4) on strain increments, with the
    /// fitted logarithmic decay q (Sec. 5.6).
    FailureProbability(FailureArgs),
    /// Steady (critical) state of each run: e, p′, q, sin φ, Z and deviatoric fabric with their
    /// standard deviations; across the runs the critical state line e = e_ref exp(−n p′/p′_ref)
    /// (Eq. 3.6) and M = q/p′ = 2 sin φ_cs (Eq. 3.7) (Sec. 3.3.1).
    CriticalState(CriticalStateArgs),
    /// Peak state of each run, the Mohr–Coulomb envelope (φ_peak, cohesion c) of each friction
    /// μ over its confining pressures, and φ_peak = a φ_micro^b + d across μ (Sec. 3.3.3,
    /// Fig. 3.15).
    MohrCoulomb(MohrCoulombArgs),
    /// Relaxation time t_R of each two-particle run fitted to its E_k envelope (Eq. 6.2), and
    /// for each model the largest Δt/t_c at which t_R is within --tolerance of its converged
    /// value (T_t of Eq. 6.3), with the geometric/Cundall ratio of it (Sec. 6.2–6.3).
    Relaxation(RelaxationArgs),
}

impl Analysis {
    /// The database.
    pub fn db(&self) -> &PathBuf {
        match self {
            Analysis::GutenbergRichter(a) => &a.select.db,
            Analysis::Omori(a) => &a.select.db,
            Analysis::FailureProbability(a) => &a.select.db,
            Analysis::CriticalState(a) => &a.select.db,
            Analysis::MohrCoulomb(a) => &a.select.db,
            Analysis::Relaxation(a) => &a.select.db,
        }
    }

    /// The `--where` condition, if given.
    pub fn condition(&self) -> Option<&str> {
        match self {
            Analysis::GutenbergRichter(a) => a.select.r#where.as_deref(),
            Analysis::Omori(a) => a.select.r#where.as_deref(),
            Analysis::FailureProbability(a) => a.select.r#where.as_deref(),
            Analysis::CriticalState(a) => a.select.r#where.as_deref(),
            Analysis::MohrCoulomb(a) => a.select.r#where.as_deref(),
            Analysis::Relaxation(a) => a.select.r#where.as_deref(),
        }
    }

    /// The output format.
    pub fn format(&self) -> QueryFormat {
        match self {
            Analysis::GutenbergRichter(a) => a.select.format,
            Analysis::Omori(a) => a.select.format,
            Analysis::FailureProbability(a) => a.select.format,
            Analysis::CriticalState(a) => a.select.format,
            Analysis::MohrCoulomb(a) => a.select.format,
            Analysis::Relaxation(a) => a.select.format,
        }
    }

    /// The `--plot` file, if given.
    pub fn plot(&self) -> Option<&PathBuf> {
        match self {
            Analysis::GutenbergRichter(a) => a.select.plot.as_ref(),
            Analysis::Omori(a) => a.select.plot.as_ref(),
            Analysis::FailureProbability(a) => a.select.plot.as_ref(),
            Analysis::CriticalState(a) => a.select.plot.as_ref(),
            Analysis::MohrCoulomb(a) => a.select.plot.as_ref(),
            Analysis::Relaxation(a) => a.select.plot.as_ref(),
        }
    }

    /// The name recorded in `fits.analysis`.
    pub fn name(&self) -> &'static str {
        match self {
            Analysis::GutenbergRichter(_) => "gutenberg-richter",
            Analysis::Omori(_) => "omori",
            Analysis::FailureProbability(_) => "failure-probability",
            Analysis::CriticalState(_) => "critical-state",
            Analysis::MohrCoulomb(_) => "mohr-coulomb",
            Analysis::Relaxation(_) => "relaxation",
        }
    }
}

/// Which events an analysis reads, and how it prints.
#[derive(Debug, clap::Args)]
pub struct SelectArgs {
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// SQL condition over the columns of the `catalogue` view, e.g. "lambda = 2.3 AND
    /// orientation = 'H'" (evaluated read-only).
    #[arg(long = "where", value_name = "SQL")]
    pub r#where: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = QueryFormat::Table)]
    pub format: QueryFormat,
    /// Also draw the analysis's chart to this PNG or SVG file (gutenberg-richter, omori).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// `polydem analyze gutenberg-richter`
#[derive(Debug, clap::Args)]
pub struct GutenbergRichterArgs {
    /// Events and output.
    #[command(flatten)]
    pub select: SelectArgs,
    /// Logarithmic bins per decade of E_r for the thesis's straight-line exponent.
    #[arg(long, default_value_t = 5)]
    pub bins_per_decade: usize,
}

/// `polydem analyze omori`
#[derive(Debug, clap::Args)]
pub struct OmoriArgs {
    /// Events and output.
    #[command(flatten)]
    pub select: SelectArgs,
    /// Seconds of simulated time per unit of t in n(t) = c/(1+t)^p.
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
}

/// `polydem analyze failure-probability`
#[derive(Debug, clap::Args)]
pub struct FailureArgs {
    /// Events and output.
    #[command(flatten)]
    pub select: SelectArgs,
    /// Strain increment dγ of the series (the thesis's 0.0016); the samples must be finer.
    #[arg(long, default_value_t = 0.0016)]
    pub dgamma: f64,
    /// Equal-width bins of the stiffness and of F_s/F_n.
    #[arg(long, default_value_t = 12)]
    pub bins: usize,
}

/// Which packing runs an analysis reads, and how it prints.
#[derive(Debug, clap::Args)]
pub struct PackingSelectArgs {
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// SQL condition over the columns of the `packing_runs` view (run_id, job_id, job, kind, p0,
    /// p0_source, mu, lambda, protocol, seed, status), e.g. "mu = 0.5 AND protocol = 'dense'"
    /// (evaluated read-only).
    #[arg(long = "where", value_name = "SQL")]
    pub r#where: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = QueryFormat::Table)]
    pub format: QueryFormat,
    /// Also draw the analysis's chart to this PNG or SVG file (critical-state: e–p′ and q–p′
    /// side by side).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// `polydem analyze critical-state`
#[derive(Debug, clap::Args)]
pub struct CriticalStateArgs {
    /// Runs and output.
    #[command(flatten)]
    pub select: PackingSelectArgs,
    /// The steady-state rule.
    #[command(flatten)]
    pub steady: SteadyArgs,
}

/// The steady-state rule of `analyze critical-state` and `report chapter3` (thesis Sec. 3.3.1).
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct SteadyArgs {
    /// Largest drift (and offset from the final window's mean) of e and sin φ within a window of
    /// the steady state, in units of their fluctuation about the window's fitted line.
    #[arg(long, default_value_t = 2.0)]
    pub tolerance: f64,
    /// Strain span W of the windows, and the shortest steady state.
    #[arg(long, value_name = "W", default_value_t = 0.05)]
    pub window: f64,
}

impl SteadyArgs {
    /// The rule these arguments give.
    pub fn rule(&self) -> crate::analysis::critical_state::SteadyRule {
        crate::analysis::critical_state::SteadyRule {
            min_span: self.window,
            tolerance: self.tolerance,
            ..Default::default()
        }
    }
}

/// `polydem analyze mohr-coulomb`
#[derive(Debug, clap::Args)]
pub struct MohrCoulombArgs {
    /// Runs and output.
    #[command(flatten)]
    pub select: PackingSelectArgs,
}

/// `polydem analyze relaxation`
#[derive(Debug, clap::Args)]
pub struct RelaxationArgs {
    /// Runs and output.
    #[command(flatten)]
    pub select: RelaxationSelectArgs,
    /// The fit.
    #[command(flatten)]
    pub fit: RelaxationFitArgs,
}

/// How the relaxation test's envelopes are fitted and judged (`analyze relaxation`, `report
/// chapter6`).
#[derive(Debug, clap::Args)]
pub struct RelaxationFitArgs {
    /// Start of the fitted envelope, in e-folds of decay below its largest peak (the normal
    /// mode excited by the thesis's loading decays three times faster; it must have died).
    #[arg(long, default_value_t = 4.0)]
    pub from: f64,
    /// End of the fitted envelope, in e-folds (at most the runs' scene.decay).
    #[arg(long, default_value_t = 8.0)]
    pub to: f64,
    /// Relative deviation from the converged t_R that still counts as converged.
    #[arg(long, default_value_t = 0.01)]
    pub tolerance: f64,
}

/// Which relaxation runs the analysis reads, and how it prints.
#[derive(Debug, clap::Args)]
pub struct RelaxationSelectArgs {
    /// Database.
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// SQL condition over the columns of the `relaxation_runs` view (run_id, job_id, job, shape,
    /// sides, loading, rotation, tangential, integrator, kn, mu, dt_over_tc, dt, status), e.g.
    /// "tangential = 'cundall' AND rotation = 0" (evaluated read-only).
    #[arg(long = "where", value_name = "SQL")]
    pub r#where: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = QueryFormat::Table)]
    pub format: QueryFormat,
    /// Also draw the analysis's chart, t_R/t_c against Δt/t_c, to this PNG or SVG file.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Integrator names of job files, for `polydem accuracy`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IntegratorName {
    /// Gear 5th-order predictor–corrector (Eqs. 2.10–2.12).
    #[value(name = "gear5")]
    Gear5,
    /// Velocity Verlet.
    #[value(name = "velocity_verlet")]
    VelocityVerlet,
}

/// `polydem accuracy`
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("horizon").args(["steps", "strain", "time", "horizon_tc"])))]
pub struct AccuracyArgs {
    /// Job file (TOML), of any experiment kind.
    pub job: PathBuf,
    /// Database the report is recorded in (the runs themselves write nothing).
    #[arg(long, env = "POLYDEM_DB", default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// Which run of the sweep, 1-based in expansion order (default: the first).
    #[arg(long, value_name = "K")]
    pub run: Option<usize>,
    /// Pick the first run of the sweep with this swept value, e.g. `lambda=2.3` or
    /// `material.mu=5`; may be repeated.
    #[arg(long, value_name = "KEY=VALUE")]
    pub select: Vec<String>,
    /// Horizon in steps at the job's own Δt.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Horizon in the experiment's strain.
    #[arg(long, allow_negative_numbers = true)]
    pub strain: Option<f64>,
    /// Horizon in simulated seconds.
    #[arg(long, allow_negative_numbers = true)]
    pub time: Option<f64>,
    /// Horizon in contact times t_c (the default, 200).
    #[arg(long, allow_negative_numbers = true)]
    pub horizon_tc: Option<f64>,
    /// The ladder of Δt/t_c, comma-separated; the smallest is the reference (default
    /// 0.2,0.1,0.05,0.02,0.01,0.005,0.002).
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        value_name = "F,…"
    )]
    pub dt_over_tc: Vec<f64>,
    /// A reference Δt/t_c below the ladder, added to it.
    #[arg(long, allow_negative_numbers = true, value_name = "F")]
    pub reference: Option<f64>,
    /// Integrators to run (default both); may be repeated.
    #[arg(long = "integrator", value_enum, value_name = "NAME")]
    pub integrators: Vec<IntegratorName>,
    /// Tangential models to run (default both); may be repeated.
    #[arg(long = "model", value_enum, value_name = "NAME")]
    pub models: Vec<Tangential>,
    /// Observables to compare (default: per kind): a `samples` column the experiment fills
    /// (its run average), `trajectory`, or `events`; may be repeated.
    #[arg(long = "observable", value_name = "NAME")]
    pub observables: Vec<String>,
    /// Largest acceptable error of every observable.
    #[arg(long, default_value_t = 1e-2, allow_negative_numbers = true)]
    pub tol: f64,
    /// Relative errors divide by at least this fraction of the reference's largest |x(t)|.
    #[arg(long, default_value_t = 1e-2, allow_negative_numbers = true)]
    pub floor: f64,
    /// Samples over the horizon, at the same instants for every Δt.
    #[arg(long, default_value_t = 50)]
    pub samples: u64,
    /// Time of the trajectory comparison in contact times (capped at the horizon).
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    pub trajectory_tc: f64,
    /// After every sample (outside the clock), check Δt as a run's health check does: copies
    /// stepped this many steps at Δt and at Δt/2 from the state; the table shows the ratio of
    /// their kinetic energies farthest from 1 (`numerics.max_step_error` in docs/jobs.md).
    #[arg(long, value_name = "STEPS")]
    pub step_check: Option<u64>,
    /// Also write the rows to this CSV file.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
}
