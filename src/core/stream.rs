//! Lining scans up with odometry while the log streams by: a pure state machine fed in file
//! order, releasing each scan, in stamp order, with its odometry pose, as soon as nothing that
//! is still to come can change it.
//!
//! Messages may arrive out of order within a bounded window: a sample is final once the log
//! time read so far is more than `window` past its stamp. A scan is released when the final
//! odometry reaches past its stamp, or when the log has moved more than `window + max_gap`
//! past it (then nothing can close the gap: it is skipped), or at the end of the input.

use crate::core::geometry::Pose2;
use crate::core::model::{Observation, StampedPose, TruthSample};
use crate::core::odometry::{pose_at, DiffDrive, OdomMiss, OdomSample, OdomTrack, WheelSample};
use std::collections::{BTreeMap, VecDeque};

/// Samples waiting for the window to pass, then final, in stamp order.
///
/// Kept sorted by stamp, ties in arrival order. Logs mostly arrive in stamp order, so a sample
/// is nearly always appended at the back and finalized from the front: no allocation per
/// sample, unlike a tree.
#[derive(Debug)]
struct Finalizer<T> {
    waiting: VecDeque<(u64, T)>,
    /// Stamp of the newest final sample: anything older that arrives now is too late.
    final_until: Option<u64>,
    late: u64,
}

impl<T> Default for Finalizer<T> {
    fn default() -> Self {
        Finalizer {
            waiting: VecDeque::new(),
            final_until: None,
            late: 0,
        }
    }
}

impl<T> Finalizer<T> {
    fn push(&mut self, stamp: u64, value: T) {
        if self.final_until.is_some_and(|f| stamp < f) {
            self.late += 1;
            return;
        }
        match self.waiting.back() {
            Some(&(last, _)) if stamp < last => {
                // after every sample of the same stamp: ties keep their arrival order
                let at = self.waiting.partition_point(|&(s, _)| s <= stamp);
                self.waiting.insert(at, (stamp, value));
            }
            _ => self.waiting.push_back((stamp, value)),
        }
    }

    /// Moves out the samples with stamp <= `horizon`, in stamp order.
    fn finalize(&mut self, horizon: u64) -> impl Iterator<Item = (u64, T)> + '_ {
        let n = self.waiting.partition_point(|&(s, _)| s <= horizon);
        if n > 0 {
            self.final_until = Some(self.waiting[n - 1].0);
        }
        self.waiting.drain(..n)
    }

    fn first_stamp(&self) -> Option<u64> {
        self.waiting.front().map(|&(s, _)| s)
    }

    fn is_empty(&self) -> bool {
        self.waiting.is_empty() && self.final_until.is_none()
    }
}

/// Where the odometry comes from, in order of precedence. Decided once, when the first sample
/// of any source becomes final (the log has then moved a whole window past it, so every source
/// that starts with the log has shown up): the first of these that has samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OdomSource {
    /// Poses of the robot in the odom frame: nav_msgs/Odometry, foxglove.PoseInFrame(s).
    Poses,
    /// The odom→base transform of `/tf` (tf2_msgs/TFMessage, foxglove.FrameTransform(s)).
    Tf,
    /// Wheel encoders through the differential-drive model (tracks the scanner).
    Wheels,
}

/// Parameters of the lining up.
#[derive(Debug, Clone, Copy)]
pub struct StreamParams {
    /// Out-of-order window, nanoseconds.
    pub window: u64,
    /// Longest odometry gap a scan may fall into, nanoseconds.
    pub max_gap: u64,
    pub robot: DiffDrive,
}

/// A scan ready for alignment.
#[derive(Debug, Clone)]
pub struct Ready {
    pub observation: Observation,
    /// Odom-frame pose of the odometry's child frame at the scan's stamp, or why there is none.
    pub odom_from_child: Result<Pose2, OdomMiss>,
}

/// The state machine.
#[derive(Debug)]
pub struct Stream {
    params: StreamParams,
    scans: BTreeMap<(u64, usize), Observation>,
    odometry: Finalizer<Pose2>,
    tf_odometry: Finalizer<Pose2>,
    wheels: Finalizer<(f64, f64)>,
    truth: Finalizer<TruthSample>,
    source: Option<OdomSource>,
    /// Final odometry samples still needed (from the one at or before the last released scan).
    track: VecDeque<OdomSample>,
    last_wheel: Option<(u64, f64, f64)>,
    odom_from_wheels: Pose2,
    /// Every final odometry sample's stamp is <= this.
    track_until: Option<u64>,
    initial: Option<StampedPose>,
    /// Fixed at the first release, before any sample is dropped: the first final odometry
    /// pose, and the odometry pose at the initial pose's stamp (clamped to the samples).
    anchors: Option<(Option<Pose2>, Option<Pose2>)>,
    /// Log time read so far.
    horizon_log_time: u64,
    /// Truth samples made final, for the error figures.
    truth_final: Vec<TruthSample>,
    pub late_samples: u64,
}

