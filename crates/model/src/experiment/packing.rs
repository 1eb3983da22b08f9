//! Measurements every packing experiment shares, computed only when a row or a snapshot is
//! taken (Sec. 2.8, 3.2, 4.3): the contact network (N_c, n_s, Z, the fabric tensors of the
//! contact normals and of the contact vectors l^c with their directions θ_F), the stress tensor from the contacts with its viscous part and direction θ_σ,
//! the mean inertia tensor ⟨I⟩ and the mean orientation θ_I, energies, volume and void ratio,
//! and the accumulated rotations of the free particles since the test began.

use crate::quantity::{Quantity, Sample};
use crate::table::{histogram, DistributionRow, ProfileRow, Tables};
use polydem_engine::measure::{
    contact_points, contact_vector_fabric, fabric, kinetic_energy, mean_inertia, mean_orientation,
    orientation_of, particle_orientation, stress_parts, StressParts,
};
use polydem_engine::World;

/// The contact network's and the particles' state measured into `row`; `volume` is the
/// sample's area (m²) and `reference` the free particles' angles at the start of the test (empty
/// before it started: rotations are then 0). Returns the stress parts for the caller's
/// invariants.
pub fn measure(w: &World, volume: f64, reference: &[f64], row: &mut Sample) -> StressParts {
    let b = w.bodies();
    let contacts = contact_points(w);
    let f = fabric(w, &contacts);
    let fl = contact_vector_fabric(w, &contacts);
    let stress = stress_parts(&contacts, volume);
    let total = stress.total();
    let inertia = mean_inertia(w);
    let e = kinetic_energy(w);
    let summary = polydem_engine::measure::contact_summary(w);
    let solid: f64 = (0..b.len()).map(|k| b.area(k)).sum();
    let sliding = contacts.iter().filter(|c| c.sliding).count();
    let (mean_rot, abs_rot) = rotations(w, reference);
    row.set(Quantity::KineticEnergy, e.total())
        .set(Quantity::RotationalEnergy, e.rotational)
        .set(Quantity::StoredEnergy, summary.stored_energy)
        .set(Quantity::Contacts, contacts.len() as f64)
        .set(
            Quantity::SlidingFraction,
            if contacts.is_empty() {
                0.0
            } else {
                sliding as f64 / contacts.len() as f64
            },
        )
        .set(Quantity::Coordination, f.trace())
        .set(Quantity::FabricXx, f.xx)
        .set(Quantity::FabricYy, f.yy)
        .set(Quantity::FabricXy, 0.5 * (f.xy + f.yx))
        .set(Quantity::FabricAngle, f.major_angle())
        .set(Quantity::FabricLXx, fl.xx)
        .set(Quantity::FabricLYy, fl.yy)
        .set(Quantity::FabricLXy, 0.5 * (fl.xy + fl.yx))
        .set(Quantity::FabricLAngle, fl.major_angle())
        .set(Quantity::InertiaXx, inertia.xx)
        .set(Quantity::InertiaYy, inertia.yy)
        .set(Quantity::InertiaXy, 0.5 * (inertia.xy + inertia.yx))
        .set(Quantity::InertiaAngle, mean_orientation(w))
        .set(Quantity::StressXx, total.xx)
        .set(Quantity::StressYy, total.yy)
        .set(Quantity::StressXy, 0.5 * (total.xy + total.yx))
        .set(Quantity::StressAngle, total.major_angle())
        .set(Quantity::ViscousMeanStress, 0.5 * stress.viscous.trace())
        .set(Quantity::Volume, volume)
        .set(Quantity::VoidRatio, void_ratio(volume, solid, b.len()))
        .set(Quantity::RotationMean, mean_rot)
        .set(Quantity::RotationAbsMean, abs_rot);
    stress
}

