//! `polydem shear`: the Chapter 5 slow-shear cell run from the command line, without a
//! database: the `slow_shear` experiment with the thesis's parameters, its samples printed as
//! tab-separated columns.

use crate::cli::{Axis, IntegratorArg, ShearArgs, Tangential};
use crate::experiment::slow_shear::SlowShear;
use crate::experiment::{Common, Experiment};
use crate::quantity::Sample;
use crate::run_state::RunState;
use polydem_engine::contact::TangentialModel;
use polydem_engine::integrate::Integrator;
use polydem_engine::scene::{timestep_info, SlowShearConfig};
use polydem_engine::snapshot::state_hash;
use polydem_engine::tessellation::StretchAxis;

/// The experiment and its common settings from the command line; everything not given is the
/// thesis's (Sec. 5.2, 6.2; see [`SlowShearConfig::default`]).
pub fn config(args: &ShearArgs) -> (SlowShear, Common) {
    let d = SlowShearConfig::default();
    let experiment = SlowShear {
        nx: args.size,
        ny: args.size,
        cell: d.ell,
        disorder: d.disorder,
        lambda: args.lambda,
        axis: match args.axis {
            Axis::H => StretchAxis::H,
            Axis::V => StretchAxis::V,
        },
        random_rotation: d.random_rotation,
        seed: args.seed,
        rotation: d.rotation,
        shear_rate: d.shear_rate,
    };
    let mut material = d.material;
    material.mu = args.mu;
    let common = Common {
        material,
        dt: d.dt,
        integrator: match args.integrator {
            IntegratorArg::Gear => Integrator::Gear5,
            IntegratorArg::Verlet => Integrator::VelocityVerlet,
        },
        tangential: match args.tangential {
            Tangential::Cundall => TangentialModel::Cundall,
            Tangential::Geometric => TangentialModel::Geometric,
        },
        normal: Default::default(),
        health: Default::default(),
    };
    (experiment, common)
}

fn print_row(columns: &[crate::quantity::Quantity], s: &Sample) {
    let values: Vec<String> = columns
        .iter()
        .map(|q| match s.get(*q) {
            None => String::new(),
            Some(v) if q.is_integer() => format!("{v}"),
            Some(v) => format!("{v:.6e}"),
        })
        .collect();
    println!("{}\t{}", s.step, values.join("\t"));
}

/// Build, run and report.
pub fn run(args: &ShearArgs) -> anyhow::Result<()> {
    let (experiment, common) = config(args);
    experiment.check()?;
    let mut state = RunState::start(&experiment, &common, &Default::default(), Vec::new())
        .map_err(|e| anyhow::anyhow!("building the slow-shear scene: {e}"))?;
    eprintln!(
        "slow shear {0}x{0}, λ = {1}: {2}",
        args.size,
        args.lambda,
        timestep_info(&state.world)
    );
    let columns = experiment.columns();
    let names: Vec<&str> = columns.iter().map(|q| q.column()).collect();
    println!("step\t{}", names.join("\t"));
    let every = if args.every == 0 {
        args.steps.max(1)
    } else {
        args.every
    };
    for _ in 0..args.steps {
        state.step();
        if state.world.step_count() % every == 0 || state.world.step_count() == args.steps {
            print_row(columns, &state.sample());
        }
    }
    eprintln!("state hash {:016x}", state_hash(&state.world)?);
    Ok(())
}
