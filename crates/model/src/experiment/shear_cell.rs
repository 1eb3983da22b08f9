//! `kind = "shear_cell"`: the constant-pressure shear cell of thesis Sec. 4.3. A sample prepared
//! between four walls (`[scene.prepare]`, Sec. 2.4.2; the thesis's 50 × 30 grains) becomes a
//! cell periodic in x with the width of the box: the side walls are removed, and the particles
//! within one row height (`layer_rows`) of the bottom and top walls, and those touching them,
//! become rigid driven layers moving at
//! ∓γ̇h₀/2, the bottom one fixed vertically, the top one free under the normal force p₀L (its
//! mass is that of its members unless `top_mass` says otherwise). The contact springs start
//! afresh in the new cell and the particles at rest. The shear strain is γ = D_x/h₀ with D_x the
//! relative displacement of the layers and h₀ the prepared sample's height; the void ratio is
//! e = V_T/V_S − 1 with V_T = L (h₀ + Y), Y the top layer's rise (Sec. 4.3.1). The stress
//! invariants (p′, q, sin φ) are the contact stress tensor's.

use super::packing::{self, measure, Snapshots};
use super::prepare::PrepareConfig;
use super::{BuildContext, BuildError, Common, Experiment, KeyError, Protocol};
use crate::quantity::{Quantity, Sample};
use crate::state_encoding::{decode_part, encode_part, StateError};
use crate::table::Tables;
use polydem_engine::boundary::{BlockVertical, Periodic};
use polydem_engine::scene::{
    ParticleShape, ParticleSpec, SceneBuilder, TimeStep, BOX_BOTTOM, BOX_LEFT, BOX_RIGHT, BOX_TOP,
};
use polydem_engine::shape::ConvexPolygon;
use polydem_engine::tessellation::StretchAxis;
use polydem_engine::{SceneError, World};
use serde::{Deserialize, Serialize};

/// `[scene]` of a shear cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShearCell {
    /// The sample preparation the cell is made from.
    pub prepare: PrepareConfig,
    /// Shear rate γ̇ (1/s); the thesis uses 0.35 and 1.4.
    pub shear_rate: f64,
    /// Normal stress on the top layer (N/m); default: the preparation's p₀.
    pub pressure: Option<f64>,
    /// Mass of the top layer in its vertical equation of motion (kg); default: its members'.
    pub top_mass: Option<f64>,
    /// Thickness of each driven layer in lattice rows: the grains whose centroid lies within
    /// this many row heights of the bottom or top wall. Default 1, and 1.5 for turned grains,
    /// whose single row leaves gaps a gouge grain can slip through.
    pub layer_rows: Option<f64>,
    /// Shear strains γ at which to record profiles and distributions.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub snapshots: Vec<f64>,
    /// Layers of the profiles (default: ny).
    pub layers: Option<u32>,
}

impl ShearCell {
    fn pressure(&self) -> f64 {
        self.pressure.unwrap_or(self.prepare.pressure)
    }

    /// Thickness of a driven layer: `layer_rows` lattice rows after the stretch.
    fn layer_thickness(&self) -> f64 {
        let p = &self.prepare;
        let row = if p.random_rotation {
            p.cell
        } else {
            match p.axis {
                StretchAxis::H => p.cell / p.lambda.sqrt(),
                StretchAxis::V => p.cell * p.lambda.sqrt(),
            }
        };
        let rows = self
            .layer_rows
            .unwrap_or(if p.random_rotation { 1.5 } else { 1.0 });
        rows * row
    }
}