/// The `samples` columns of a packing experiment: the kind's own (`$extra`, first) and those
/// `experiment::packing::measure` fills, as a `&'static [Quantity]`.
#[macro_export]
macro_rules! packing_columns {
    ($($extra:ident),* $(,)?) => {
        &[
            $($crate::quantity::Quantity::$extra,)*
            $crate::quantity::Quantity::KineticEnergy,
            $crate::quantity::Quantity::RotationalEnergy,
            $crate::quantity::Quantity::StoredEnergy,
            $crate::quantity::Quantity::Contacts,
            $crate::quantity::Quantity::SlidingFraction,
            $crate::quantity::Quantity::Coordination,
            $crate::quantity::Quantity::FabricXx,
            $crate::quantity::Quantity::FabricYy,
            $crate::quantity::Quantity::FabricXy,
            $crate::quantity::Quantity::FabricAngle,
            $crate::quantity::Quantity::FabricLXx,
            $crate::quantity::Quantity::FabricLYy,
            $crate::quantity::Quantity::FabricLXy,
            $crate::quantity::Quantity::FabricLAngle,
            $crate::quantity::Quantity::InertiaXx,
            $crate::quantity::Quantity::InertiaYy,
            $crate::quantity::Quantity::InertiaXy,
            $crate::quantity::Quantity::InertiaAngle,
            $crate::quantity::Quantity::StressXx,
            $crate::quantity::Quantity::StressYy,
            $crate::quantity::Quantity::StressXy,
            $crate::quantity::Quantity::StressAngle,
            $crate::quantity::Quantity::ViscousMeanStress,
            $crate::quantity::Quantity::Volume,
            $crate::quantity::Quantity::VoidRatio,
            $crate::quantity::Quantity::RotationMean,
            $crate::quantity::Quantity::RotationAbsMean,
            $crate::quantity::Quantity::Sigma1,
            $crate::quantity::Quantity::Sigma2,
            $crate::quantity::Quantity::MeanStress,
            $crate::quantity::Quantity::DeviatoricStress,
            $crate::quantity::Quantity::SinPhi,
        ]
    };
}

/// The free particles' angles now, in body order (the reference of accumulated rotations).
pub fn free_angles(w: &World) -> Vec<f64> {
    let b = w.bodies();
    (0..b.len())
        .filter(|&k| !b.is_driven(k))
        .map(|k| b.angle(k))
        .collect()
}

/// Accumulated rotation Θ of each free particle since `reference` was taken (rad); zeros when
/// there is no reference yet.
pub fn accumulated_rotations(w: &World, reference: &[f64]) -> Vec<f64> {
    let now = free_angles(w);
    if reference.len() != now.len() {
        return vec![0.0; now.len()];
    }
    now.iter().zip(reference).map(|(a, r)| a - r).collect()
}

/// (⟨Θ⟩, ⟨|Θ|⟩) over the free particles.
fn rotations(w: &World, reference: &[f64]) -> (f64, f64) {
    let theta = accumulated_rotations(w, reference);
    let n = theta.len().max(1) as f64;
    (
        theta.iter().sum::<f64>() / n,
        theta.iter().map(|t| t.abs()).sum::<f64>() / n,
    )
}

/// The range and bins of the accumulated-rotation PDF (rad): four whole turns either way in
/// bins of π/8, so that the half-turn peaks of elongated grains (thesis Sec. 4.3.4, Fig. 4.22)
/// are resolved up to the thesis's largest rotations (about four turns at γ = 35).
pub const ROTATION_PDF_RANGE: (f64, f64, u32) =
    (-8.0 * std::f64::consts::PI, 8.0 * std::f64::consts::PI, 128);

