//! Alignment of the scans the stream releases: in track mode the one fold ([`Tracker::step`],
//! each correction carried into the next scan), in estimate mode every scan from its odometry
//! alone, in parallel on the run's pool. The results are in the scans' order either way.

use crate::config::{Mode, RunConfig};
use crate::core::correct::{Corrected, Points, ScanInput, Tracker};
use crate::core::geometry::{Point, Pose2};
use crate::core::model::{ScanOutcome, ScanResult};
use crate::core::stream::{Ready, Stream};
use rayon::prelude::*;

/// Scans aligned per parallel batch in estimate mode.
const ESTIMATE_BATCH: usize = 256;

/// The alignment's state: the fold, started with the first scans.
pub(super) struct Aligner {
    tracker: Option<Tracker>,
    /// map→odom at the start (the initial pose's).
    initial_map_from_odom: Pose2,
}

impl Aligner {
    pub(super) fn new() -> Aligner {
        Aligner {
            tracker: None,
            initial_map_from_odom: Pose2::identity(),
        }
    }

    /// Whether scans have been aligned (the start pose is then fixed).
    pub(super) fn started(&self) -> bool {
        self.tracker.is_some()
    }

    /// map→odom at the start: the given initial pose of the odometry's child frame, placed at
    /// the odometry pose of its stamp (the first odometry pose for `--initial-pose`).
    fn start(&mut self, stream: &Stream, config: &RunConfig) {
        let initial = stream.initial_pose();
        let (map_from_child, odom_from_child) = match (config.initial_pose, initial) {
            (Some([x, y, yaw]), _) => (crate::core::geometry::pose(x, y, yaw), stream.first_odom()),
            (None, Some(p)) => (p.pose, stream.odom_at_initial_pose()),
            (None, None) => (Pose2::identity(), None),
        };
        let map_from_odom = match (
            config.initial_pose.is_some() || initial.is_some(),
            odom_from_child,
        ) {
            (false, _) => Pose2::identity(),
            (true, o) => map_from_child * o.unwrap_or_else(Pose2::identity).inverse(),
        };
        self.initial_map_from_odom = map_from_odom;
        self.tracker = Some(Tracker { map_from_odom });
    }

    /// Aligns released scans, each with the pose of its laser in the odometry's child frame.
    pub(super) fn align(
        &mut self,
        ready: Vec<(Ready, Pose2)>,
        landmarks: &[Point],
        stream: &Stream,
        config: &RunConfig,
        pool: &rayon::ThreadPool,
    ) -> Vec<ScanResult> {
        if self.tracker.is_none() {
            self.start(stream, config);
        }
        let params = config.align_params();
        let start = self.initial_map_from_odom;
        fn input<'c>(
            (r, child_from_laser): &(Ready, Pose2),
            cyl: &'c Points,
        ) -> Option<ScanInput<'c>> {
            r.odom_from_child.ok().map(|odom_from_child| ScanInput {
                odom_from_child,
                child_from_laser: *child_from_laser,
                cyl_laser: cyl,
            })
        }
        let cylinders = |(r, _): &(Ready, Pose2)| -> Points {
            r.observation
                .cylinders
                .iter()
                .map(|c| c.cyl_laser)
                .collect()
        };
        let outcomes: Vec<Option<Corrected>> = match config.mode {
            Mode::Track => {
                let tracker = self.tracker.as_mut().expect("started");
                ready
                    .iter()
                    .map(|r| {
                        let cyl = cylinders(r);
                        input(r, &cyl).map(|scan| tracker.step(&scan, landmarks, &params))
                    })
                    .collect()
            }
            Mode::Estimate => pool.install(|| {
                ready
                    .par_iter()
                    .with_min_len(ESTIMATE_BATCH / 8)
                    .map(|r| {
                        let cyl = cylinders(r);
                        let scan = input(r, &cyl)?;
                        Some(crate::core::correct::correct_scan(
                            &start, &scan, landmarks, &params,
                        ))
                    })
                    .collect()
            }),
        };
        ready
            .into_iter()
            .zip(outcomes)
            .map(|((r, _), corrected)| {
                let outcome = match (corrected, r.odom_from_child) {
                    (Some(corrected), Ok(odom_from_child)) => ScanOutcome::Aligned {
                        corrected,
                        odometry: start * odom_from_child,
                    },
                    (None, Err(miss)) => ScanOutcome::NoOdometry(miss),
                    _ => unreachable!("aligned exactly when there is odometry"),
                };
                ScanResult {
                    observation: r.observation,
                    outcome,
                }
            })
            .collect()
    }
}
