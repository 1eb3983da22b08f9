//! Numeric aliases: precision is one switch (`Real`), vectors are nalgebra's.

/// Floating-point type used throughout the engine.
pub type Real = f64;
/// A 2D vector (position, velocity, force).
pub type Vec2 = nalgebra::Vector2<Real>;
/// (x, y, θ) of a body, or (f_x, f_y, τ).
pub type Vec3 = nalgebra::Vector3<Real>;

/// 2D cross product (z-component of `a × b`).
#[inline(always)]
pub fn cross(a: Vec2, b: Vec2) -> Real {
    a.x * b.y - a.y * b.x
}

/// `ω ẑ × r`: velocity of a point at `r` on a body spinning at `omega`.
#[inline(always)]
pub fn cross_scalar(omega: Real, r: Vec2) -> Vec2 {
    Vec2::new(-omega * r.y, omega * r.x)
}

/// Rotate `v` by +90°.
#[inline(always)]
pub fn perp(v: Vec2) -> Vec2 {
    Vec2::new(-v.y, v.x)
}

/// Rotate `v` by the angle whose cosine and sine are `c`, `s`.
#[inline(always)]
pub fn rotate(v: Vec2, c: Real, s: Real) -> Vec2 {
    Vec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}