impl Experiment for ShearCell {
    fn check(&self) -> Result<(), KeyError> {
        self.prepare.check_keys().map_err(|e| KeyError {
            key: super::prepare::nested_key(e.key),
            message: e.message,
        })?;
        if self.prepare.nx < 3 || self.prepare.ny < 4 {
            return Err(KeyError {
                key: "prepare.ny",
                message: format!(
                    "{} × {} is too small for a shear cell; allowed: nx >= 3, ny >= 4 (two driven layers and a sample)",
                    self.prepare.nx, self.prepare.ny
                ),
            });
        }
        if !(self.shear_rate.is_finite() && (0.0..=1.0e6).contains(&self.shear_rate)) {
            return Err(KeyError::range(
                "shear_rate",
                self.shear_rate,
                "0 <= shear_rate <= 1e6 1/s",
            ));
        }
        if let Some(r) = self
            .layer_rows
            .filter(|r| !(r.is_finite() && (0.5..=3.0).contains(r)))
        {
            return Err(KeyError::range("layer_rows", r, "0.5 <= layer_rows <= 3"));
        }
        for (key, v) in [("pressure", self.pressure), ("top_mass", self.top_mass)] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(KeyError::range(key, v, "> 0"));
            }
        }
        if let Some(s) = self.snapshots.iter().find(|s| !s.is_finite()) {
            return Err(KeyError::range("snapshots", *s, "finite strains"));
        }
        Ok(())
    }

    fn particles(&self) -> usize {
        self.prepare.particles()
    }

    fn mean_particle_area(&self) -> f64 {
        self.prepare.mean_particle_area()
    }

    fn strain_rate(&self) -> Option<f64> {
        Some(self.shear_rate)
    }

    fn width_ratio(&self, common: &Common) -> Result<f64, BuildError> {
        self.prepare.width_ratio(common)
    }

    fn builds_quickly(&self) -> bool {
        false
    }

    fn build(&self, common: &Common, ctx: &BuildContext) -> Result<World, BuildError> {
        let prepared = self.prepare.prepared(common, ctx)?;
        let mut w = self.cell_from(&prepared, common)?;
        w.refresh_neighbors();
        Ok(w)
    }

    fn protocol(&self) -> Box<dyn Protocol> {
        let mut snapshots = self.snapshots.clone();
        snapshots.sort_by(f64::total_cmp);
        Box::new(ShearCellProtocol {
            shear_rate: self.shear_rate,
            snapshots,
            layers: self.layers.unwrap_or(self.prepare.ny as u32),
            state: CellState::default(),
            tables: Tables::default(),
        })
    }

    fn columns(&self) -> &'static [Quantity] {
        COLUMNS
    }

    fn accuracy_observables(&self) -> &'static [Quantity] {
        &[
            Quantity::ShearForce,
            Quantity::MeanStress,
            Quantity::DeviatoricStress,
            Quantity::VoidRatio,
            Quantity::Coordination,
            Quantity::KineticEnergy,
        ]
    }

    fn boundary_length(&self) -> Option<f64> {
        None
    }

    fn progress(&self, step: u64, dt: f64) -> String {
        format!("γ = {:.3e}", self.shear_rate * dt * step as f64)
    }
}

impl ShearCell {
    /// The periodic cell made from a prepared box (see the module documentation).
    fn cell_from(&self, w: &World, common: &Common) -> Result<World, SceneError> {
        let walls = w.walls();
        let (y0, y1) = (walls[BOX_BOTTOM].offset(), -walls[BOX_TOP].offset());
        let (x0, x1) = (walls[BOX_LEFT].offset(), -walls[BOX_RIGHT].offset());
        let (width, h0) = (x1 - x0, y1 - y0);
        let mut sb = SceneBuilder::new(common.material, TimeStep::Seconds(w.dt()));
        sb.integrator = common.integrator;
        sb.tangential = common.tangential;
        sb.periodic = Periodic {
            lx: Some(width),
            ly: None,
        };
        let row = self.layer_thickness();
        let (mut bottom, mut top) = (Vec::new(), Vec::new());
        for k in 0..w.bodies().len() {
            let vertices = w.world_vertices(k);
            let (poly, c) = ConvexPolygon::from_world(&vertices)
                .map_err(|cause| SceneError::Shape { index: k, cause })?;
            sb.particles
                .push(ParticleSpec::new(ParticleShape::Polygon(poly), c));
            let (lo, hi) = vertices
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v.y), hi.max(v.y))
                });
            match driven_layer(c.y, lo, hi, y0, y1, row) {
                Some(Layer::Bottom) => bottom.push(k as u32),
                Some(Layer::Top) => top.push(k as u32),
                None => {}
            }
        }
        let b = w.bodies();
        let top_mass = self
            .top_mass
            .unwrap_or_else(|| top.iter().map(|&k| b.mass(k as usize)).sum());
        let v = 0.5 * self.shear_rate * h0;
        sb.blocks.push((bottom, -v, BlockVertical::Fixed));
        sb.blocks.push((
            top,
            v,
            BlockVertical::Load {
                force_y: -self.pressure() * width,
                mass: top_mass,
            },
        ));
        let mut cell = sb.build()?;
        cell.set_normal_model(common.normal);
        Ok(cell)
    }
}

/// Which wall's driven layer a grain joins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layer {
    Bottom,
    Top,
}

/// Fraction of a row height within which a grain's nearest vertex counts as touching a wall.
const TOUCH: f64 = 0.1;

/// The driven layer of a grain with centroid height `c` and vertical extent `lo … hi` in a box
/// between the walls `y0` and `y1`: the grains whose centroid lies within `row` of a wall, and
/// every grain touching a wall. The removed wall leaves nothing below a grain that touched it,
/// so a tilted flat grain whose centroid stands higher than a row would fall out of the cell
/// through the gap beside it; as a member of the layer it closes the gap instead.
fn driven_layer(c: f64, lo: f64, hi: f64, y0: f64, y1: f64, row: f64) -> Option<Layer> {
    let (to_bottom, to_top) = (c - y0, y1 - c);
    if to_bottom < row || (lo - y0 < TOUCH * row && to_bottom <= to_top) {
        Some(Layer::Bottom)
    } else if to_top < row || y1 - hi < TOUCH * row {
        Some(Layer::Top)
    } else {
        None
    }
}

const COLUMNS: &[Quantity] = crate::packing_columns!(Time, Phase, Strain, ShearForce, NormalForce);

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct CellState {
    /// Free particles' angles at step 0.
    reference: Vec<f64>,
    /// Whether the reference was taken.
    started: bool,
    snapshots: Snapshots,
}