impl Stream {
    pub fn new(params: StreamParams) -> Stream {
        Stream {
            params,
            scans: BTreeMap::new(),
            odometry: Finalizer::default(),
            tf_odometry: Finalizer::default(),
            wheels: Finalizer::default(),
            truth: Finalizer::default(),
            source: None,
            track: VecDeque::new(),
            last_wheel: None,
            odom_from_wheels: Pose2::identity(),
            track_until: None,
            initial: None,
            anchors: None,
            horizon_log_time: 0,
            truth_final: Vec::new(),
            late_samples: 0,
        }
    }

    /// Notes how far the log has been read (its log time), which makes samples final.
    pub fn advance(&mut self, log_time: u64) {
        self.horizon_log_time = self.horizon_log_time.max(log_time);
    }

    /// The latest log time seen: the log has been read up to here.
    pub fn horizon(&self) -> u64 {
        self.horizon_log_time
    }

    pub fn push_scan(&mut self, o: Observation) {
        self.scans.insert((o.stamp, o.ordinal), o);
    }

    pub fn push_odometry(&mut self, s: OdomSample) {
        self.odometry.push(s.stamp, s.odom_from_child);
    }

    /// An odom→base transform from `/tf`: used when there are no odometry poses.
    pub fn push_tf_odometry(&mut self, s: OdomSample) {
        self.tf_odometry.push(s.stamp, s.odom_from_child);
    }

    pub fn push_wheels(&mut self, w: WheelSample) {
        self.wheels.push(w.stamp, (w.left, w.right));
    }

    pub fn push_truth(&mut self, t: TruthSample) {
        self.truth.push(t.stamp, t);
    }

    /// The first initial pose counts; later ones are ignored.
    pub fn push_initial_pose(&mut self, p: StampedPose) {
        self.initial.get_or_insert(p);
    }

    pub fn initial_pose(&self) -> Option<StampedPose> {
        self.initial
    }

    /// Where the odometry comes from, once decided.
    pub fn odom_source(&self) -> Option<OdomSource> {
        self.source
    }

    /// The earliest stamp waiting in any odometry source.
    fn first_waiting(&self) -> Option<u64> {
        [
            self.odometry.first_stamp(),
            self.tf_odometry.first_stamp(),
            self.wheels.first_stamp(),
        ]
        .into_iter()
        .flatten()
        .min()
    }

    /// Moves final samples into the track.
    fn finalize(&mut self, horizon: u64) {
        let ripe = |stamp: u64| {
            horizon == u64::MAX || self.horizon_log_time >= stamp.saturating_add(self.params.window)
        };
        if self.source.is_none() && self.first_waiting().is_some_and(ripe) {
            self.source = if !self.odometry.is_empty() {
                Some(OdomSource::Poses)
            } else if !self.tf_odometry.is_empty() {
                Some(OdomSource::Tf)
            } else {
                Some(OdomSource::Wheels)
            };
        }
        match self.source {
            Some(source @ (OdomSource::Poses | OdomSource::Tf)) => {
                let samples = match source {
                    OdomSource::Poses => &mut self.odometry,
                    _ => &mut self.tf_odometry,
                };
                for (stamp, odom_from_child) in samples.finalize(horizon) {
                    self.track.push_back(OdomSample {
                        stamp,
                        odom_from_child,
                    });
                    self.track_until = Some(stamp);
                }
                // the other sources are not used: do not keep their samples
                if source == OdomSource::Poses {
                    self.tf_odometry = Finalizer::default();
                } else {
                    self.odometry = Finalizer::default();
                }
                self.wheels = Finalizer::default();
            }
            Some(OdomSource::Wheels) => {
                for (stamp, (l, r)) in self.wheels.finalize(horizon) {
                    if let Some((_, pl, pr)) = self.last_wheel {
                        self.odom_from_wheels *= self.params.robot.increment(l - pl, r - pr);
                    }
                    self.last_wheel = Some((stamp, l, r));
                    self.track.push_back(OdomSample {
                        stamp,
                        odom_from_child: self.odom_from_wheels,
                    });
                    self.track_until = Some(stamp);
                }
                self.odometry = Finalizer::default();
                self.tf_odometry = Finalizer::default();
            }
            None => {}
        }
        self.truth_final
            .extend(self.truth.finalize(horizon).map(|(_, t)| t));
        self.late_samples =
            self.odometry.late + self.tf_odometry.late + self.wheels.late + self.truth.late;
    }

