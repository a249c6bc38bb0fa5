//! 2-D poses and points: the few nalgebra types the pure stages share.
//!
//! Frames are spelled in variable names (`map_from_odom`, `cyl_laser`), the way parry and
//! nalgebra do: `a_from_b * p_b = p_a`.

use nalgebra::{Isometry2, Point2, UnitComplex, Vector2};

/// A rigid 2-D pose (REP-103: x forward, y left, yaw counter-clockwise, radians).
pub type Pose2 = Isometry2<f64>;
/// A 2-D point in metres.
pub type Point = Point2<f64>;

/// Builds a pose from position and heading.
pub fn pose(x: f64, y: f64, yaw: f64) -> Pose2 {
    Isometry2::from_parts(Vector2::new(x, y).into(), UnitComplex::new(yaw))
}

/// The heading of a pose in (-pi, pi].
pub fn yaw(p: &Pose2) -> f64 {
    p.rotation.angle()
}

/// Wraps an angle into (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.sin().atan2(a.cos());
    if w == -std::f64::consts::PI {
        std::f64::consts::PI
    } else {
        w
    }
}

/// Wraps an angle into (-pi, pi], returning one that is already inside unchanged (no
/// `sin`/`cos`/`atan2` round trip, which may move it by an ulp): the robust method's inner
/// loops. [`wrap_angle`] stays as it is for the lecture's method, whose bytes depend on it.
pub fn wrap(a: f64) -> f64 {
    if a > -std::f64::consts::PI && a <= std::f64::consts::PI {
        a
    } else {
        wrap_angle(a)
    }
}

/// Angles up to this (radians) take the series of [`rotation`] and [`angle_of`].
pub const SMALL_ANGLE: f64 = 0.01;

/// The rotation by `a` radians. Within [`SMALL_ANGLE`] of zero (an odometry step, a filter's
/// correction) its cosine and sine come from their Taylor series, whose first omitted terms
/// are below 1e-26 there: within two ulps of `sin_cos`, at a fraction of its cost. The robust
/// method's inner loops; the lecture's method keeps [`pose`].
pub fn rotation(a: f64) -> UnitComplex<f64> {
    if a.abs() > SMALL_ANGLE {
        return UnitComplex::new(a);
    }
    let t = a * a;
    let cos = 1.0
        - t * 0.5 * (1.0 - t * (1.0 / 12.0) * (1.0 - t * (1.0 / 30.0) * (1.0 - t * (1.0 / 56.0))));
    let sin = a
        * (1.0
            - t * (1.0 / 6.0)
                * (1.0 - t * (1.0 / 20.0) * (1.0 - t * (1.0 / 42.0) * (1.0 - t * (1.0 / 72.0)))));
    UnitComplex::from_cos_sin_unchecked(cos, sin)
}

/// The sine and cosine of `a` radians, for the robust method's detections (a bearing each):
/// `a` reduced by a multiple of π/2 into [−π/4, π/4] (π/2 in two parts, the first of 33 bits,
/// so that the multiple of it is exact), then both Taylor series there, to the terms whose
/// successors are below 1e-19: within two ulps of `sin_cos`, in about 75 instructions
/// where the library's call takes 120. Beyond 1e5 radians (and for a non-finite `a`) the
/// library's.
#[inline]
pub fn sin_cos(a: f64) -> (f64, f64) {
    // π/2 = P1 + P2 to about 2⁻⁸⁶ (P1: its first 33 bits)
    const P1: f64 = 1.570_796_326_734_125_6;
    const P2: f64 = 6.077_100_506_506_192e-11;
    // adding and taking away 1.5 × 2⁵² rounds to the nearest integer (below 2⁵¹)
    const ROUND: f64 = 6_755_399_441_055_744.0;
    if a.abs() > 1e5 || a.is_nan() {
        return a.sin_cos();
    }
    let k = (a * std::f64::consts::FRAC_2_PI + ROUND) - ROUND;
    let r = (a - k * P1) - k * P2;
    let t = r * r;
    // r + r t (−1/3! + t (1/5! − …)) and 1 − t/2 + t² (1/4! − t (1/6! − …)): the leading
    // terms exact, the rest's rounding a fraction of an ulp
    const S: [f64; 8] = [
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 1_307_674_368_000.0,
        1.0 / 355_687_428_096_000.0,
    ];
    const C: [f64; 8] = [
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
        -1.0 / 87_178_291_200.0,
        1.0 / 20_922_789_888_000.0,
        -1.0 / 6_402_373_705_728_000.0,
    ];
    let horner = |c: &[f64; 8]| c[..7].iter().rev().fold(c[7], |p, &c| p * t + c);
    let sin = r + r * t * horner(&S);
    let cos = (1.0 - 0.5 * t) + t * t * horner(&C);
    // the quadrant k mod 4: (sin, cos), (cos, −sin), (−sin, −cos), (−cos, sin)
    let q = k as i64;
    let (s, c) = if q & 1 == 0 { (sin, cos) } else { (cos, sin) };
    let flip = |x: f64, negative: bool| f64::from_bits(x.to_bits() ^ (u64::from(negative) << 63));
    (flip(s, q & 2 != 0), flip(c, (q + 1) & 2 != 0))
}

