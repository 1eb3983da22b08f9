//! Particle shapes and their mass properties: convex polygons, and discs for the Chapter 6 tests.
//!
//! A scene holds one [`ShapeFamily`]. Shapes are rigid: polygons are stored once in the body frame
//! (centroid at the origin, counter-clockwise) and transformed to the world frame each step.

pub mod disc;
pub mod mass;
pub mod polygon;

pub use disc::Disc;
pub use polygon::{ConvexPolygon, ShapeError, MAX_VERTICES};

use serde::{Deserialize, Serialize};

/// The shape family of a scene: every particle of a scene is of the same family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeFamily {
    /// Convex polygons with the overlap-area contact law (Sec. 2.2).
    Polygon,
    /// Discs with the linear penetration law f_n = k_n δ (Chapter 6).
    Disc,
}
