//! `polydem export vtk RUN [--out DIR]`: every kept state of a run (its frames and newest
//! checkpoints) as ParaView files, with `.pvd` collections indexed by simulated time.

use crate::checkpoint;
use crate::cli::VtkArgs;
use crate::vtk;
use anyhow::{bail, Context};
use std::path::PathBuf;

/// Export as the arguments say.
pub fn run(args: &VtkArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let mut rows = runtime.block_on(async {
        let store = super::status::open(&args.db).await?;
        let result = async {
            store.run(args.run).await?;
            Ok::<_, anyhow::Error>(store.checkpoints(args.run).await?)
        }
        .await;
        store.close().await;
        result
    })?;
    rows.reverse();
    if rows.is_empty() {
        bail!(
            "run {} has no kept state yet: it has not written a checkpoint (polydem status shows its progress)",
            args.run
        );
    }
    let dir = checkpoint::run_dir(&args.db, args.run);
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("run-{}-vtk", args.run)));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut reference = None;
    let (mut particles, mut contacts) = (Vec::new(), Vec::new());
    for row in &rows {
        let world = checkpoint::read_recorded(&dir.join(&row.path), &row.checksum)
            .with_context(|| format!("run {}: reading the state at step {}", args.run, row.step))?
            .world;
        let p = format!("particles-{:012}.vtp", row.step);
        let c = format!("contacts-{:012}.vtp", row.step);
        vtk::write_particles(&world, reference.as_ref(), &out.join(&p))?;
        vtk::write_contacts(&world, &out.join(&c))?;
        particles.push((world.time(), p));
        contacts.push((world.time(), c));
        if reference.is_none() {
            reference = Some(world);
        }
    }
    vtk::write_collection(&out.join("particles.pvd"), &particles)?;
    vtk::write_collection(&out.join("contacts.pvd"), &contacts)?;
    println!(
        "{} states of run {} in {} (open particles.pvd and contacts.pvd in ParaView)",
        rows.len(),
        args.run,
        out.display()
    );
    Ok(())
}
