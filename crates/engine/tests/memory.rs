//! What a world reports of its memory: every part counted from its buffers, so the figure per
//! particle is the same at every size and never zero (the resident-size growth `bench` used to
//! print was zero for a scene built in memory an earlier scene had freed).

use polydem_engine::neighbor::Pair;
use polydem_engine::scene::{slow_shear, SlowShearConfig};
use polydem_engine::TangentialModel;

#[test]
fn the_memory_per_particle_is_counted_part_by_part_and_does_not_depend_on_size() {
    let per_particle = |n: usize| {
        let mut w = slow_shear(&SlowShearConfig {
            nx: n,
            ny: n,
            ..SlowShearConfig::default()
        })
        .expect("cell");
        w.run(20);
        // Rebuilds forced by moving the cell (which changes no contact): the rebuild's buffers
        // are measured after several, when they hold what a long run's would.
        let builds = w.neighbors().builds;
        let skin = w.neighbors().skin;
        for _ in 0..3 {
            w.translate(polydem_engine::math::Vec2::new(skin, 0.5 * skin));
            w.refresh_neighbors();
        }
        assert_eq!(w.neighbors().builds, builds + 3);
        let m = w.memory();
        let bodies = w.bodies().len();
        assert_eq!(
            m.pairs,
            w.neighbors().pairs.capacity() * std::mem::size_of::<Pair>(),
            "the pair list"
        );
        // Position, velocity, acceleration and Gear's three higher derivatives of (x, y, θ),
        // and seven scalars: 200 B before groups and vertex offsets.
        assert!(m.bodies >= bodies * 200, "{m:?}");
        // Voronoi cells have six vertices on average, kept in the body and the world frame.
        assert!(m.vertices >= bodies * 2 * 5 * 16, "{m:?}");
        assert!(
            m.neighbor_buffers > 0 && m.scratch > 0 && m.boundaries > 0,
            "{m:?}"
        );
        // The new list is merged into the old one in place: the rebuild keeps its candidates
        // (20 B each, against a pair's 48), the positions of the last build and the cells,
        // never a second copy of the list, which alone would be the list's bytes.
        assert!(m.neighbor_buffers < m.pairs * 3 / 4, "{m:?}");
        let parts = m.bodies + m.vertices + m.pairs + m.neighbor_buffers + m.scratch + m.boundaries;
        assert_eq!(m.total(), parts);
        m.total() as f64 / bodies as f64
    };
    let (small, large) = (per_particle(16), per_particle(48));
    assert!(small > 500.0 && large > 500.0, "{small} {large}");
    // What a polygon costs since the list is rebuilt in place: 789 and 808 B when written.
    assert!(small < 900.0 && large < 900.0, "{small} {large}");
    assert!(
        (small / large - 1.0).abs() < 0.25,
        "{small} B per particle at 256, {large} at 2304"
    );
}

/// The geometric spring's reference, the previous step's predicted pose, is kept only by a
/// world that uses that spring: 24 B per particle that a Cundall-spring world does not carry.
#[test]
fn only_the_geometric_spring_pays_for_its_reference_pose() {
    let bodies_bytes = |tangential| {
        let w = slow_shear(&SlowShearConfig {
            tangential,
            ..SlowShearConfig::default()
        })
        .expect("cell");
        (w.memory().bodies, w.bodies().len())
    };
    let (cundall, n) = bodies_bytes(TangentialModel::Cundall);
    let (geometric, _) = bodies_bytes(TangentialModel::Geometric);
    assert_eq!(geometric - cundall, n * 24);
}
