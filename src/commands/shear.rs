//! `polydem shear`: the Chapter 5 slow-shear cell run from the command line.

use crate::cli::{Axis, IntegratorArg, ShearArgs, Tangential};
use anyhow::Context;
use polydem_engine::contact::TangentialModel;
use polydem_engine::integrate::Integrator;
use polydem_engine::measure::{contact_summary, kinetic_energy};
use polydem_engine::scene::{slow_shear, timestep_info, SlowShearConfig};
use polydem_engine::snapshot::state_hash;
use polydem_engine::tessellation::StretchAxis;
use polydem_engine::World;

/// Convert CLI choices to engine settings.
pub fn config(args: &ShearArgs) -> SlowShearConfig {
    let mut cfg = SlowShearConfig {
        nx: args.size,
        ny: args.size,
        lambda: args.lambda,
        axis: match args.axis {
            Axis::H => StretchAxis::H,
            Axis::V => StretchAxis::V,
        },
        seed: args.seed,
        tangential: match args.tangential {
            Tangential::Cundall => TangentialModel::Cundall,
            Tangential::Geometric => TangentialModel::Geometric,
        },
        integrator: match args.integrator {
            IntegratorArg::Gear => Integrator::Gear5,
            IntegratorArg::Verlet => Integrator::VelocityVerlet,
        },
        ..SlowShearConfig::default()
    };
    cfg.material.mu = args.mu;
    cfg
}

fn print_sample(w: &World, height: f64) {
    let e = kinetic_energy(w);
    let c = contact_summary(w);
    let top = w.blocks().last().map(|b| b.force()).unwrap_or_default();
    let gamma = w
        .blocks()
        .iter()
        .map(|b| b.displacement(w.time()))
        .fold(0.0, |a: f64, d| a.max(d))
        * 2.0
        / height;
    println!(
        "{}\t{:.6e}\t{:.6e}\t{:.6e}\t{:.6e}\t{}\t{:.4}\t{:.6e}\t{:.6e}",
        w.step_count(),
        w.time(),
        gamma,
        e.total(),
        c.stored_energy,
        c.contacts,
        c.sliding_fraction(),
        top.x,
        top.y
    );
}

/// Build, run and report.
pub fn run(args: &ShearArgs) -> anyhow::Result<()> {
    let cfg = config(args);
    let mut w = slow_shear(&cfg).context("building the slow-shear scene")?;
    let height = cfg.ell * cfg.ny as f64
        / match cfg.axis {
            StretchAxis::H => cfg.lambda.sqrt(),
            StretchAxis::V => 1.0 / cfg.lambda.sqrt(),
        };
    eprintln!(
        "slow shear {0}x{0}, λ = {1}: {2}",
        args.size,
        args.lambda,
        timestep_info(&w)
    );
    println!("step\ttime_s\tgamma\tEk_J\tstored_J\tcontacts\tn_s\tFs_top_N\tFn_top_N");
    let every = if args.every == 0 {
        args.steps.max(1)
    } else {
        args.every
    };
    let mut done = 0;
    while done < args.steps {
        let n = every.min(args.steps - done);
        w.run(n);
        done += n;
        print_sample(&w, height);
    }
    eprintln!("state hash {:016x}", state_hash(&w)?);
    Ok(())
}