    /// Releases, in stamp order, every scan nothing still to come can change; with `end`, all.
    pub fn release(&mut self, end: bool) -> Vec<Ready> {
        let horizon = if end {
            u64::MAX
        } else {
            self.horizon_log_time.saturating_sub(self.params.window)
        };
        self.finalize(horizon);
        if self.anchors.is_none() && !self.scans.is_empty() {
            let track = OdomTrack::new(self.track.iter().copied().collect());
            let at_initial = self.initial.and_then(|p| track.at_clamped(p.stamp));
            self.anchors = Some((track.first().map(|s| s.odom_from_child), at_initial));
        }
        // at most every scan held: no regrowth of a vector of large values
        let mut out = Vec::with_capacity(self.scans.len());
        while let Some((&(stamp, _), _)) = self.scans.first_key_value() {
            let covered = self.track_until.is_some_and(|t| t >= stamp);
            let hopeless = horizon >= stamp.saturating_add(self.params.max_gap);
            if !(end || (stamp <= horizon && (covered || hopeless))) {
                break;
            }
            let (_, observation) = self.scans.pop_first().expect("a first scan");
            let odom_from_child = self.lookup(stamp);
            out.push(Ready {
                observation,
                odom_from_child,
            });
        }
        out
    }

    /// The odometry pose at a stamp from the final track, then drops samples no later scan
    /// needs (scans are released in stamp order).
    fn lookup(&mut self, stamp: u64) -> Result<Pose2, OdomMiss> {
        // keep the last sample at or before the stamp and everything after it
        while self.track.len() >= 2 && self.track[1].stamp <= stamp {
            self.track.pop_front();
        }
        let around: smallvec::SmallVec<[OdomSample; 2]> =
            self.track.iter().take(2).copied().collect();
        pose_at(&around, stamp, self.params.max_gap)
    }

    /// The first odometry pose, as it was at the first release.
    pub fn first_odom(&self) -> Option<Pose2> {
        self.anchors.and_then(|(first, _)| first)
    }

    /// The odometry pose at the initial pose's stamp (clamped to the odometry), as it was at
    /// the first release.
    pub fn odom_at_initial_pose(&self) -> Option<Pose2> {
        self.anchors.and_then(|(_, at)| at)
    }

    /// The ground-truth samples made final since the last call, in stamp order (all that are
    /// left after `release(true)`).
    pub fn drain_truth(&mut self) -> std::vec::Drain<'_, TruthSample> {
        self.truth_final.drain(..)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::geometry::pose;

    const MS: u64 = 1_000_000;
    /// A differential drive with the lecture's dimensions.
    const ROBOT: DiffDrive = DiffDrive {
        wheel_radius: 0.02,
        wheel_base: 0.15,
        scanner_offset: 0.03,
    };

    fn stream() -> Stream {
        Stream::new(StreamParams {
            window: 100 * MS,
            max_gap: 500 * MS,
            robot: ROBOT,
        })
    }

    fn obs(ordinal: usize, stamp: u64) -> Observation {
        Observation {
            ordinal,
            log_time: stamp,
            publish_time: stamp,
            stamp,
            frame_id: "laser".into(),
            frame_from_laser: Pose2::identity(),
            cylinders: vec![],
        }
    }

    fn odom(stamp: u64, x: f64) -> OdomSample {
        OdomSample {
            stamp,
            odom_from_child: pose(x, 0.0, 0.0),
        }
    }

    #[test]
    fn a_scan_waits_for_the_odometry_after_it() {
        let mut s = stream();
        s.push_odometry(odom(0, 0.0));
        s.push_scan(obs(0, 50 * MS));
        s.advance(200 * MS);
        assert!(
            s.release(false).is_empty(),
            "no odometry after the scan yet"
        );
        s.push_odometry(odom(100 * MS, 1.0));
        s.advance(210 * MS);
        let r = s.release(false);
        assert_eq!(r.len(), 1);
        assert!((r[0].odom_from_child.unwrap().translation.x - 0.5).abs() < 1e-12);
    }

