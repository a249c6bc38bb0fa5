//! Odometry: the lecture's differential-drive motion model from wheel encoders, and the
//! odometry track that gives the odom-frame pose at any scan stamp by interpolation.

use crate::core::geometry::{pose, wrap_angle, Pose2};

/// A differential-drive robot, SI units. The tracked pose is the scanner's, `scanner_offset`
/// ahead of the axle centre, as in the lecture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffDrive {
    /// Travel per radian of wheel rotation, metres.
    pub wheel_radius: f64,
    /// Distance between the wheels, metres.
    pub wheel_base: f64,
    /// Distance from the axle centre forward to the tracked frame (the scanner), metres.
    pub scanner_offset: f64,
}

impl DiffDrive {
    /// The motion of the tracked frame, in its own frame, for wheel rotations `left` and
    /// `right` (radians): back to the axle, along the arc, forward to the scanner.
    pub fn increment(&self, left: f64, right: f64) -> Pose2 {
        let l = left * self.wheel_radius;
        let r = right * self.wheel_radius;
        let alpha = (r - l) / self.wheel_base;
        let ds = (l + r) / 2.0;
        let (dx, dy) = if left == right {
            (ds, 0.0)
        } else {
            let radius = ds / alpha;
            (
                radius * alpha.sin(),
                radius * 2.0 * (alpha / 2.0).sin().powi(2),
            )
        };
        let axle_from_scanner = pose(self.scanner_offset, 0.0, 0.0);
        axle_from_scanner.inverse() * pose(dx, dy, alpha) * axle_from_scanner
    }
}

/// One wheel-encoder reading: absolute wheel angles in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSample {
    pub stamp: u64,
    pub left: f64,
    pub right: f64,
}

/// Integrates wheel readings (sorted by stamp) into odom-frame poses of the tracked frame. The
/// first reading is the odom origin; each next one moves by the increment since the previous.
pub fn integrate_wheels(samples: &[WheelSample], robot: &DiffDrive) -> Vec<OdomSample> {
    let mut out = Vec::with_capacity(samples.len());
    let mut odom_from_sensor = Pose2::identity();
    let mut prev: Option<&WheelSample> = None;
    for s in samples {
        if let Some(p) = prev {
            odom_from_sensor *= robot.increment(s.left - p.left, s.right - p.right);
        }
        out.push(OdomSample {
            stamp: s.stamp,
            odom_from_child: odom_from_sensor,
        });
        prev = Some(s);
    }
    out
}

/// The odom-frame pose of the odometry's child frame at a stamp (nanoseconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomSample {
    pub stamp: u64,
    pub odom_from_child: Pose2,
}

/// Why the track has no pose at a stamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OdomMiss {
    /// Before the first or after the last sample.
    OutOfRange,
    /// Between two samples further apart than the allowed gap.
    Gap,
}

/// Where a stamp falls among samples sorted by stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bracket {
    /// At sample `i` (the last of several with the stamp).
    At(usize),
    /// A fraction `f` of the way from sample `i` to sample `i + 1`.
    Between(usize, f64),
}

/// The rule every lookup by stamp follows: exact at a sample, else between the two samples
/// around the stamp if they are at most `max_gap` ns apart. `stamp_of(i)` is the stamp of
/// sample `i` of `n`, in order.
pub fn bracket(
    n: usize,
    stamp_of: impl Fn(usize) -> u64,
    stamp: u64,
    max_gap: u64,
) -> Result<Bracket, OdomMiss> {
    // the first sample with a stamp > `stamp`
    let (mut after, mut end) = (0, n);
    while after < end {
        let mid = after + (end - after) / 2;
        if stamp_of(mid) <= stamp {
            after = mid + 1;
        } else {
            end = mid;
        }
    }
    let before = after.checked_sub(1).ok_or(OdomMiss::OutOfRange)?;
    let t0 = stamp_of(before);
    if t0 == stamp {
        return Ok(Bracket::At(before));
    }
    if after == n {
        return Err(OdomMiss::OutOfRange);
    }
    let t1 = stamp_of(after);
    if t1 - t0 > max_gap {
        return Err(OdomMiss::Gap);
    }
    Ok(Bracket::Between(
        before,
        (stamp - t0) as f64 / (t1 - t0) as f64,
    ))
}

