//! Trajectories of a posefix output as text for evo and other tools: TUM, KITTI or CSV, of the
//! corrected poses, the odometry alone or the ground truth. Pure: a read-back [`RunLog`] in,
//! text out (`posefix export` reads the file and writes the text).
//!
//! - **TUM** (evo's `tum`): `stamp x y z qx qy qz qw` per line, the stamp in seconds with nine
//!   decimals, z 0, the heading as a rotation about z.
//! - **KITTI** (evo's `kitti`): the 3×4 matrix `[R | t]` row by row, twelve numbers per line, no
//!   stamps.
//! - **CSV**: a header `stamp_ns,x,y,yaw` and a line per pose (the heading empty for a truth
//!   without one).
//!
//! Numbers are written as Rust prints an `f64` (the shortest text that reads back to the same
//! value), so a reader gets exactly the values of the file. A truth without a heading
//! (PointStamped) is written with the identity rotation in TUM and KITTI.

use crate::eval::{odometry_of, RunLog};
use std::fmt::Write as _;

/// A text format of trajectories.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Tum,
    Kitti,
    Csv,
}

/// Which trajectory of a posefix output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    /// The corrected poses (`/posefix/pose`, or the topic asked for).
    Corrected,
    /// The odometry alone (`/posefix/odometry`; recovered from `/tf` and `/posefix/alignment`
    /// in outputs of a posefix before that channel).
    Odometry,
    /// The ground truth, sorted by stamp.
    Truth,
}

impl crate::config::Choice for Format {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (Format::Tum, "tum", "stamp x y z qx qy qz qw (evo's tum)"),
        (
            Format::Kitti,
            "kitti",
            "3x4 pose matrix per line, no stamps (evo's kitti)",
        ),
        (Format::Csv, "csv", "stamp_ns,x,y,yaw with a header"),
    ];
}

impl crate::config::Choice for Which {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (Which::Corrected, "corrected", "the corrected poses"),
        (
            Which::Odometry,
            "odometry",
            "the odometry alone, in the map frame",
        ),
        (Which::Truth, "truth", "the ground truth"),
    ];
}

/// One pose of an exported trajectory: stamp (ns), position (m), heading (rad) when known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExportPose {
    pub stamp: u64,
    pub x: f64,
    pub y: f64,
    pub yaw: Option<f64>,
}

/// Why a trajectory cannot be exported.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ExportError {
    #[error("{name}: no ground truth on {topic}; name the topic with --truth TOPIC")]
    NoTruth { name: String, topic: String },
    #[error("{name}: no odometry: neither /posefix/odometry nor the /tf and /posefix/alignment to recover it from")]
    NoOdometry { name: String },
}

/// The trajectory `which` of a read-back run.
pub fn trajectory(log: &RunLog, which: Which) -> Result<Vec<ExportPose>, ExportError> {
    let of = |p: &crate::eval::TimedPose| ExportPose {
        stamp: p.stamp,
        x: p.pose.translation.x,
        y: p.pose.translation.y,
        yaw: Some(crate::core::geometry::yaw(&p.pose)),
    };
    match which {
        Which::Corrected => Ok(log.poses.iter().map(of).collect()),
        Which::Odometry if !log.odometry.is_empty() => Ok(log.odometry.iter().map(of).collect()),
        Which::Odometry => odometry_of(log)
            .map(|o| o.iter().map(of).collect())
            .ok_or_else(|| ExportError::NoOdometry {
                name: log.name.clone(),
            }),
        Which::Truth => {
            if log.truth.is_empty() {
                return Err(ExportError::NoTruth {
                    name: log.name.clone(),
                    topic: log.truth_topic.clone(),
                });
            }
            let mut truth: Vec<ExportPose> = log
                .truth
                .iter()
                .map(|t| ExportPose {
                    stamp: t.stamp,
                    x: t.position.x,
                    y: t.position.y,
                    yaw: t.yaw,
                })
                .collect();
            truth.sort_by_key(|t| t.stamp);
            Ok(truth)
        }
    }
}