    #[test]
    fn out_of_order_within_the_window_is_sorted() {
        let mut s = stream();
        s.push_odometry(odom(100 * MS, 1.0));
        s.push_odometry(odom(0, 0.0)); // arrives late, but within the window
        s.push_scan(obs(1, 80 * MS));
        s.push_scan(obs(0, 20 * MS));
        s.advance(300 * MS);
        let r = s.release(false);
        assert_eq!(
            r.iter().map(|r| r.observation.ordinal).collect::<Vec<_>>(),
            vec![0, 1]
        );
        assert!((r[0].odom_from_child.unwrap().translation.x - 0.2).abs() < 1e-12);
        // a sample older than what is final is too late
        s.push_odometry(odom(10 * MS, 9.0));
        s.release(false);
        assert_eq!(s.late_samples, 1);
    }

    #[test]
    fn finalizer_sorts_by_stamp_and_keeps_ties_in_arrival_order() {
        let mut f = Finalizer::default();
        for (stamp, v) in [
            (10, 'a'),
            (30, 'b'),
            (20, 'c'),
            (10, 'd'),
            (30, 'e'),
            (5, 'f'),
        ] {
            f.push(stamp, v);
        }
        let first: Vec<_> = f.finalize(20).collect();
        assert_eq!(first, vec![(5, 'f'), (10, 'a'), (10, 'd'), (20, 'c')]);
        f.push(15, 'g'); // older than the newest final sample: too late
        f.push(25, 'h');
        assert_eq!(f.late, 1);
        let rest: Vec<_> = f.finalize(u64::MAX).collect();
        assert_eq!(rest, vec![(25, 'h'), (30, 'b'), (30, 'e')]);
        assert!(f.finalize(u64::MAX).next().is_none());
    }

    #[test]
    fn gaps_and_ends_are_decided() {
        let mut s = stream();
        s.push_odometry(odom(0, 0.0));
        s.push_scan(obs(0, 100 * MS));
        s.advance(2000 * MS);
        // nothing after the scan within max_gap + window: released as a miss
        let r = s.release(false);
        assert_eq!(r[0].odom_from_child, Err(OdomMiss::OutOfRange));
        s.push_odometry(odom(3000 * MS, 1.0));
        s.push_scan(obs(1, 2500 * MS));
        let r = s.release(true);
        assert_eq!(r[0].odom_from_child, Err(OdomMiss::Gap));
    }

    #[test]
    fn odometry_poses_beat_tf_and_wheels_even_when_they_come_later() {
        let mut s = stream();
        s.push_wheels(WheelSample {
            stamp: 0,
            left: 0.0,
            right: 0.0,
        });
        s.push_tf_odometry(odom(0, 5.0));
        s.advance(50 * MS);
        assert!(s.release(false).is_empty());
        assert_eq!(
            s.odom_source(),
            None,
            "not decided before a sample is final"
        );
        s.push_odometry(odom(10 * MS, 1.0));
        s.push_odometry(odom(200 * MS, 1.0));
        s.push_tf_odometry(odom(200 * MS, 5.0));
        s.push_scan(obs(0, 100 * MS));
        s.advance(400 * MS);
        let r = s.release(false);
        assert_eq!(s.odom_source(), Some(OdomSource::Poses));
        assert!((r[0].odom_from_child.unwrap().translation.x - 1.0).abs() < 1e-12);
    }

    #[test]
    fn tf_odometry_beats_wheels() {
        let mut s = stream();
        s.push_wheels(WheelSample {
            stamp: 0,
            left: 0.0,
            right: 0.0,
        });
        s.push_tf_odometry(odom(0, 2.0));
        s.push_tf_odometry(odom(100 * MS, 4.0));
        s.push_scan(obs(0, 50 * MS));
        let r = s.release(true);
        assert_eq!(s.odom_source(), Some(OdomSource::Tf));
        assert!((r[0].odom_from_child.unwrap().translation.x - 3.0).abs() < 1e-12);
    }

    #[test]
    fn wheels_are_integrated_in_stamp_order() {
        let mut s = stream();
        let w = |stamp, a| WheelSample {
            stamp,
            left: a,
            right: a,
        };
        s.push_wheels(w(0, 0.0));
        s.push_wheels(w(100 * MS, 10.0));
        s.push_scan(obs(0, 100 * MS));
        let r = s.release(true);
        let x = r[0].odom_from_child.unwrap().translation.x;
        assert!((x - 10.0 * ROBOT.wheel_radius).abs() < 1e-12);
    }
}
