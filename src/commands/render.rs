//! `polydem render`: a run's state drawn as PNG or SVG, from the states the catalogue keeps (the
//! newest checkpoints, and every frame the job asked for with `run.frames_every`), or from a
//! checkpoint file given by path.
//!
//! `--step` picks a kept state by step, `--strain` the kept state whose strain (from the run's
//! samples) is nearest, neither the newest; `--all` draws every kept state, oldest first, as
//! numbered files in a folder, the frames of an animation, and `--animate FILE` the same frames
//! as one animated PNG. The fields `rotation` and `layer`
//! are measured from the run's oldest kept state (step 0 when the job keeps frames).

use crate::checkpoint;
use crate::cli::{ImageFormat, RenderArgs};
use crate::quantity::Quantity;
use crate::render::{self, Options, Picture};
use crate::store::{CheckpointRow, Store};
use anyhow::{bail, Context};
use polydem_engine::World;
use std::path::{Path, PathBuf};

/// Draw as the arguments say.
pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    let opt = args.options();
    if let Some(file) = &args.checkpoint {
        let world = checkpoint::read(file)
            .with_context(|| format!("reading {}", file.display()))?
            .world;
        let out = args
            .out
            .clone()
            .unwrap_or_else(|| file.with_extension(extension(args.format_for(&PathBuf::new()))));
        write_image(&world, None, &opt, &out, args.format_for(&out))?;
        println!("{}", out.display());
        return Ok(());
    }
    let Some(run_id) = args.run else {
        bail!("say which run to draw: polydem render RUN (polydem status lists them), or --checkpoint FILE");
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let (rows, strains) = runtime.block_on(async {
        let store = super::status::open(&args.db).await?;
        let result = kept_states(&store, run_id, args.strain.is_some()).await;
        store.close().await;
        result
    })?;
    let dir = checkpoint::run_dir(&args.db, run_id);
    if rows.is_empty() {
        bail!(
            "run {run_id} has no kept state yet: it has not written a checkpoint (polydem status shows its progress)"
        );
    }
    let load = |row: &CheckpointRow| -> anyhow::Result<World> {
        let path = dir.join(&row.path);
        Ok(checkpoint::read_recorded(&path, &row.checksum)
            .with_context(|| format!("run {run_id}: reading the state at step {}", row.step))?
            .world)
    };
    let reference = load(&rows[0])?;
    if let Some(file) = &args.animate {
        animate(&rows, &load, &reference, args, file).with_context(|| format!("run {run_id}"))?;
        println!(
            "{} ({} frames at {} per second)",
            file.display(),
            rows.len(),
            args.fps
        );
        if !args.all {
            return Ok(());
        }
    }
    if args.all {
        let folder = args
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("run-{run_id}-frames")));
        write_frames(&rows, &load, &reference, args, &folder)?;
        println!("{} frames in {}", rows.len(), folder.display());
        return Ok(());
    }
    let row =
        pick(&rows, &strains, args.step, args.strain).with_context(|| format!("run {run_id}"))?;
    let w = load(row)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("run-{run_id}-step-{}.png", row.step)));
    write_image(&w, Some(&reference), &opt, &out, args.format_for(&out))?;
    println!("{}", out.display());
    Ok(())
}

/// The newest kept state of run `run_id` of the database `db` as SVG, `width` pixels wide: its
/// force chains over the grains coloured by their rotation since the oldest kept state (the
/// dashboard's packing picture); `None` before the run's first checkpoint.
pub(crate) async fn newest_picture(
    store: &Store,
    db: &Path,
    run_id: i64,
    width: u32,
) -> anyhow::Result<Option<String>> {
    let (rows, _) = kept_states(store, run_id, false).await?;
    let (Some(oldest), Some(newest)) = (rows.first(), rows.last()) else {
        return Ok(None);
    };
    let dir = checkpoint::run_dir(db, run_id);
    let load = |row: &CheckpointRow| -> anyhow::Result<World> {
        Ok(
            checkpoint::read_recorded(&dir.join(&row.path), &row.checksum)
                .with_context(|| format!("run {run_id}: reading the state at step {}", row.step))?
                .world,
        )
    };
    let (reference, world) = (load(oldest)?, load(newest)?);
    let opt = Options {
        forces: true,
        width,
        ..Options::default()
    };
    let pic = Picture::new(&world, Some(&reference), &opt)?;
    Ok(Some(render::to_svg(&pic, width)))
}

