//! Alignment of the scans the stream releases: in track mode the one fold ([`Tracker::step`],
//! each correction carried into the next scan), in estimate mode every scan from its odometry
//! alone, in parallel on the run's pool. The results are in the scans' order either way.

use crate::config::{CylinderOffset, Method, Mode, RunConfig};
use crate::core::correct::{AlignParams, Points, ScanInput, Tracker};
use crate::core::filter::Belief;
use crate::core::geometry::{Point, Pose2};
use crate::core::model::Observation;
use crate::core::model::{Record, RobustRecord, ScanOutcome, ScanResult};
use crate::core::odometry::OdomMiss;
use crate::core::robust::{
    OffsetEstimate, RobustMap, RobustScan, RobustStep, RobustTracker, Track,
};
use crate::core::smooth::FixedLag;
use crate::core::stream::{Ready, Stream};
use rayon::prelude::*;

/// Scans aligned per parallel batch in estimate mode.
const ESTIMATE_BATCH: usize = 256;

/// The alignment's state: the fold, started with the first scans.
pub(super) struct Aligner {
    tracker: Option<Tracker>,
    /// The robust method's fold and its view of the map, made at the first scan.
    robust: Option<(RobustTracker, RobustMap)>,
    /// The robust method's smoother, holding the scans of its lag.
    smoother: Option<FixedLag<Pending>>,
    /// map→odom at the start (the initial pose's).
    initial_map_from_odom: Pose2,
}

