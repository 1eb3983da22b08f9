//! The Verlet list never misses a pair: over long random dynamic runs in fully periodic boxes,
//! with particles crossing the seams, the interacting pairs found through the list equal those of
//! a brute-force O(N²) minimum-image search at every step.

use polydem_engine::geometry::clip::ClipBuffer;
use polydem_engine::geometry::contact_disc_disc::disc_disc;
use polydem_engine::geometry::contact_polygon_polygon::{polygon_polygon, PolygonPose};
use polydem_engine::math::Vec2;
use polydem_engine::scene::{dense_disc_packing, dense_polygon_packing};
use polydem_engine::shape::ShapeFamily;
use polydem_engine::{contact::TangentialModel, World};
use std::collections::BTreeSet;

fn overlapping(
    w: &World,
    verts: &[Vec<Vec2>],
    i: usize,
    j: usize,
    shift: Vec2,
    buf: &mut ClipBuffer,
) -> bool {
    let b = &w.bodies();
    let (ri, rj) = (b.position(i), b.position(j) + shift);
    match w.family() {
        ShapeFamily::Polygon => {
            let pose = |k: usize| PolygonPose {
                vertices: &verts[k],
                centroid: b.position(k),
                area: b.area(k),
            };
            polygon_polygon(pose(i), pose(j), shift, Vec2::zeros(), buf).is_some()
        }
        ShapeFamily::Disc => disc_disc(ri, b.radius(i), rj, b.radius(j)).is_some(),
    }
}

/// Check one state: the list is strictly sorted by (i, j) with i < j (the order the force sums
/// follow), list-found overlapping pairs == brute-force overlapping pairs, and every
/// halo-overlapping pair is in the list. Returns the number of overlapping pairs.
fn check(w: &World, buf: &mut ClipBuffer) -> usize {
    let pairs = &w.neighbors().pairs;
    assert!(pairs.iter().all(|p| p.i < p.j), "a pair with i ≥ j");
    assert!(
        pairs
            .windows(2)
            .all(|q| (q[0].i, q[0].j) < (q[1].i, q[1].j)),
        "the list is not strictly sorted by (i, j) at step {}",
        w.step_count()
    );
    let b = &w.bodies();
    let verts: Vec<Vec<Vec2>> = match w.family() {
        ShapeFamily::Polygon => (0..b.len()).map(|k| w.world_vertices(k)).collect(),
        ShapeFamily::Disc => Vec::new(),
    };
    let listed: BTreeSet<(u32, u32)> = w.neighbors().pairs.iter().map(|p| (p.i, p.j)).collect();
    let from_list: BTreeSet<(u32, u32)> = w
        .neighbors()
        .pairs
        .iter()
        .filter(|p| {
            overlapping(
                w,
                &verts,
                p.i as usize,
                p.j as usize,
                p.shift(w.periodic()),
                buf,
            )
        })
        .map(|p| (p.i, p.j))
        .collect();
    let mut brute = BTreeSet::new();
    for i in 0..b.len() {
        for j in i + 1..b.len() {
            let d = b.position(j) - b.position(i);
            let shift = w.periodic().image_shift(d);
            let halo = b.radius(i) + b.radius(j);
            if (d + shift).norm() < halo {
                assert!(
                    listed.contains(&(i as u32, j as u32)),
                    "halo pair ({i},{j}) missing at step {}",
                    w.step_count()
                );
                if overlapping(w, &verts, i, j, shift, buf) {
                    brute.insert((i as u32, j as u32));
                }
            }
        }
    }
    assert_eq!(from_list, brute, "step {}", w.step_count());
    brute.len()
}

fn run_and_check(mut w: World, steps: usize) {
    let mut buf = ClipBuffer::default();
    let (lx, ly) = (w.periodic().lx.unwrap(), w.periodic().ly.unwrap());
    let mut seen = 0;
    for _ in 0..steps {
        w.step();
        seen += check(&w, &mut buf);
    }
    let b = &w.bodies();
    let crossed = (0..b.len())
        .filter(|&k| {
            let r = b.position(k);
            r.x < 0.0 || r.x >= lx || r.y < 0.0 || r.y >= ly
        })
        .count();
    assert!(
        crossed >= b.len() / 10,
        "only {crossed} particles crossed a seam"
    );
    assert!(
        w.neighbors().builds > 10,
        "the list was rebuilt only {} times",
        w.neighbors().builds
    );
    assert!(seen > steps, "too few contacts to be a test: {seen}");
}

#[test]
fn polygon_verlet_list_matches_brute_force() {
    let w = dense_polygon_packing(10, 0.75, 0.05, 2.0, TangentialModel::Cundall, 3).unwrap();
    run_and_check(w, 8000);
}

#[test]
fn disc_verlet_list_matches_brute_force() {
    let w = dense_disc_packing(150, 0.6, 2.0, 5).unwrap();
    run_and_check(w, 3000);
}