/// What a snapshot takes: per-layer profiles of the accumulated rotation and of the horizontal
/// velocity over `layers` equal layers of the free particles' height range, and the
/// distributions of rotations (PDF on [−8π, 8π), see [`ROTATION_PDF_RANGE`]), of contact normal and branch vector
/// directions (polar, both senses, on [0°, 360°)) and of particle orientations θᵖ (on
/// [0°, 180°)).
pub fn snapshot(w: &World, reference: &[f64], strain: Option<f64>, layers: u32, out: &mut Tables) {
    let step = w.step_count();
    let b = w.bodies();
    let theta = accumulated_rotations(w, reference);
    let grid = Layers::of(w, layers);
    let (free, lo, width) = (&grid.free, grid.lo, grid.width);
    let mut sums = vec![(0.0, 0.0, 0.0, 0u64); grid.count];
    for (n, &k) in free.iter().enumerate() {
        let s = &mut sums[grid.layer[n]];
        s.0 += theta[n];
        s.1 += theta[n].abs();
        s.2 += b.velocity(k).x;
        s.3 += 1;
    }
    let names: [&'static str; 3] = ["rotation_mean", "rotation_abs_mean", "velocity_x"];
    for (which, name) in names.into_iter().enumerate() {
        for (bin, s) in sums.iter().enumerate() {
            let total = [s.0, s.1, s.2][which];
            out.profiles.push(ProfileRow {
                step,
                strain,
                name: name.into(),
                bin: bin as u32,
                position: lo + (bin as f64 + 0.5) * width,
                value: (s.3 > 0).then(|| total / s.3 as f64),
                count: s.3,
            });
        }
    }
    let contacts = contact_points(w);
    let polar = |v: polydem_engine::math::Vec2| {
        let a = v.y.atan2(v.x).to_degrees().rem_euclid(360.0);
        [a, (a + 180.0).rem_euclid(360.0)]
    };
    let mut rows: Vec<DistributionRow> = Vec::new();
    rows.extend(histogram(
        "rotation_pdf",
        step,
        strain,
        theta.iter().copied(),
        ROTATION_PDF_RANGE,
    ));
    rows.extend(histogram(
        "normal_polar",
        step,
        strain,
        contacts.iter().flat_map(|c| polar(c.normal)),
        (0.0, 360.0, 36),
    ));
    rows.extend(histogram(
        "branch_polar",
        step,
        strain,
        contacts.iter().flat_map(|c| polar(c.branch)),
        (0.0, 360.0, 36),
    ));
    rows.extend(histogram(
        "orientation_polar",
        step,
        strain,
        free.iter().map(|&k| particle_orientation(w, k)),
        (0.0, 180.0, 18),
    ));
    out.distributions.extend(rows);
}

/// The free particles in `count` equal layers of their height range (the layers of a shear
/// cell's profiles, Figs. 4.20–4.21): each free particle's layer by its centroid.
pub struct Layers {
    /// The free particles, in body order.
    pub free: Vec<usize>,
    /// The layer of each of them.
    pub layer: Vec<usize>,
    /// Layers.
    pub count: usize,
    /// The lowest free centroid (m).
    pub lo: f64,
    /// A layer's height (m).
    pub width: f64,
}

impl Layers {
    /// `count` layers (at least one) over the free particles of `w`.
    pub fn of(w: &World, count: u32) -> Self {
        let b = w.bodies();
        let free: Vec<usize> = (0..b.len()).filter(|&k| !b.is_driven(k)).collect();
        let ys: Vec<f64> = free.iter().map(|&k| b.position(k).y).collect();
        let (lo, hi) = if ys.is_empty() {
            (0.0, 0.0)
        } else {
            ys.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, c), &y| {
                    (a.min(y), c.max(y))
                })
        };
        let count = count.max(1) as usize;
        let width = ((hi - lo) / count as f64).max(f64::MIN_POSITIVE);
        let layer = ys
            .iter()
            .map(|&y| (((y - lo) / width) as usize).min(count - 1))
            .collect();
        Self {
            free,
            layer,
            count,
            lo,
            width,
        }
    }

    /// The free particles of layer `k`.
    pub fn members(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        self.free
            .iter()
            .zip(&self.layer)
            .filter(move |(_, &l)| l == k)
            .map(|(&b, _)| b)
    }
}

/// θ_I (degrees on [0°, 180°)) of the free particles of each of `count` layers, bottom first,
/// with the number of particles in the layer (`None` for an empty one): where the shear cell's
/// grains have turned and where they keep a driven layer's orientation (Sec. 4.3.3).
pub fn orientation_profile(w: &World, count: u32) -> Vec<(Option<f64>, usize)> {
    let grid = Layers::of(w, count);
    (0..grid.count)
        .map(|k| {
            let n = grid.members(k).count();
            ((n > 0).then(|| orientation_of(w, grid.members(k))), n)
        })
        .collect()
}

/// θ_I (degrees on [0°, 180°)) of the free particles in the middle half of their height range,
/// away from the driven layers, whose grains keep their initial orientation and hold their
/// neighbours' (Sec. 4.3.3); `None` without free particles there.
pub fn middle_orientation(w: &World) -> Option<f64> {
    let grid = Layers::of(w, 4);
    let middle: Vec<usize> = grid.members(1).chain(grid.members(2)).collect();
    (!middle.is_empty()).then(|| orientation_of(w, middle))
}

/// Snapshot strains still to be taken: the configured list, sorted, past the ones already taken.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Snapshots {
    /// How many of the sorted strains have been taken.
    pub taken: usize,
}