impl Aligner {
    pub(super) fn new() -> Aligner {
        Aligner {
            tracker: None,
            robust: None,
            smoother: None,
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

    /// Aligns released scans, each with the pose of its laser in the odometry's child frame,
    /// against the landmarks and their diameters (0 where unknown); `end` at the end of the
    /// log.
    pub(super) fn align(
        &mut self,
        ready: Vec<(Ready, Pose2)>,
        (landmarks, diameters): (&[Point], &[f64]),
        stream: &Stream,
        config: &RunConfig,
        pool: &rayon::ThreadPool,
        end: bool,
    ) -> Vec<ScanResult> {
        if self.tracker.is_none() {
            self.start(stream, config);
        }
        if config.method == Method::Robust {
            return self.align_robust(ready, landmarks, diameters, config, end);
        }
        let params = config.align_params();
        let start = self.initial_map_from_odom;
        let outcomes: Vec<Option<Record>> = match config.mode {
            Mode::Track => {
                let tracker = self.tracker.as_mut().expect("started");
                fold_lecture(tracker, &ready, landmarks, &params)
            }
            Mode::Estimate => pool.install(|| {
                ready
                    .par_iter()
                    .with_min_len(ESTIMATE_BATCH / 8)
                    .map(|r| {
                        let cyl = cylinders(r);
                        let scan = input(r, &cyl)?;
                        Some(Record::Corrected(crate::core::correct::correct_scan(
                            &start, &scan, landmarks, &params,
                        )))
                    })
                    .collect()
            }),
        };
        ready
            .into_iter()
            .zip(outcomes)
            .map(|((r, _), record)| {
                let outcome = match (record, r.odom_from_child) {
                    (Some(record), Ok(odom_from_child)) => ScanOutcome::Aligned {
                        record,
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

    /// The robust method: the one fold of [`RobustTracker::step`] over the scans, each pose
    /// then smoothed with the `smoothing_lag` scans after it (so the results come that many
    /// scans late; `end` flushes the rest).
    fn align_robust(
        &mut self,
        ready: Vec<(Ready, Pose2)>,
        landmarks: &[Point],
        diameters: &[f64],
        config: &RunConfig,
        end: bool,
    ) -> Vec<ScanResult> {
        let start = self.initial_map_from_odom;
        let smoother = self
            .smoother
            .get_or_insert_with(|| FixedLag::new(config.smoothing_lag));
        // the smoother lets scans go a block of up to lag + 1 at a time
        let mut out = Vec::with_capacity(ready.len() + config.smoothing_lag.min(1024) + 1);
        let fold = Fold {
            robust: &mut self.robust,
            smoother,
            map: (landmarks, diameters),
            config,
            start,
        };
        fold_robust(fold, ready, &mut out);
        if end {
            smoother.finish(|b, p| out.push(p.result(b, &start)));
        }
        out
    }

    /// Whether the smoother's window holds scans not yet given out.
    pub(super) fn holds_scans(&self) -> bool {
        self.smoother.as_ref().is_some_and(|s| !s.is_empty())
    }

    /// The odometry's distance scale the robust method learnt, when it ran.
    pub(super) fn odometry_scale(&self) -> Option<f64> {
        self.robust.as_ref()?.0.odometry_scale()
    }

    /// The robust method's cylinder offsets at the end (per diameter class: diameter,
    /// offset, samples), when it ran.
    pub(super) fn offsets(&self) -> Option<Vec<(f64, f64, u64)>> {
        let (t, map) = self.robust.as_ref()?;
        Some(
            map.class_diameter
                .iter()
                .zip(t.offset.classes())
                .map(|(&d, (o, n))| (d, o, n))
                .collect(),
        )
    }
}

/// A released scan as the lecture's method takes it (none without odometry), its cylinders in
/// `cyl`.
#[inline(always)]
fn input<'c>((r, child_from_laser): &(Ready, Pose2), cyl: &'c Points) -> Option<ScanInput<'c>> {
    r.odom_from_child.ok().map(|odom_from_child| ScanInput {
        odom_from_child,
        child_from_laser: *child_from_laser,
        cyl_laser: cyl,
    })
}

/// A released scan's cylinder centres in the laser frame.
#[inline(always)]
fn cylinders((r, _): &(Ready, Pose2)) -> Points {
    r.observation
        .cylinders
        .iter()
        .map(|c| c.cyl_laser)
        .collect()
}

/// The lecture's fold in track mode ([`Tracker::step`], each correction carried into the next
/// scan): a record for each scan with odometry. Compiled for AVX2 as well, as the robust fold
/// is ([`fold_robust`]); the same results.
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn fold_lecture(
    tracker: &mut Tracker,
    ready: &[(Ready, Pose2)],
    landmarks: &[Point],
    params: &AlignParams,
) -> Vec<Option<Record>> {
    ready
        .iter()
        .map(|r| {
            let cyl = cylinders(r);
            input(r, &cyl).map(|scan| Record::Corrected(tracker.step(&scan, landmarks, params)))
        })
        .collect()
}

/// What the robust fold works on: the tracker and its map (made at the first scan with
/// odometry), the smoother, and what starts the tracker.
struct Fold<'a> {
    robust: &'a mut Option<(RobustTracker, RobustMap)>,
    smoother: &'a mut FixedLag<Pending>,
    map: (&'a [Point], &'a [f64]),
    config: &'a RunConfig,
    start: Pose2,
}

/// The robust fold over released scans, [`RobustTracker::step`] and the smoother, their
/// results into `out`. Compiled for AVX2 as well and chosen at run time: the step's and the
/// smoother's many small products take fewer instructions there (the same results: no
/// contraction into fused multiply-adds).
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn fold_robust<'a>(f: Fold<'a>, ready: Vec<(Ready, Pose2)>, out: &mut Vec<ScanResult>) {
    let Fold {
        robust,
        smoother,
        map: (landmarks, diameters),
        config,
        start,
    } = f;
    for (r, child_from_laser) in ready {
        let observation = r.observation;
        let (filter, aligned) = match r.odom_from_child {
            Err(miss) => (None, Err(miss)),
            Ok(odom_from_child) => {
                let (tracker, map) = robust.get_or_insert_with(|| {
                    let map = RobustMap::new(landmarks, diameters);
                    let offset = offset_estimate(&map, config.cylinder_offset);
                    let tracker =
                        RobustTracker::new(start * odom_from_child, offset, config.robust_params());
                    (tracker, map)
                });
                let cyl: Points = observation.cylinders.iter().map(|c| c.cyl_laser).collect();
                let scan = RobustScan {
                    odom_from_child,
                    child_from_laser,
                    cyl_laser: &cyl,
                };
                let (step, filter) = tracker.step(&scan, map);
                let aligned = Aligned {
                    step,
                    odom_from_child,
                    child_from_laser,
                };
                (Some(filter), Ok(aligned))
            }
        };
        let pending = Pending {
            observation,
            aligned,
        };
        smoother.push(filter, pending, |b, p| out.push(p.result(b, &start)));
    }
}

/// A scan inside the smoother's window: aligned, or without odometry.
struct Pending {
    observation: Observation,
    aligned: Result<Aligned, OdomMiss>,
}

/// The robust method's step of a scan, with the poses its result is written with.
struct Aligned {
    step: RobustStep,
    odom_from_child: Pose2,
    child_from_laser: Pose2,
}

impl Pending {
    /// The scan's result, with the smoothed belief where it has one.
    fn result(self, smoothed: Option<Belief>, start: &Pose2) -> ScanResult {
        let Pending {
            observation,
            aligned,
        } = self;
        let outcome = match aligned {
            Err(miss) => ScanOutcome::NoOdometry(miss),
            Ok(Aligned {
                mut step,
                odom_from_child,
                child_from_laser,
            }) => {
                // a lost pose keeps the covariance that says how little is known
                if let (Some(b), false) = (smoothed, step.track == Track::Lost) {
                    step.belief = b;
                }
                // its record is made where it is encoded (a worker)
                let record = Record::Robust(RobustRecord {
                    step,
                    odom_from_child,
                    child_from_laser,
                });
                ScanOutcome::Aligned {
                    record,
                    odometry: start * odom_from_child,
                }
            }
        };
        ScanResult {
            observation,
            outcome,
        }
    }
}

/// The starting offsets: fixed, or per diameter class the map's radius (the lecture's 0.09
/// where the map gives no diameter).
fn offset_estimate(map: &RobustMap, offset: CylinderOffset) -> OffsetEstimate {
    let detector = offset.detector();
    match offset {
        CylinderOffset::Fixed(v) => {
            OffsetEstimate::new(vec![v; map.class_diameter.len()], detector, false)
        }
        CylinderOffset::Auto => OffsetEstimate::new(
            map.class_diameter
                .iter()
                .map(|&d| if d > 0.0 { d / 2.0 } else { detector })
                .collect(),
            detector,
            true,
        ),
    }
}