/// The angle of rotation `r`, in (-pi, pi]. Within [`SMALL_ANGLE`] of the identity from the
/// arctangent's series (the first omitted term below 1e-21 of the angle): within two ulps of
/// `atan2`, at a fraction of its cost. The robust method's inner loops.
pub fn angle_of(r: &UnitComplex<f64>) -> f64 {
    let (c, s) = (r.re, r.im);
    if !(c > 0.0 && s.abs() <= SMALL_ANGLE * c) {
        return r.angle();
    }
    let t = s / c;
    let u = t * t;
    t * (1.0 - u * (1.0 / 3.0 - u * (1.0 / 5.0 - u * (1.0 / 7.0 - u * (1.0 / 9.0)))))
}

/// Heading of a unit quaternion `(x, y, z, w)` about +z (the 2-D yaw of a 3-D rotation).
pub fn yaw_from_quaternion(x: f64, y: f64, z: f64, w: f64) -> f64 {
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// The quaternion `(x, y, z, w)` of a rotation by `yaw` about +z.
pub fn quaternion_from_yaw(yaw: f64) -> [f64; 4] {
    let (s, c) = (yaw / 2.0).sin_cos();
    [0.0, 0.0, s, c]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The series agree with `sin_cos` and `atan2` to within two ulps (and are those exactly
    /// outside their range), on angles spread over the range and its edges.
    #[test]
    fn the_small_angle_series_agree_with_the_library() {
        let ulps =
            |a: f64, b: f64| (a - b).abs() / (f64::EPSILON * a.abs().max(b.abs()).max(1e-300));
        let mut angles: Vec<f64> = (-2000..=2000).map(|k| k as f64 * 0.5e-5).collect();
        angles.extend([
            0.0, -0.0, 1e-300, 1e-9, 0.009_999, 0.01, 0.010_001, -0.01, 0.5, -3.0, 3.1,
        ]);
        for &a in &angles {
            let (r, lib) = (rotation(a), UnitComplex::new(a));
            assert!(
                ulps(r.re, lib.re) <= 2.0 && ulps(r.im, lib.im) <= 2.0,
                "{a}: {r:?} {lib:?}"
            );
            let back = angle_of(&lib);
            assert!(
                ulps(back, lib.angle()) <= 2.0,
                "{a}: {back} {}",
                lib.angle()
            );
            if a.abs() > SMALL_ANGLE {
                assert_eq!((r, back), (lib, lib.angle()));
            }
        }
    }

    /// The series' sine and cosine agree with the library's to within two ulps (below 1e-3,
    /// near a zero, to within two ulps of 1e-3: 4e-19), at bearings over several turns, at the
    /// quadrants' edges and far out; non-finite in, NaN out.
    #[test]
    fn the_sine_and_cosine_agree_with_the_library() {
        // two ulps: apart by at most two representable numbers (of one sign), or near a zero
        // by at most two ulps of 1e-3
        let close = |a: f64, b: f64| {
            if b.abs() < 1e-3 {
                (a - b).abs() <= 2.0 * (f64::from_bits(1e-3f64.to_bits() + 1) - 1e-3)
            } else {
                a.signum() == b.signum() && a.to_bits().abs_diff(b.to_bits()) <= 2
            }
        };
        let mut angles: Vec<f64> = (-200_000..=200_000).map(|k| k as f64 * 1.23e-4).collect();
        for k in -8..=8 {
            let edge = k as f64 * std::f64::consts::FRAC_PI_4;
            angles.extend([
                edge,
                edge * (1.0 + f64::EPSILON),
                edge * (1.0 - f64::EPSILON),
            ]);
        }
        angles.extend([0.0, -0.0, 1e-300, -1e-12, 99_999.9, -1e5, 1.5e5, 1e300]);
        for &a in &angles {
            let ((s, c), (ls, lc)) = (sin_cos(a), a.sin_cos());
            assert!(
                close(s, ls) && close(c, lc),
                "{a}: ({s}, {c}) against ({ls}, {lc})"
            );
        }
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        for a in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(a);
            assert!(s.is_nan() && c.is_nan(), "{a}");
        }
    }

    #[test]
    fn quaternion_round_trip() {
        for &a in &[0.0, 0.5, -2.0, 3.0, -3.1] {
            let [x, y, z, w] = quaternion_from_yaw(a);
            assert!((yaw_from_quaternion(x, y, z, w) - a).abs() < 1e-12);
        }
    }

    #[test]
    fn composition_follows_frame_names() {
        let map_from_odom = pose(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let odom_from_base = pose(1.0, 0.0, 0.0);
        let map_from_base = map_from_odom * odom_from_base;
        assert!((map_from_base.translation.x - 1.0).abs() < 1e-12);
        assert!((map_from_base.translation.y - 3.0).abs() < 1e-12);
        assert!((wrap_angle(7.0) - (7.0 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
        for a in [
            7.0,
            -7.0,
            3.2,
            -3.2,
            std::f64::consts::PI,
            -std::f64::consts::PI,
            0.3,
        ] {
            assert!((wrap(a) - wrap_angle(a)).abs() < 1e-12, "wrap({a})");
        }
        assert_eq!(wrap(0.3), 0.3, "an angle inside is returned as it is");
    }
}