impl Snapshots {
    /// Whether the next snapshot of `strains` (sorted) is due at `strain`; marks it taken.
    pub fn due(&mut self, strains: &[f64], strain: f64) -> bool {
        match strains.get(self.taken) {
            Some(&s) if strain >= s => {
                // Several strains passed within one step are taken once.
                while strains.get(self.taken).is_some_and(|&s| strain >= s) {
                    self.taken += 1;
                }
                true
            }
            _ => false,
        }
    }
}

/// The void ratio e = (V − V_s)/V_s of a volume V holding particles of total area V_s (summed
/// over `n` particles), with a difference within the rounding of the two sums taken as 0: a
/// perfect tiling fills its box, and e = −1.4·10⁻¹⁶ would be a negative void ratio.
pub fn void_ratio(volume: f64, solid: f64, n: usize) -> f64 {
    let rounding = 4.0 * f64::EPSILON * (n.max(1) as f64) * solid.abs().max(volume.abs());
    if (volume - solid).abs() <= rounding {
        0.0
    } else {
        (volume - solid) / solid
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use polydem_engine::contact::DampingSpec;
    use polydem_engine::math::Vec2;
    use polydem_engine::scene::{
        MaterialSpec, ParticleShape, ParticleSpec, SceneBuilder, TimeStep,
    };
    use polydem_engine::shape::ConvexPolygon;

    /// Rows of 4 rectangles 3 × 1 cm, 5 cm apart, row r turned by `angles[r]` degrees.
    fn rows(angles: &[f64]) -> World {
        let material = MaterialSpec {
            kn: 1e5,
            kt_over_kn: 0.5,
            mu: 0.5,
            damping: DampingSpec::Viscosity {
                nu_n: 0.0,
                nu_t: 0.0,
            },
            nu_b: 0.0,
            density: 1000.0,
            thickness: 0.01,
        };
        let (a, b) = (0.03, 0.01);
        let rect = [
            Vec2::new(-a / 2.0, -b / 2.0),
            Vec2::new(a / 2.0, -b / 2.0),
            Vec2::new(a / 2.0, b / 2.0),
            Vec2::new(-a / 2.0, b / 2.0),
        ];
        let mut s = SceneBuilder::new(material, TimeStep::Seconds(1e-6));
        for (r, deg) in angles.iter().enumerate() {
            for c in 0..4 {
                let (poly, _) = ConvexPolygon::from_world(&rect).unwrap();
                let mut p = ParticleSpec::new(
                    ParticleShape::Polygon(poly),
                    Vec2::new(0.05 * c as f64, 0.05 * r as f64),
                );
                p.angle = deg.to_radians();
                s.particles.push(p);
            }
        }
        s.build().unwrap()
    }

    #[test]
    fn the_orientation_profile_finds_each_layers_grains() {
        let w = rows(&[90.0, 90.0, 20.0, 20.0]);
        let profile = orientation_profile(&w, 4);
        assert_eq!(profile.len(), 4);
        for (k, want) in [90.0, 90.0, 20.0, 20.0].iter().enumerate() {
            let (theta, n) = profile[k];
            assert_eq!(n, 4, "layer {k}");
            assert!((theta.unwrap() - want).abs() < 1e-9, "layer {k}: {theta:?}");
        }
        // The middle half holds rows 1 and 2: equal grains at 90° and 20° average to 55°.
        assert!((middle_orientation(&w).unwrap() - 55.0).abs() < 1e-9);
        // More layers than rows leave some empty.
        let fine = orientation_profile(&w, 7);
        assert!(fine.iter().any(|(t, n)| t.is_none() && *n == 0));
        assert_eq!(fine.iter().map(|(_, n)| n).sum::<usize>(), 16);
    }

    #[test]
    fn a_tiling_that_fills_its_box_has_no_voids_and_never_negative_ones() {
        // 256 cells of 1 cm² summed in another order than the box's 16 × 16 cm².
        let cells: Vec<f64> = (0..256)
            .map(|k| 1e-4 * (1.0 + 1e-3 * ((k % 7) as f64 - 3.0)))
            .collect();
        let solid: f64 = cells.iter().sum();
        let volume: f64 = cells.iter().rev().sum();
        assert_eq!(void_ratio(volume, solid, 256), 0.0);
        assert_eq!(void_ratio(solid * (1.0 + 1e-15), solid, 256), 0.0);
        let e = void_ratio(1.25 * solid, solid, 256);
        assert!((e - 0.25).abs() < 1e-15, "{e}");
        assert!(void_ratio(solid * (1.0 + 1e-9), solid, 256) > 0.0);
    }
}
