//! Shared builders for the engine's integration tests.
#![allow(dead_code)]

use polydem_engine::contact::DampingSpec;
use polydem_engine::geometry::contact_polygon_polygon::PolygonPose;
use polydem_engine::math::{Real, Vec2};
use polydem_engine::scene::{MaterialSpec, ParticleShape, ParticleSpec, SceneBuilder, TimeStep};
use polydem_engine::shape::{ConvexPolygon, Disc};
use polydem_engine::world::Vec3;

pub fn material(kn: Real, mu: Real, damping: DampingSpec) -> MaterialSpec {
    MaterialSpec {
        kn,
        kt_over_kn: 1.0 / 3.0,
        mu,
        damping,
        nu_b: 0.0,
        density: 1000.0,
        thickness: 0.01,
    }
}

pub fn no_damping() -> DampingSpec {
    DampingSpec::Viscosity {
        nu_n: 0.0,
        nu_t: 0.0,
    }
}

pub fn disc(r: Real, pos: Vec2, vel: Vec3) -> ParticleSpec {
    let mut p = ParticleSpec::new(ParticleShape::Disc(Disc::new(r).unwrap()), pos);
    p.velocity = vel;
    p
}

pub fn polygon(world: &[Vec2], vel: Vec3) -> ParticleSpec {
    let (poly, c) = ConvexPolygon::from_world(world).unwrap();
    let mut p = ParticleSpec::new(ParticleShape::Polygon(poly), c);
    p.velocity = vel;
    p
}

pub fn regular(n: usize, r: Real, center: Vec2, phase: Real) -> Vec<Vec2> {
    (0..n)
        .map(|k| {
            let t = phase + 2.0 * std::f64::consts::PI * k as Real / n as Real;
            center + Vec2::new(r * t.cos(), r * t.sin())
        })
        .collect()
}

pub fn rect(c: Vec2, w: Real, h: Real) -> Vec<Vec2> {
    vec![
        c + Vec2::new(-w / 2.0, -h / 2.0),
        c + Vec2::new(w / 2.0, -h / 2.0),
        c + Vec2::new(w / 2.0, h / 2.0),
        c + Vec2::new(-w / 2.0, h / 2.0),
    ]
}

pub fn builder(material: MaterialSpec, dt: Real) -> SceneBuilder {
    SceneBuilder::new(material, TimeStep::Seconds(dt))
}

/// Total linear momentum of all bodies.
pub fn momentum(w: &polydem_engine::World) -> Vec2 {
    let b = &w.bodies();
    (0..b.len()).fold(Vec2::zeros(), |s, k| s + b.velocity(k) * b.mass(k))
}

/// Kinetic energy of all bodies (including fixed ones).
pub fn kinetic(w: &polydem_engine::World) -> Real {
    let b = &w.bodies();
    (0..b.len())
        .map(|k| {
            let d = b.derivatives(k)[1];
            0.5 * b.mass(k) * (d.x * d.x + d.y * d.y) + 0.5 * b.inertia(k) * d.z * d.z
        })
        .sum()
}

/// A world-frame polygon with the centroid and area the engine derives from it.
#[derive(Debug, Clone)]
pub struct Poly {
    pub v: Vec<Vec2>,
    pub c: Vec2,
    pub a: Real,
}

pub fn poly(v: Vec<Vec2>) -> Poly {
    let (p, c) = ConvexPolygon::from_world(&v)
        .unwrap_or_else(|e| panic!("test polygon rejected ({e}): {v:?}"));
    Poly { v, c, a: p.area }
}

impl Poly {
    pub fn pose(&self) -> PolygonPose<'_> {
        PolygonPose {
            vertices: &self.v,
            centroid: self.c,
            area: self.a,
        }
    }

    pub fn moved(&self, d: Vec2) -> Poly {
        poly(self.v.iter().map(|p| p + d).collect())
    }
}