/// A kept state read from its checkpoint file.
type Load<'a> = dyn Fn(&CheckpointRow) -> anyhow::Result<World> + 'a;

/// Every kept state as one frame of an APNG at `file`, on one view and colour scale, written
/// under a temporary name and then moved into place.
fn animate(
    rows: &[CheckpointRow],
    load: &Load,
    reference: &World,
    args: &RenderArgs,
    file: &Path,
) -> anyhow::Result<()> {
    let opt = args.options();
    let mut pictures = Vec::with_capacity(rows.len());
    for row in rows {
        let w = load(row)?;
        pictures.push(
            Picture::new(&w, Some(reference), &opt)
                .with_context(|| format!("drawing the state at step {}", row.step))?,
        );
    }
    render::animation::share_frame(&mut pictures);
    let tmp = file.with_extension("partial");
    let out = std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    render::animation::write_apng(std::io::BufWriter::new(out), &pictures, opt.width, args.fps)
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, file).with_context(|| format!("writing {}", file.display()))
}

/// Every kept state as one image file `frame-STEP.EXT` in `folder`.
fn write_frames(
    rows: &[CheckpointRow],
    load: &Load,
    reference: &World,
    args: &RenderArgs,
    folder: &Path,
) -> anyhow::Result<()> {
    let opt = args.options();
    std::fs::create_dir_all(folder)
        .with_context(|| format!("creating the folder {}", folder.display()))?;
    let format = args.format.unwrap_or(ImageFormat::Png);
    for row in rows {
        let w = load(row)?;
        let out = folder.join(format!("frame-{:012}.{}", row.step, extension(format)));
        write_image(&w, Some(reference), &opt, &out, format)?;
    }
    Ok(())
}

/// The run's kept states, oldest first, and (when asked) the strain at each.
async fn kept_states(
    store: &Store,
    run_id: i64,
    with_strain: bool,
) -> anyhow::Result<(Vec<CheckpointRow>, Vec<Option<f64>>)> {
    store.run(run_id).await?;
    let mut rows = store.checkpoints(run_id).await?;
    rows.reverse();
    let strains = if with_strain {
        let samples = store.samples(run_id).await?;
        rows.iter()
            .map(|r| {
                let k = samples.partition_point(|s| s.step <= r.step);
                k.checked_sub(1)
                    .and_then(|k| samples[k].get(Quantity::Strain))
            })
            .collect()
    } else {
        vec![None; rows.len()]
    };
    Ok((rows, strains))
}

/// The kept state asked for: by step, by nearest strain, else the newest.
fn pick<'a>(
    rows: &'a [CheckpointRow],
    strains: &[Option<f64>],
    step: Option<u64>,
    strain: Option<f64>,
) -> anyhow::Result<&'a CheckpointRow> {
    let steps = || {
        rows.iter()
            .map(|r| r.step.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Some(s) = step {
        return rows.iter().find(|r| r.step == s).with_context(|| {
            format!(
                "no kept state at step {s}; the kept steps are {} (set run.frames_every in the job to keep more)",
                steps()
            )
        });
    }
    if let Some(g) = strain {
        return rows
            .iter()
            .zip(strains)
            .filter_map(|(r, s)| s.map(|s| (r, (s - g).abs())))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(r, _)| r)
            .with_context(|| {
                "the run records no strain (only shear cells and biaxial tests do); pick a state with --step"
            });
    }
    rows.last().context("no kept state")
}

/// Draw `w` to `out` in `format`, replacing the file only once the image is complete.
pub fn write_image(
    w: &World,
    reference: Option<&World>,
    opt: &Options,
    out: &Path,
    format: ImageFormat,
) -> anyhow::Result<()> {
    let pic = Picture::new(w, reference, opt)?;
    let text = render::to_svg(&pic, opt.width);
    let bytes = match format {
        ImageFormat::Svg => text.into_bytes(),
        ImageFormat::Png => render::svg_to_png(&text)?,
    };
    let tmp = out.with_extension("partial");
    std::fs::write(&tmp, &bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, out).with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}

fn extension(format: ImageFormat) -> &'static str {
    match format {
        ImageFormat::Png => "png",
        ImageFormat::Svg => "svg",
    }
}