/// The trajectory as text in `format`.
pub fn render(format: Format, poses: &[ExportPose]) -> String {
    let mut s = String::with_capacity(poses.len() * 80 + 32);
    if format == Format::Csv {
        s.push_str("stamp_ns,x,y,yaw\n");
    }
    for p in poses {
        let yaw = p.yaw.unwrap_or(0.0);
        let _ = match format {
            Format::Tum => {
                let (qz, qw) = ((yaw / 2.0).sin(), (yaw / 2.0).cos());
                writeln!(
                    s,
                    "{}.{:09} {} {} 0 0 0 {qz} {qw}",
                    p.stamp / 1_000_000_000,
                    p.stamp % 1_000_000_000,
                    p.x,
                    p.y
                )
            }
            Format::Kitti => {
                let (sin, cos) = yaw.sin_cos();
                writeln!(s, "{cos} {} 0 {} {sin} {cos} 0 {} 0 0 1 0", -sin, p.x, p.y)
            }
            Format::Csv => match p.yaw {
                Some(yaw) => writeln!(s, "{},{},{},{yaw}", p.stamp, p.x, p.y),
                None => writeln!(s, "{},{},{},", p.stamp, p.x, p.y),
            },
        };
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::geometry::{pose, Point};
    use crate::eval::{TimedPose, TruthPose};

    fn poses() -> Vec<ExportPose> {
        vec![
            ExportPose {
                stamp: 1_700_000_000_013_000_000,
                x: 1.5,
                y: -0.25,
                yaw: Some(std::f64::consts::FRAC_PI_2),
            },
            ExportPose {
                stamp: 5,
                x: 0.1,
                y: 0.2,
                yaw: None,
            },
        ]
    }

    #[test]
    fn tum_has_seconds_position_and_quaternion() {
        let text = render(Format::Tum, &poses());
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2);
        let f: Vec<f64> = lines[0].split(' ').map(|v| v.parse().unwrap()).collect();
        assert!(lines[0].starts_with("1700000000.013000000 1.5 -0.25 0 0 0 "));
        assert_eq!(f.len(), 8);
        assert!((f[6] - 0.5f64.sqrt()).abs() < 1e-15 && (f[7] - 0.5f64.sqrt()).abs() < 1e-15);
        // no heading: the identity rotation
        assert_eq!(lines[1], "0.000000005 0.1 0.2 0 0 0 0 1");
    }

    #[test]
    fn kitti_is_a_rotation_and_the_position() {
        let text = render(Format::Kitti, &poses()[..1]);
        let f: Vec<f64> = text
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(f.len(), 12);
        let (c, s) = (f[0], f[4]);
        assert!((c * c + s * s - 1.0).abs() < 1e-15);
        assert!((s - 1.0).abs() < 1e-15, "{text}");
        assert_eq!((f[1], f[5]), (-s, c));
        assert_eq!((f[3], f[7], f[11]), (1.5, -0.25, 0.0));
        assert_eq!(f[10], 1.0);
    }

    #[test]
    fn csv_has_a_header_and_an_empty_heading_when_unknown() {
        let text = render(Format::Csv, &poses());
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "stamp_ns,x,y,yaw");
        assert!(lines[1].starts_with("1700000000013000000,1.5,-0.25,1.57079632679"));
        assert_eq!(lines[2], "5,0.1,0.2,");
    }

    #[test]
    fn the_trajectories_of_a_run() {
        let at = |stamp: u64, x: f64| TimedPose {
            stamp,
            pose: pose(x, 0.0, 0.0),
        };
        let mut log = RunLog {
            name: "out.mcap".into(),
            truth_topic: "/ground_truth".into(),
            poses: vec![at(1, 1.0), at(2, 2.0)],
            odometry: vec![at(1, 1.5), at(2, 2.5)],
            ..RunLog::default()
        };
        let xs = |w| -> Vec<f64> { trajectory(&log, w).unwrap().iter().map(|p| p.x).collect() };
        assert_eq!(xs(Which::Corrected), [1.0, 2.0]);
        assert_eq!(xs(Which::Odometry), [1.5, 2.5]);
        assert!(matches!(
            trajectory(&log, Which::Truth),
            Err(ExportError::NoTruth { .. })
        ));
        log.truth = [3u64, 1]
            .iter()
            .map(|&stamp| TruthPose {
                stamp,
                position: Point::new(stamp as f64, 0.0),
                yaw: None,
            })
            .collect();
        let truth = trajectory(&log, Which::Truth).unwrap();
        assert_eq!(
            truth.iter().map(|t| t.stamp).collect::<Vec<_>>(),
            [1, 3],
            "sorted by stamp"
        );
        assert_eq!(truth[0].yaw, None);
        // an older output: recovered from /tf and the alignments, here missing
        log.odometry.clear();
        assert!(matches!(
            trajectory(&log, Which::Odometry),
            Err(ExportError::NoOdometry { .. })
        ));
    }
}