/// The shear-cell protocol: the layers follow γ̇ from the step count; the protocol keeps the
/// rotation reference and the snapshots taken.
#[derive(Debug, Clone)]
pub struct ShearCellProtocol {
    shear_rate: f64,
    snapshots: Vec<f64>,
    layers: u32,
    state: CellState,
    tables: Tables,
}

impl ShearCellProtocol {
    /// h₀ = (v_top − v_bottom)/γ̇, the prepared height the layers' speeds were set from.
    fn height(&self, w: &World) -> Option<f64> {
        let (bottom, top) = (w.blocks().first()?, w.blocks().last()?);
        (self.shear_rate > 0.0).then(|| (top.velocity_x() - bottom.velocity_x()) / self.shear_rate)
    }

    fn gamma(&self, w: &World) -> f64 {
        let t = w.time();
        match (w.blocks().first(), w.blocks().last(), self.height(w)) {
            (Some(b), Some(top), Some(h)) if h > 0.0 => {
                (top.displacement(t) - b.displacement(t)) / h
            }
            _ => 0.0,
        }
    }

    /// V_T = L (h₀ + Y).
    fn volume(&self, w: &World) -> f64 {
        let width = w.periodic().lx.unwrap_or(0.0);
        let rise = w.blocks().last().map_or(0.0, |b| b.vertical_displacement());
        let h0 = self.height(w).unwrap_or_else(|| {
            let b = w.bodies();
            let (lo, hi) = (0..b.len()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, c), k| {
                (a.min(b.position(k).y), c.max(b.position(k).y))
            });
            hi - lo
        });
        width * (h0 + rise)
    }
}

impl Protocol for ShearCellProtocol {
    fn before_step(&mut self, w: &mut World) {
        if !self.state.started {
            self.state.reference = packing::free_angles(w);
            self.state.started = true;
        }
    }

    fn after_step(&mut self, w: &World) {
        let g = self.gamma(w);
        if self.state.snapshots.due(&self.snapshots, g) {
            packing::snapshot(
                w,
                &self.state.reference,
                Some(g),
                self.layers,
                &mut self.tables,
            );
        }
    }

    fn drain_tables(&mut self) -> Tables {
        std::mem::take(&mut self.tables)
    }

    fn strain(&self, w: &World) -> Option<f64> {
        Some(self.gamma(w))
    }

    fn boundary_forces(&self, w: &World) -> Option<(f64, f64)> {
        let f = w.blocks().last()?.force();
        Some((-f.x, f.y))
    }

    fn sample(&self, w: &World) -> Sample {
        let f = w.blocks().last().map(|b| b.force()).unwrap_or_default();
        let mut row = Sample::at(w.step_count());
        row.set(Quantity::Time, w.time())
            .set(Quantity::Phase, 3.0)
            .set(Quantity::Strain, self.gamma(w))
            .set(Quantity::ShearForce, -f.x)
            .set(Quantity::NormalForce, f.y);
        let stress = measure(w, self.volume(w), &self.state.reference, &mut row).total();
        let (s1, s2) = stress.principal();
        let s = stress.stress();
        row.set(Quantity::Sigma1, s1)
            .set(Quantity::Sigma2, s2)
            .set(Quantity::MeanStress, s.mean())
            .set(Quantity::DeviatoricStress, s.deviator())
            .set(Quantity::SinPhi, s.sin_phi());
        row
    }

    fn save(&self) -> Result<Vec<u8>, StateError> {
        encode_part(&self.state)
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError> {
        self.state = decode_part(bytes)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::{driven_layer, Layer};

    #[test]
    fn grains_touching_a_wall_join_its_layer_whatever_their_centroid() {
        let (y0, y1, row) = (0.0, 0.1, 0.01);
        // Within a row of a wall.
        assert_eq!(
            driven_layer(0.006, 0.002, 0.010, y0, y1, row),
            Some(Layer::Bottom)
        );
        assert_eq!(
            driven_layer(0.094, 0.090, 0.098, y0, y1, row),
            Some(Layer::Top)
        );
        // A tilted flat grain overlapping the bottom wall, its centroid 1.4 rows up.
        assert_eq!(
            driven_layer(0.014, -1e-5, 0.028, y0, y1, row),
            Some(Layer::Bottom)
        );
        // Near enough to count as touching (a tenth of a row), and just beyond that.
        assert_eq!(
            driven_layer(0.086, 0.072, 0.0995, y0, y1, row),
            Some(Layer::Top)
        );
        assert_eq!(driven_layer(0.086, 0.072, 0.0985, y0, y1, row), None);
        assert_eq!(driven_layer(0.05, 0.04, 0.06, y0, y1, row), None);
        // A grain spanning a box too thin to have a middle goes to the nearer wall.
        assert_eq!(
            driven_layer(0.045, -1e-5, 0.1, y0, y1, row),
            Some(Layer::Bottom)
        );
        assert_eq!(
            driven_layer(0.055, -1e-5, 0.1, y0, y1, row),
            Some(Layer::Top)
        );
    }
}
