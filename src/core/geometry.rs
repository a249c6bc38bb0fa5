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
