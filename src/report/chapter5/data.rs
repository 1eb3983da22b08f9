//! What the Chapter 5 report reads of a run: its parameters, its recorded signal (the `samples`
//! rows at the detector's readings), its online catalogue and its kept states (for the velocity
//! profile of E_k⁰).

use crate::analysis::catalogue::SignalPoint;
use crate::analysis::stationary_level::ParticleState;
use crate::checkpoint;
use crate::observer::avalanches::{ContactState, Reading};
use crate::store::{ShearSample, Store};
use anyhow::Context;
use serde_json::Value;
use std::path::Path;

/// The thesis's shear rate γ̇ of Chapter 5 (1/s, Sec. 5.2).
pub const THESIS_SHEAR_RATE: f64 = 1.25e-5;

/// The thesis's normal restitution of Chapter 5 (Sec. 5.2).
pub const THESIS_EPS_N: f64 = 0.9875;

/// The thesis's cell of Chapter 5 in particles per side (16 × 16, Sec. 5.2; Fig. 5.6 shows a
/// 32 × 32 one).
pub const THESIS_CELL: (usize, usize) = (16, 16);

/// One event of the online catalogue.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnlineEvent {
    /// Start time (s).
    pub time: f64,
    /// Start strain.
    pub strain: f64,
    /// E_r (J).
    pub energy: f64,
    /// The level it rose above (J).
    pub threshold: f64,
}

/// A run as the report reads it.
#[derive(Debug, Clone)]
pub struct RunData {
    /// `runs.id`.
    pub id: i64,
    /// λ.
    pub lambda: f64,
    /// Stretch axis, "H" or "V".
    pub axis: String,
    /// μ.
    pub mu: f64,
    /// Lattice seed.
    pub seed: u64,
    /// Rows of the tiling, the two driven ones included.
    pub ny: usize,
    /// Particles per row.
    pub nx: usize,
    /// γ̇ (1/s).
    pub shear_rate: f64,
    /// Δt (s).
    pub dt: f64,
    /// The tangential spring model.
    pub tangential: String,
    /// Normal restitution ε_n, when the job gives it.
    pub eps_n: Option<f64>,
    /// Background damping ν_b (1/s).
    pub background_damping: f64,
    /// `runs.status`.
    pub status: String,
    /// Wall time of the run so far (s), from its first start to its latest update.
    pub wall_seconds: Option<f64>,
    /// The detector's transient γ (events are counted after it).
    pub discard_strain: f64,
    /// The median rule's calibration strain after the transient.
    pub calibrate_strain: f64,
    /// Periodic width L (m), τ = F_s/L.
    pub length: f64,
    /// Every sample at or after the transient, as detector readings.
    pub signal: Vec<SignalPoint>,
    /// Seconds between consecutive readings of `signal`.
    pub interval: f64,
    /// The online catalogue.
    pub online: Vec<OnlineEvent>,
    /// The free particles of the kept states at or after the transient.
    pub states: Vec<ParticleState>,
    /// Height range of the free particles (m) in the first kept state.
    pub height_range: (f64, f64),
    /// The strain reached.
    pub strain_reached: f64,
}

impl RunData {
    /// "λ = 2.3 H, μ = 0.5, seed 1", with the shear rate as a multiple of the thesis's, the
    /// spring and the damping where they are not the thesis's.
    pub fn label(&self) -> String {
        self.label_with(Some(self.seed))
    }

    /// [`Self::label`] without the lattice seed: the sample's parameters, shared by the runs
    /// that differ only in their seed.
    pub fn sample_label(&self) -> String {
        self.label_with(None)
    }

    fn label_with(&self, seed: Option<u64>) -> String {
        let mut label = format!("{}, μ = {}", self.shape(), self.mu);
        if let Some(seed) = seed {
            label += &format!(", seed {seed}");
        }
        if (self.nx, self.ny) != THESIS_CELL {
            label += &format!(", {} × {}", self.nx, self.ny);
        }
        let times = self.shear_rate / THESIS_SHEAR_RATE;
        if (times - 1.0).abs() > 1e-9 {
            label += &format!(", {}× γ̇", (times * 100.0).round() / 100.0);
        }
        if self.tangential != "cundall" {
            label += &format!(", {}", self.tangential);
        }
        if let Some(e) = self.eps_n.filter(|e| (e - THESIS_EPS_N).abs() > 1e-12) {
            label += &format!(", ε_n = {e}");
        }
        if self.background_damping > 0.0 {
            label += &format!(", ν_b = {} 1/s", self.background_damping);
        }
        label
    }

    /// "λ = 2.3 H" or "λ = 1".
    pub fn shape(&self) -> String {
        if self.lambda == 1.0 {
            "λ = 1".to_string()
        } else {
            format!("λ = {} {}", self.lambda, self.axis)
        }
    }
}

/// The slow-shear runs with an avalanche detector, oldest first, of job `job` (any job for
/// `None`), restricted to `only` when given.
pub async fn run_ids(store: &Store, job: Option<&str>, only: &[i64]) -> anyhow::Result<Vec<i64>> {
    Ok(store
        .avalanche_runs(job)
        .await?
        .into_iter()
        .filter(|id| only.is_empty() || only.contains(id))
        .collect())
}

