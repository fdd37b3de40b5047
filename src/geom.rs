//! Plane geometry every stage shares, in the field frame (millimetres,
//! radians): the vector type, the one angle wrap, distances to segments and
//! the meeting point with a moving ball. Pure functions; no stage state.

use std::f64::consts::PI;

use nalgebra::Vector2;

/// A point or a vector on the field, mm.
pub type V2 = Vector2<f64>;

/// Wrap an angle to (-pi, pi].
///
/// The value is `(a + pi).rem_euclid(2 pi) - pi`, bit for bit. An angle
/// already near the interval, as nearly every angle the stages wrap is,
/// skips the remainder: for `0 <= a + pi < 2 pi` it is `a + pi` itself.
/// The float remainder (compiler-builtins' `fmod`, a loop) was 0.9 % of the
/// world thread's instructions in a headless match, and is 0.1 % now.
pub fn wrap_angle(a: f64) -> f64 {
    let shifted = a + PI;
    let w = if (0.0..2.0 * PI).contains(&shifted) { shifted - PI } else { shifted.rem_euclid(2.0 * PI) - PI };
    if w <= -PI { w + 2.0 * PI } else { w }
}

/// `x` rounded to the nearest multiple of 2^-`bits`. A value logged with
/// more digits than it carries (a blob's barycentre to 1e-13 px, a drawn
/// pose to the femtometre) has random low bits that no compression takes;
/// rounded to a power of two its binary form ends in zeros, and zstd takes
/// those. For logged diagnostics and drawings only, never for a value a
/// stage goes on computing with.
pub fn dyadic(x: f64, bits: i32) -> f64 {
    let scale = f64::from(bits).exp2();
    (x * scale).round() / scale
}

/// `v` scaled to length 1, or `fallback` where `v` has no direction (shorter
/// than a nanometre): each caller says what "no direction" means for it.
pub fn unit_or(v: V2, fallback: V2) -> V2 {
    let n = v.norm();
    if n > 1e-9 { v / n } else { fallback }
}

/// Distance from `p` to the segment a→b, and the parameter (0 at `a`, 1 at
/// `b`) of the closest point.
pub fn segment_distance(a: V2, b: V2, p: V2) -> (f64, f64) {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    ((a + ab * t - p).norm(), t)
}

/// Where to meet a moving ball: the earliest point on its path a robot at
/// `from` can reach at `speed_mm_s`, within 3 s; the ball itself when it is
/// still or out of reach.
pub fn meeting_point(from: V2, ball: V2, ball_velocity: V2, speed_mm_s: f64) -> V2 {
    let rel = ball - from;
    let a = ball_velocity.norm_squared() - speed_mm_s * speed_mm_s;
    let b = 2.0 * rel.dot(&ball_velocity);
    let c = rel.norm_squared();
    let t = if a.abs() < 1e-9 {
        if b < 0.0 { -c / b } else { f64::NAN }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            f64::NAN
        } else {
            let (r1, r2) = ((-b - disc.sqrt()) / (2.0 * a), (-b + disc.sqrt()) / (2.0 * a));
            [r1, r2].into_iter().filter(|t| *t > 0.0).fold(f64::NAN, f64::min)
        }
    };
    if t.is_finite() && t < 3.0 { ball + ball_velocity * t } else { ball }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dyadic_rounds_to_the_nearest_step_and_leaves_the_low_bits_zero() {
        let x = 344.380_952_380_952_4;
        let r = dyadic(x, 10);
        assert!((r - x).abs() <= 2f64.powi(-11), "{x} -> {r}");
        // 344 needs 9 bits before the point and 10 after: the other 33 of
        // the 52-bit mantissa are zero.
        assert!(r.to_bits().trailing_zeros() >= 33, "{:#x}", r.to_bits());
        assert_eq!(dyadic(-0.85, 12), -(0.85f64 * 4096.0).round() / 4096.0);
        assert_eq!(dyadic(3.0, 4), 3.0);
    }

    #[test]
    fn wrap_stays_in_the_half_open_interval() {
        for a in [-7.0, -PI, -1.0, 0.0, 1.0, PI, 4.0, 100.0] {
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            let turns = (w - a) / (2.0 * PI);
            assert!((turns - turns.round()).abs() < 1e-9, "{a} -> {w}");
        }
        assert_eq!(wrap_angle(-PI), PI);
    }

    /// The definition the stages were tuned with, which the fast path must
    /// give bit for bit.
    fn wrap_by_remainder(a: f64) -> f64 {
        let w = (a + PI).rem_euclid(2.0 * PI) - PI;
        if w <= -PI { w + 2.0 * PI } else { w }
    }

    proptest::proptest! {
        #[test]
        fn wrap_gives_the_remainder_s_bits(a in -20.0f64..20.0) {
            proptest::prop_assert_eq!(wrap_angle(a).to_bits(), wrap_by_remainder(a).to_bits());
        }
    }

    #[test]
    fn wrap_gives_the_remainder_s_bits_at_the_edges() {
        let edges = [-PI, PI, -PI - 1e-15, PI + 1e-15, 0.0, -0.0, PI - 1e-16, -PI + 1e-16, 2.0 * PI, -2.0 * PI, 3.0 * PI, 1e-300, -1e-300];
        let near = edges.iter().flat_map(|&e: &f64| [e, f64::from_bits(e.to_bits() + 1), f64::from_bits(e.to_bits().saturating_sub(1))]);
        for a in near.chain([f64::INFINITY, f64::NEG_INFINITY, f64::NAN]) {
            assert_eq!(wrap_angle(a).to_bits(), wrap_by_remainder(a).to_bits(), "{a:e}");
        }
    }

    #[test]
    fn segment_distance_clamps_to_the_ends() {
        let (a, b) = (V2::new(0.0, 0.0), V2::new(100.0, 0.0));
        assert_eq!(segment_distance(a, b, V2::new(50.0, 30.0)), (30.0, 0.5));
        assert_eq!(segment_distance(a, b, V2::new(-40.0, 30.0)), (50.0, 0.0));
        assert_eq!(segment_distance(a, a, V2::new(3.0, 4.0)), (5.0, 0.0));
    }

    #[test]
    fn interception_aims_at_the_meeting_point() {
        let (from, ball, v) = (V2::new(0.0, 0.0), V2::new(1000.0, 0.0), V2::new(0.0, 500.0));
        let meet = meeting_point(from, ball, v, 1000.0);
        let t = (meet - ball).norm() / 500.0;
        assert!(((meet - from).norm() / 1000.0 - t).abs() < 1e-6, "{meet:?}");
        assert_eq!(meeting_point(from, ball, V2::zeros(), 1000.0), ball);
    }
}
