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

/// `x` rounded to the nearest integer, halfway cases away from zero: bitwise
/// [`f64::round`], without the library call that the baseline x86-64 instruction set needs for
/// it (the minimum image of every candidate pair takes two).
#[inline(always)]
pub fn round(x: Real) -> Real {
    // From 2^52 on every f64 is an integer; NaN and ±∞ come back as they are, as from round.
    if x.is_nan() || x.abs() >= 4_503_599_627_370_496.0 {
        return x;
    }
    let t = (x as i64) as Real;
    // x − t is exact (both lie in the same binade or t is 0) and keeps x's sign.
    let f = x - t;
    let r = if f >= 0.5 {
        t + 1.0
    } else if f <= -0.5 {
        t - 1.0
    } else {
        t
    };
    // round(−0.4) is −0, and t is +0 there.
    r.copysign(x)
}

/// Heap bytes of a vector's buffer (its capacity), for the memory a world reports.
pub(crate) fn vec_bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * std::mem::size_of::<T>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Bitwise agreement with the library's round on halfway cases, signed zeros, the edges of
    /// the integer range, non-finite values and a million random values of every magnitude.
    #[test]
    fn round_is_bitwise_the_library_round() {
        let two52 = 4_503_599_627_370_496.0;
        let mut cases = vec![
            0.0,
            -0.0,
            0.4,
            -0.4,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            two52 - 0.5,
            -(two52 - 0.5),
            two52,
            two52 + 1.0,
            1e300,
            -1e300,
            Real::MIN_POSITIVE,
            Real::INFINITY,
            Real::NEG_INFINITY,
            Real::NAN,
        ];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..1_000_000 {
            let scale = (2.0 as Real).powi(rng.random_range(-8..60));
            cases.push(rng.random_range(-1.0..1.0) * scale);
            // Halfway values and their neighbours.
            let h = rng.random_range(-1000i64..1000) as Real + 0.5;
            cases.extend([h, h.next_up(), h.next_down()]);
        }
        for x in cases {
            assert_eq!(round(x).to_bits(), x.round().to_bits(), "round({x:e})");
        }
    }
}