/// Read run `id` of the database at `db`.
pub async fn load(store: &Store, db: &Path, id: i64) -> anyhow::Result<RunData> {
    let run = store.run(id).await?;
    let spec = run.spec()?;
    let params: Value = serde_json::from_str(&run.params_json)?;
    let scene = &params["scene"];
    let avalanches = spec
        .avalanches
        .clone()
        .with_context(|| format!("run {id} has no [avalanches]"))?;
    let experiment = spec.scene.experiment();
    let length = experiment
        .boundary_length()
        .with_context(|| format!("run {id}: its experiment has no driving boundary"))?;
    let discard = avalanches.discard_strain;
    let wall_seconds = store.wall_seconds(id).await?;
    let samples = store.shear_signal(id).await?;
    let strain_reached = samples.last().map_or(0.0, |r| r.strain);
    let signal = signal(&samples, discard, length);
    let mut gaps: Vec<f64> = signal
        .windows(2)
        .map(|w| w[1].reading.time - w[0].reading.time)
        .collect();
    gaps.sort_by(f64::total_cmp);
    let interval = gaps.get(gaps.len() / 2).copied().unwrap_or(0.0);
    let online = store
        .avalanches(id)
        .await?
        .iter()
        .map(|a| OnlineEvent {
            time: a.start_time,
            strain: a.start_strain,
            energy: a.released_energy,
            threshold: a.threshold,
        })
        .collect();

    let (states, height_range) = kept_states(store, db, id, &samples, discard).await?;
    Ok(RunData {
        id,
        lambda: scene["lambda"].as_f64().unwrap_or(1.0),
        axis: scene["axis"].as_str().unwrap_or("H").to_string(),
        mu: params["material"]["mu"].as_f64().unwrap_or(f64::NAN),
        seed: scene["seed"].as_u64().unwrap_or(1),
        ny: scene["ny"].as_u64().unwrap_or(3) as usize,
        nx: scene["nx"].as_u64().unwrap_or(3) as usize,
        shear_rate: scene["shear_rate"].as_f64().unwrap_or(f64::NAN),
        dt: run.dt.unwrap_or(f64::NAN),
        tangential: params["numerics"]["tangential"]
            .as_str()
            .unwrap_or("cundall")
            .to_string(),
        eps_n: params["material"]["eps_n"].as_f64(),
        background_damping: params["material"]["background_damping"]
            .as_f64()
            .unwrap_or(0.0),
        status: run.status.to_string(),
        wall_seconds,
        discard_strain: discard,
        calibrate_strain: avalanches.calibrate_strain,
        length,
        signal,
        interval,
        online,
        states,
        height_range,
        strain_reached,
    })
}

/// The detector's readings of the samples from the strain `discard` on: F_s/F_n and the
/// shear stress F_s/L of the driving boundary of length `length`.
fn signal(samples: &[ShearSample], discard: f64, length: f64) -> Vec<SignalPoint> {
    samples
        .iter()
        .filter(|r| r.strain >= discard)
        .map(|r| {
            let (fs, fn_) = (r.shear_force, r.normal_force);
            SignalPoint {
                reading: Reading {
                    step: r.step,
                    time: r.time,
                    strain: r.strain,
                    kinetic_energy: r.kinetic_energy,
                    force_ratio: if fn_ != 0.0 { fs / fn_ } else { 0.0 },
                    shear_stress: fs / length,
                },
                contacts: ContactState {
                    stored_energy: r.stored_energy,
                    sliding: r.sliding_fraction,
                },
            }
        })
        .collect()
}

/// The free particles of every kept state from the strain `discard` on, and the height range
/// of the first of them (the stripes of the velocity profile).
async fn kept_states(
    store: &Store,
    db: &Path,
    id: i64,
    samples: &[ShearSample],
    discard: f64,
) -> anyhow::Result<(Vec<ParticleState>, (f64, f64))> {
    let dir = checkpoint::run_dir(db, id);
    let mut kept: Vec<_> = store
        .checkpoints(id)
        .await?
        .into_iter()
        .filter(|c| c.kept)
        .collect();
    kept.sort_by_key(|c| c.step);
    let strain_at = |step: u64| {
        let k = samples.partition_point(|r| r.step <= step);
        k.checked_sub(1).map_or(0.0, |k| samples[k].strain)
    };
    let mut states = Vec::new();
    let mut height_range = (0.0, 0.0);
    for c in kept.iter().filter(|c| strain_at(c.step) >= discard) {
        let w = checkpoint::read_recorded(&dir.join(&c.path), &c.checksum)
            .with_context(|| format!("run {id}: reading the kept state at step {}", c.step))?
            .world;
        let b = w.bodies();
        let free: Vec<usize> = (0..b.len()).filter(|&k| !b.is_driven(k)).collect();
        let state = ParticleState {
            time: w.time(),
            x: free.iter().map(|&k| b.position(k).x).collect(),
            y: free.iter().map(|&k| b.position(k).y).collect(),
            mass: free.iter().map(|&k| b.mass(k)).collect(),
        };
        if states.is_empty() {
            let lo = state.y.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = state.y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let pad = 1e-9 * (hi - lo).abs().max(1e-12);
            height_range = (lo - pad, hi + pad);
        }
        states.push(state);
    }
    Ok((states, height_range))
}