/// The pose at `stamp` among `samples` sorted by stamp ([`bracket`]): position linear and
/// heading on the shortest arc between the two samples around it.
pub fn pose_at(samples: &[OdomSample], stamp: u64, max_gap: u64) -> Result<Pose2, OdomMiss> {
    match bracket(samples.len(), |i| samples[i].stamp, stamp, max_gap)? {
        Bracket::At(i) => Ok(samples[i].odom_from_child),
        Bracket::Between(i, f) => {
            let (a, b) = (&samples[i].odom_from_child, &samples[i + 1].odom_from_child);
            let p = a.translation.vector.lerp(&b.translation.vector, f);
            let a_yaw = a.rotation.angle();
            let turn = wrap_angle(b.rotation.angle() - a_yaw);
            Ok(pose(p.x, p.y, a_yaw + f * turn))
        }
    }
}

/// Odometry samples sorted by stamp, looked up by interpolation.
#[derive(Debug, Clone, Default)]
pub struct OdomTrack {
    samples: Vec<OdomSample>,
}

impl OdomTrack {
    /// Sorts the samples by stamp (stable: equal stamps keep their order; the last one wins).
    pub fn new(mut samples: Vec<OdomSample>) -> Self {
        samples.sort_by_key(|s| s.stamp);
        OdomTrack { samples }
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    pub fn first(&self) -> Option<&OdomSample> {
        self.samples.first()
    }

    /// The pose at `stamp`, as [`pose_at`] finds it.
    pub fn at(&self, stamp: u64, max_gap: u64) -> Result<Pose2, OdomMiss> {
        pose_at(&self.samples, stamp, max_gap)
    }

    /// Like [`Self::at`], but clamped to the first and last sample: for placing an initial pose.
    pub fn at_clamped(&self, stamp: u64) -> Option<Pose2> {
        let first = self.samples.first()?;
        let last = self.samples.last()?;
        if stamp <= first.stamp {
            return Some(first.odom_from_child);
        }
        if stamp >= last.stamp {
            return Some(last.odom_from_child);
        }
        self.at(stamp, u64::MAX).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::geometry::yaw;

    fn robot() -> DiffDrive {
        DiffDrive {
            wheel_radius: 0.02,
            wheel_base: 0.15,
            scanner_offset: 0.03,
        }
    }

    #[test]
    fn straight_line() {
        let inc = robot().increment(10.0, 10.0);
        assert!((inc.translation.x - 0.2).abs() < 1e-12);
        assert!(inc.translation.y.abs() < 1e-12 && yaw(&inc).abs() < 1e-12);
    }

    #[test]
    fn turning_on_the_spot_swings_the_scanner() {
        // wheels opposite: the axle centre stays, the scanner moves on a circle of 30 mm
        let r = robot();
        let quarter = std::f64::consts::FRAC_PI_2 * r.wheel_base / 2.0 / r.wheel_radius;
        let inc = r.increment(-quarter, quarter);
        assert!((yaw(&inc) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((inc.translation.x - -0.03).abs() < 1e-12, "{inc}");
        assert!((inc.translation.y - 0.03).abs() < 1e-12, "{inc}");
    }

    #[test]
    fn arc_matches_the_lecture_centre_construction() {
        // the lecture: R = l/alpha, centre at (R + w/2) to the left, rotate around it
        let r = DiffDrive {
            scanner_offset: 0.0,
            ..robot()
        };
        let (left, right) = (3.0, 4.0);
        let (l, rr) = (left * r.wheel_radius, right * r.wheel_radius);
        let alpha = (rr - l) / r.wheel_base;
        let big_r = l / alpha + r.wheel_base / 2.0;
        let (x, y) = (big_r * alpha.sin(), big_r - big_r * alpha.cos());
        let inc = r.increment(left, right);
        assert!((inc.translation.x - x).abs() < 1e-12 && (inc.translation.y - y).abs() < 1e-12);
    }

    #[test]
    fn integration_starts_at_the_origin() {
        let s = |stamp, l, r| WheelSample {
            stamp,
            left: l,
            right: r,
        };
        let poses = integrate_wheels(
            &[s(0, 5.0, 5.0), s(10, 6.0, 6.0), s(20, 7.0, 7.0)],
            &robot(),
        );
        assert_eq!(poses[0].odom_from_child, Pose2::identity());
        assert!((poses[2].odom_from_child.translation.x - 0.04).abs() < 1e-12);
    }

    #[test]
    fn interpolation_and_misses() {
        let track = OdomTrack::new(vec![
            OdomSample {
                stamp: 200,
                odom_from_child: pose(2.0, 0.0, -3.0),
            },
            OdomSample {
                stamp: 100,
                odom_from_child: pose(0.0, 0.0, 3.0),
            },
            OdomSample {
                stamp: 1000,
                odom_from_child: pose(9.0, 0.0, 0.0),
            },
        ]);
        assert_eq!(track.at(100, 50), Ok(pose(0.0, 0.0, 3.0)));
        let mid = track.at(150, 500).unwrap();
        assert!((mid.translation.x - 1.0).abs() < 1e-12);
        // 3.0 → -3.0 the short way round passes through pi
        assert!(
            (yaw(&mid).abs() - std::f64::consts::PI).abs() < 1e-9,
            "{}",
            yaw(&mid)
        );
        assert_eq!(track.at(99, 500), Err(OdomMiss::OutOfRange));
        assert_eq!(track.at(1001, 500), Err(OdomMiss::OutOfRange));
        assert_eq!(track.at(500, 500), Err(OdomMiss::Gap));
        assert_eq!(track.at(1000, 1), Ok(pose(9.0, 0.0, 0.0)));
        assert_eq!(track.at_clamped(0), Some(pose(0.0, 0.0, 3.0)));
    }

    /// A quarter of the way from sample A to sample B is A + (B - A) / 4, in position and in
    /// heading: the fraction counts from the earlier sample (the midpoint of
    /// `interpolation_and_misses` is the same from either end).
    #[test]
    fn interpolation_at_a_quarter_counts_from_the_earlier_sample() {
        let track = OdomTrack::new(vec![
            OdomSample {
                stamp: 1_000,
                odom_from_child: pose(1.0, 2.0, 0.2),
            },
            OdomSample {
                stamp: 1_400,
                odom_from_child: pose(3.0, -2.0, 1.0),
            },
        ]);
        let q = track.at(1_100, 1_000).unwrap();
        assert!((q.translation.x - 1.5).abs() < 1e-12, "{q}");
        assert!((q.translation.y - 1.0).abs() < 1e-12, "{q}");
        assert!((yaw(&q) - 0.4).abs() < 1e-12, "{}", yaw(&q));
        // three quarters: the other end
        let q = track.at(1_300, 1_000).unwrap();
        assert!((q.translation.x - 2.5).abs() < 1e-12, "{q}");
        assert!((q.translation.y - -1.0).abs() < 1e-12, "{q}");
        assert!((yaw(&q) - 0.8).abs() < 1e-12, "{}", yaw(&q));
    }

    /// Across ±π the heading turns the short way (0.4 rad from 3.0 to -2.883...), a quarter of
    /// it from the earlier sample; the long way round (or the fraction counted from the later
    /// sample) gives another heading.
    #[test]
    fn interpolated_heading_takes_the_short_arc_across_pi_at_a_quarter() {
        use std::f64::consts::PI;
        let (from, turn) = (3.0, 0.4);
        let to = wrap_angle(from + turn); // -2.883...: past pi
        assert!(to < 0.0);
        let track = OdomTrack::new(vec![
            OdomSample {
                stamp: 0,
                odom_from_child: pose(0.0, 0.0, from),
            },
            OdomSample {
                stamp: 8,
                odom_from_child: pose(-4.0, 8.0, to),
            },
        ]);
        let q = track.at(2, 100).unwrap();
        let expected = from + turn / 4.0; // 3.1, still below pi
        assert!(expected < PI);
        assert!(
            wrap_angle(yaw(&q) - expected).abs() < 1e-9,
            "heading {} expected {expected}",
            yaw(&q)
        );
        assert!((q.translation.x - -1.0).abs() < 1e-12, "{q}");
        assert!((q.translation.y - 2.0).abs() < 1e-12, "{q}");
        // three quarters: past pi, so negative
        let q = track.at(6, 100).unwrap();
        let expected = wrap_angle(from + 3.0 * turn / 4.0); // 3.3 - 2 pi
        assert!(
            wrap_angle(yaw(&q) - expected).abs() < 1e-9,
            "heading {} expected {expected}",
            yaw(&q)
        );
    }
}
