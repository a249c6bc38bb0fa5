//! Evaluation of a trajectory against the ground truth, the way evo computes it: association by
//! stamp, the absolute pose error (APE) and the relative pose error (RPE) over a travelled
//! distance, with their statistics. Pure: values in, values out.
//!
//! - **Association**: every pose is matched with the truth sample of the nearest stamp, if it is
//!   at most `max_dt` away (evo's `associate`, offset 0). Poses without one are left out.
//! - **APE** without alignment (both trajectories are in the map frame already): the
//!   translation error `|t_est − t_ref|` and, when the truth has a heading (PoseStamped,
//!   Odometry), the heading error `|wrap(yaw_est − yaw_ref)|`.
//! - **RPE** over `delta` metres (evo's `--delta D --delta_unit m`, not all pairs): walking the
//!   associated truth positions from the first, a pair `(i, j)` closes when the truth's path
//!   length since `i` reaches `delta`, and the next pair starts at `j`. With a truth heading the
//!   error is evo's `E = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j)`: its translation length and rotation angle.
//!   With a position-only truth (PointStamped) the relative motion has no frame of its own, so
//!   the error is that of the displacement in the map frame, `|(p_j − p_i) − (q_j − q_i)|`.
//! - **Statistics** as numpy gives them: RMSE, mean, median (mean of the middle two), the
//!   population standard deviation, min, max.
//!
//! The odometry alone is recovered from posefix's own outputs, so it is exactly the baseline the
//! run used (whatever the odometry source, robot parameters, initial pose or mode): at every
//! aligned scan `odom_from_child = (map_from_odom)⁻¹ · map_from_child` from `/tf` and
//! `/posefix/pose`; the initial map→odom is the first scan's prediction (its pose with the
//! first transform undone, or the pose itself when it was not corrected) times the inverse of
//! its odometry pose; the odometry's map pose is that initial map→odom times the odometry pose.

use crate::core::correct::Status;
use crate::core::estimate::Similarity;
use crate::core::geometry::{pose, wrap_angle, yaw, Point, Pose2};
use crate::landmarks::LandmarkMap;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// A pose of a trajectory at a stamp (nanoseconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedPose {
    pub stamp: u64,
    pub pose: Pose2,
}

/// A ground-truth sample: the position, and the heading when the truth carries one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthPose {
    pub stamp: u64,
    pub position: Point,
    pub yaw: Option<f64>,
}

pub use crate::family::AlignmentRecord;

/// What eval and plot read from a posefix output.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    /// The file, for messages and titles.
    pub name: String,
    pub pose_topic: String,
    /// The corrected poses, in file order.
    pub poses: Vec<TimedPose>,
    pub truth_topic: String,
    /// Schema name of the truth channel, when the log has one.
    pub truth_type: Option<String>,
    pub truth: Vec<TruthPose>,
    pub alignments: Vec<AlignmentRecord>,
    /// map→odom transforms of `/tf` whose parent is the poses' frame, in file order.
    pub map_from_odom: Vec<TimedPose>,
    /// The odometry alone of `/posefix/odometry`, in file order (empty in outputs of a posefix
    /// before that channel: [`odometry_of`] recovers it from the others).
    pub odometry: Vec<TimedPose>,
    /// The map the run used: the `landmarks.json` attachment, or what `/posefix/landmarks`
    /// draws when the two differ ([`crate::io::readback::read_run`]).
    pub landmarks: Option<LandmarkMap>,
}

/// Parameters of the evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalParams {
    /// Largest stamp difference for a pose and a truth sample to be matched, nanoseconds.
    pub max_dt_ns: u64,
    /// Travelled distance of the RPE pairs, metres.
    pub delta: f64,
}

impl Default for EvalParams {
    fn default() -> Self {
        EvalParams {
            max_dt_ns: 10_000_000,
            delta: 1.0,
        }
    }
}

/// Statistics of a set of errors (numpy's definitions; `std` is the population one).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    pub n: usize,
    pub rmse: f64,
    pub mean: f64,
    pub median: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
}

impl Stats {
    /// `None` for no errors.
    pub fn of(errors: &[f64]) -> Option<Stats> {
        if errors.is_empty() {
            return None;
        }
        let n = errors.len();
        let nf = n as f64;
        let mean = errors.iter().sum::<f64>() / nf;
        let rmse = (errors.iter().map(|e| e * e).sum::<f64>() / nf).sqrt();
        let std = (errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / nf).sqrt();
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
        };
        Some(Stats {
            n,
            rmse,
            mean,
            median,
            std,
            min: sorted[0],
            max: sorted[n - 1],
        })
    }

    fn scaled(self, k: f64) -> Stats {
        Stats {
            rmse: self.rmse * k,
            mean: self.mean * k,
            median: self.median * k,
            std: self.std * k,
            min: self.min * k,
            max: self.max * k,
            ..self
        }
    }
}

/// Matches every estimate stamp with the nearest truth stamp (`truth` sorted ascending) at most
/// `max_dt` away; on a tie the earlier truth sample. Returns `(estimate index, truth index)`.
pub fn associate(estimate: &[u64], truth: &[u64], max_dt: u64) -> Vec<(usize, usize)> {
    debug_assert!(truth.windows(2).all(|w| w[0] <= w[1]));
    let mut out = Vec::new();
    for (i, &s) in estimate.iter().enumerate() {
        let after = truth.partition_point(|&t| t < s);
        let mut best: Option<(u64, usize)> = None;
        for j in [after.checked_sub(1), Some(after)].into_iter().flatten() {
            if let Some(&t) = truth.get(j) {
                let d = t.abs_diff(s);
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, j));
                }
            }
        }
        if let Some((d, j)) = best {
            if d <= max_dt {
                out.push((i, j));
            }
        }
    }
    out
}

/// The RPE pairs over a travelled distance `delta` of the reference `positions` (evo's scheme
/// without all pairs): consecutive segments whose path length just reaches `delta`.
pub fn rpe_pairs(positions: &[Point], delta: f64) -> Vec<(usize, usize)> {
    let mut ids = Vec::new();
    if positions.is_empty() || delta.is_nan() || delta <= 0.0 {
        return Vec::new();
    }
    ids.push(0);
    let mut path = 0.0;
    for i in 1..positions.len() {
        path += (positions[i] - positions[i - 1]).norm();
        if path >= delta {
            ids.push(i);
            path = 0.0;
        }
    }
    ids.windows(2).map(|w| (w[0], w[1])).collect()
}

/// APE per matched pair: translation error (m) and, when the truth has a heading, the heading
/// error (rad, in [0, π]).
pub fn ape_errors(estimate: &[Pose2], truth: &[TruthPose]) -> (Vec<f64>, Option<Vec<f64>>) {
    let translation = estimate
        .iter()
        .zip(truth)
        .map(|(p, q)| (p.translation.vector - q.position.coords).norm())
        .collect();
    let heading = truth
        .iter()
        .zip(estimate)
        .map(|(q, p)| q.yaw.map(|qy| wrap_angle(yaw(p) - qy).abs()))
        .collect::<Option<Vec<f64>>>();
    (translation, heading.filter(|h| !h.is_empty()))
}

/// How the RPE was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RpeFrame {
    /// evo's SE(2) relative error, in the frame of pose i (the truth has a heading).
    Local,
    /// The displacement error in the map frame (position-only truth).
    Map,
}

/// RPE per pair (indices into the matched `estimate` and `truth`): translation error (m) and,
/// in the local frame, the rotation error (rad).
pub fn rpe_errors(
    estimate: &[Pose2],
    truth: &[TruthPose],
    pairs: &[(usize, usize)],
) -> (RpeFrame, Vec<f64>, Option<Vec<f64>>) {
    let with_heading = !truth.is_empty() && truth.iter().all(|q| q.yaw.is_some());
    if with_heading {
        let q = |k: usize| {
            let t = &truth[k];
            pose(t.position.x, t.position.y, t.yaw.unwrap_or(0.0))
        };
        let (mut trans, mut rot) = (Vec::new(), Vec::new());
        for &(i, j) in pairs {
            let reference = q(i).inverse() * q(j);
            let est = estimate[i].inverse() * estimate[j];
            let e = reference.inverse() * est;
            trans.push(e.translation.vector.norm());
            rot.push(yaw(&e).abs());
        }
        (RpeFrame::Local, trans, Some(rot))
    } else {
        let trans = pairs
            .iter()
            .map(|&(i, j)| {
                let est = estimate[j].translation.vector - estimate[i].translation.vector;
                let reference = truth[j].position - truth[i].position;
                (est - reference).norm()
            })
            .collect();
        (RpeFrame::Map, trans, None)
    }
}

/// The APE of one trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ape {
    pub translation_m: Stats,
    pub heading_deg: Option<Stats>,
}

/// The RPE of one trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rpe {
    pub delta_m: f64,
    pub frame: RpeFrame,
    pub translation_m: Stats,
    pub rotation_deg: Option<Stats>,
}

/// The errors of one trajectory against the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrajectoryErrors {
    /// Poses of the trajectory.
    pub poses: usize,
    /// Poses matched with a truth sample.
    pub matched: usize,
    /// `None` when no pose matched.
    pub ape: Option<Ape>,
    /// `None` when the matched truth path is shorter than delta.
    pub rpe: Option<Rpe>,
    /// Per matched pose: stamp and translation error (m), for plots.
    #[serde(skip)]
    pub per_pose: Vec<(u64, f64)>,
}

/// Evaluates one trajectory against the truth (sorted by stamp).
pub fn evaluate_trajectory(
    estimate: &[TimedPose],
    truth: &[TruthPose],
    params: &EvalParams,
) -> TrajectoryErrors {
    let stamps: Vec<u64> = estimate.iter().map(|p| p.stamp).collect();
    let truth_stamps: Vec<u64> = truth.iter().map(|t| t.stamp).collect();
    let matches = associate(&stamps, &truth_stamps, params.max_dt_ns);
    let est: Vec<Pose2> = matches.iter().map(|&(i, _)| estimate[i].pose).collect();
    let reference: Vec<TruthPose> = matches.iter().map(|&(_, j)| truth[j]).collect();
    let (trans, heading) = ape_errors(&est, &reference);
    let ape = Stats::of(&trans).map(|translation_m| Ape {
        translation_m,
        heading_deg: heading
            .as_deref()
            .and_then(Stats::of)
            .map(|s| s.scaled(180.0 / std::f64::consts::PI)),
    });
    let positions: Vec<Point> = reference.iter().map(|t| t.position).collect();
    let pairs = rpe_pairs(&positions, params.delta);
    let (frame, rpe_trans, rpe_rot) = rpe_errors(&est, &reference, &pairs);
    let rpe = Stats::of(&rpe_trans).map(|translation_m| Rpe {
        delta_m: params.delta,
        frame,
        translation_m,
        rotation_deg: rpe_rot
            .as_deref()
            .and_then(Stats::of)
            .map(|s| s.scaled(180.0 / std::f64::consts::PI)),
    });
    TrajectoryErrors {
        poses: estimate.len(),
        matched: matches.len(),
        ape,
        rpe,
        per_pose: matches
            .iter()
            .zip(&trans)
            .map(|(&(i, _), &e)| (estimate[i].stamp, e))
            .collect(),
    }
}

/// Undoes the lecture's pose correction: the pose whose [`Similarity::correct`] is `corrected`.
pub fn uncorrect(t: &Similarity, corrected: &Pose2) -> Pose2 {
    // position: the exact inverse of p ↦ s·[c −n; n c]·p + t
    let (a, b) = (t.scale * t.cos, t.scale * t.sin);
    let det = a * a + b * b;
    let (px, py) = (
        corrected.translation.x - t.tx,
        corrected.translation.y - t.ty,
    );
    let x = (a * px + b * py) / det;
    let y = (-b * px + a * py) / det;
    pose(x, y, yaw(corrected) - t.angle())
}

/// The odometry alone, recovered from posefix's outputs (see the module documentation):
/// `map_from_odom[i]` is the map→odom written with `poses[i]`, `first_transform` the transform
/// of the first pose's scan. `None` without poses or when a pose has no map→odom.
pub fn odometry_from_outputs(
    poses: &[TimedPose],
    map_from_odom: &[Option<Pose2>],
    first_transform: Option<&Similarity>,
) -> Option<Vec<TimedPose>> {
    let first = poses.first()?;
    let odom: Vec<Pose2> = poses
        .iter()
        .zip(map_from_odom)
        .map(|(p, m)| m.map(|m| m.inverse() * p.pose))
        .collect::<Option<Vec<Pose2>>>()?;
    if odom.len() != poses.len() {
        return None;
    }
    let predicted = match first_transform {
        Some(t) => uncorrect(t, &first.pose),
        None => first.pose,
    };
    let initial_map_from_odom = predicted * odom[0].inverse();
    Some(
        poses
            .iter()
            .zip(&odom)
            .map(|(p, o)| TimedPose {
                stamp: p.stamp,
                pose: initial_map_from_odom * o,
            })
            .collect(),
    )
}

/// The odometry of a read-back run: map→odom and the first transform joined to the poses by
/// stamp (the last of equal stamps in file order: posefix writes its own after the input's).
pub fn odometry_of(log: &RunLog) -> Option<Vec<TimedPose>> {
    let tf: BTreeMap<u64, Pose2> = log
        .map_from_odom
        .iter()
        .map(|t| (t.stamp, t.pose))
        .collect();
    let first = log.poses.first()?;
    let alignment = log.alignments.iter().find(|a| a.stamp == first.stamp)?;
    let map_from_odom: Vec<Option<Pose2>> = log
        .poses
        .iter()
        .map(|p| tf.get(&p.stamp).copied())
        .collect();
    odometry_from_outputs(&log.poses, &map_from_odom, alignment.transform.as_ref())
}

/// Ratios odometry / corrected: how many times smaller the corrected errors are (`None` in
/// [`Evaluation::gain`] when a corrected error is 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Gain {
    pub ape_rmse: f64,
    pub ape_mean: f64,
    pub rpe_rmse: Option<f64>,
}

/// The scans as the alignment channel tells them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ScanCounts {
    /// Scans with an alignment message (aligned, corrected or not).
    pub aligned: usize,
    /// Of those, the corrected ones.
    pub corrected: usize,
    /// Of those, the robust method's with no usable landmark (status predicted).
    pub predicted: usize,
    /// Of those, the robust method's while the track was lost (status lost).
    pub lost: usize,
    /// Of those, where the robust method (re)started tracking (status relocalized; corrected
    /// too).
    pub relocalized: usize,
}

impl ScanCounts {
    fn of(alignments: &[AlignmentRecord]) -> ScanCounts {
        let with = |s: Status| alignments.iter().filter(|a| a.status == Some(s)).count();
        ScanCounts {
            aligned: alignments.len(),
            corrected: alignments.iter().filter(|a| a.transform.is_some()).count(),
            predicted: with(Status::Predicted),
            lost: with(Status::Lost),
            relocalized: with(Status::Relocalized),
        }
    }

    /// ", 12 lost, 1 relocalized": the robust method's statuses that occurred, for messages.
    pub fn tracking_note(&self) -> String {
        let mut s = String::new();
        for (n, what) in [
            (self.predicted, "predicted"),
            (self.lost, "lost"),
            (self.relocalized, "relocalized"),
        ] {
            if n > 0 {
                let _ = write!(s, ", {n} {what}");
            }
        }
        s
    }
}

/// The whole evaluation of a run, as printed and as `--json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    pub input: String,
    pub pose_topic: String,
    pub truth_topic: String,
    pub truth_type: Option<String>,
    /// Whether the truth has a heading (PoseStamped, Odometry): heading APE and local RPE.
    pub truth_has_heading: bool,
    pub truth_samples: usize,
    pub max_dt_s: f64,
    pub delta_m: f64,
    pub scans: ScanCounts,
    pub corrected: TrajectoryErrors,
    /// The odometry alone; `None` when the log lacks posefix's `/tf` or alignment for it.
    pub odometry: Option<TrajectoryErrors>,
    pub gain: Option<Gain>,
}

/// Evaluates a read-back run: the corrected poses and the odometry alone against the truth.
pub fn evaluate(log: &RunLog, params: &EvalParams) -> Evaluation {
    let mut truth = log.truth.clone();
    truth.sort_by_key(|t| t.stamp);
    let corrected = evaluate_trajectory(&log.poses, &truth, params);
    let odometry = odometry_of(log).map(|o| evaluate_trajectory(&o, &truth, params));
    let ratio = |o: f64, c: f64| (c > 0.0 && o.is_finite()).then(|| o / c);
    let gain = odometry.as_ref().and_then(|o| {
        let (c, o2) = (corrected.ape?, o.ape?);
        Some(Gain {
            ape_rmse: ratio(o2.translation_m.rmse, c.translation_m.rmse)?,
            ape_mean: ratio(o2.translation_m.mean, c.translation_m.mean)?,
            rpe_rmse: match (&corrected.rpe, &o.rpe) {
                (Some(c), Some(o)) => ratio(o.translation_m.rmse, c.translation_m.rmse),
                _ => None,
            },
        })
    });
    Evaluation {
        input: log.name.clone(),
        pose_topic: log.pose_topic.clone(),
        truth_topic: log.truth_topic.clone(),
        truth_type: log.truth_type.clone(),
        truth_has_heading: !truth.is_empty() && truth.iter().all(|t| t.yaw.is_some()),
        truth_samples: truth.len(),
        max_dt_s: params.max_dt_ns as f64 * 1e-9,
        delta_m: params.delta,
        scans: ScanCounts::of(&log.alignments),
        corrected,
        odometry,
        gain,
    }
}

fn stats_row(s: &mut String, label: &str, st: &Stats, unit_scale: f64, decimals: usize) {
    let v = |x: f64| format!("{:>9.*}", decimals, x * unit_scale);
    let _ = writeln!(
        s,
        "    {label:<10}{}{}{}{}{}{}{:>7}",
        v(st.rmse),
        v(st.mean),
        v(st.median),
        v(st.std),
        v(st.min),
        v(st.max),
        st.n
    );
}

const HEADER_ROW: &str =
    "                   rmse     mean   median      std      min      max      n";

impl Evaluation {
    fn rows(&self) -> Vec<(&'static str, &TrajectoryErrors)> {
        let mut rows = vec![("corrected", &self.corrected)];
        if let Some(o) = &self.odometry {
            rows.push(("odometry", o));
        }
        rows
    }

    /// The human-readable report.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "posefix eval: {}", self.input);
        let truth_kind = match (&self.truth_type, self.truth_has_heading) {
            (Some(t), true) => format!("{t}, position and heading"),
            (Some(t), false) => format!("{t}, position only"),
            (None, _) => "none".into(),
        };
        let _ = writeln!(
            s,
            "  poses {}: {}; truth {} ({truth_kind}): {}; matched within {} s: {}",
            self.pose_topic,
            self.corrected.poses,
            self.truth_topic,
            self.truth_samples,
            trim_float(self.max_dt_s),
            self.corrected.matched
        );
        let _ = writeln!(
            s,
            "  scans: {} aligned, {} corrected{}",
            self.scans.aligned,
            self.scans.corrected,
            self.scans.tracking_note()
        );
        let rows = self.rows();
        if rows.iter().any(|(_, r)| r.ape.is_some()) {
            let _ = writeln!(
                s,
                "  APE translation, m (no alignment: both in the map frame)"
            );
            let _ = writeln!(s, "{HEADER_ROW}");
            for (label, r) in &rows {
                if let Some(a) = &r.ape {
                    stats_row(&mut s, label, &a.translation_m, 1.0, 4);
                }
            }
            if rows
                .iter()
                .any(|(_, r)| r.ape.is_some_and(|a| a.heading_deg.is_some()))
            {
                let _ = writeln!(s, "  APE heading, deg");
                let _ = writeln!(s, "{HEADER_ROW}");
                for (label, r) in &rows {
                    if let Some(h) = r.ape.and_then(|a| a.heading_deg) {
                        stats_row(&mut s, label, &h, 1.0, 3);
                    }
                }
            }
        }
        if let Some(rpe) = rows.iter().find_map(|(_, r)| r.rpe) {
            let how = match rpe.frame {
                RpeFrame::Local => "relative motion in the frame of the first pose",
                RpeFrame::Map => "displacement in the map frame: the truth has no heading",
            };
            let _ = writeln!(
                s,
                "  RPE translation, m, over {} m of truth path ({how})",
                trim_float(self.delta_m)
            );
            let _ = writeln!(s, "{HEADER_ROW}");
            for (label, r) in &rows {
                if let Some(p) = &r.rpe {
                    stats_row(&mut s, label, &p.translation_m, 1.0, 4);
                }
            }
            if rows
                .iter()
                .any(|(_, r)| r.rpe.is_some_and(|p| p.rotation_deg.is_some()))
            {
                let _ = writeln!(s, "  RPE rotation, deg");
                let _ = writeln!(s, "{HEADER_ROW}");
                for (label, r) in &rows {
                    if let Some(h) = r.rpe.and_then(|p| p.rotation_deg) {
                        stats_row(&mut s, label, &h, 1.0, 3);
                    }
                }
            }
        } else if self.corrected.ape.is_some() {
            let _ = writeln!(
                s,
                "  RPE: the matched truth path is shorter than {} m",
                trim_float(self.delta_m)
            );
        }
        if let (Some(c), Some(o)) = (
            self.corrected.ape,
            self.odometry.as_ref().and_then(|o| o.ape),
        ) {
            let _ = write!(
                s,
                "  APE RMSE {:.3} m corrected vs {:.3} m odometry",
                c.translation_m.rmse, o.translation_m.rmse
            );
            match &self.gain {
                Some(g) => {
                    let _ = writeln!(s, ": {:.1}x", g.ape_rmse);
                }
                None => s.push('\n'),
            }
        }
        if self.odometry.is_none() {
            let _ = writeln!(
                s,
                "  odometry alone: not available (the log has no posefix /tf and /posefix/alignment for the poses)"
            );
        }
        s
    }
}

/// A float without trailing zeros: 0.01, 1, 2.5.
fn trim_float(x: f64) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    #[test]
    fn stats_match_numpy() {
        let s = Stats::of(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!(s.n, 4);
        close(s.mean, 2.5);
        close(s.median, 2.5);
        close(s.rmse, (30.0f64 / 4.0).sqrt());
        close(s.std, 1.25f64.sqrt());
        close(s.min, 1.0);
        close(s.max, 4.0);
        let odd = Stats::of(&[5.0, 1.0, 2.0]).unwrap();
        close(odd.median, 2.0);
        assert!(Stats::of(&[]).is_none());
    }

    #[test]
    fn association_takes_the_nearest_within_max_dt() {
        let est = [0, 10, 20, 35];
        let truth = [1, 12, 30];
        assert_eq!(associate(&est, &truth, 3), vec![(0, 0), (1, 1)]);
        assert_eq!(associate(&est, &truth, 5), vec![(0, 0), (1, 1), (3, 2)]);
        // 20 is 8 from 12 and 10 from 30
        assert_eq!(associate(&[20], &truth, 9), vec![(0, 1)]);
        // a tie goes to the earlier sample
        assert_eq!(associate(&[21], &truth, 9), vec![(0, 1)]);
        assert_eq!(associate(&[5], &[], 100), vec![]);
    }

    #[test]
    fn rpe_pairs_follow_the_travelled_path() {
        // steps of 0.25 m (exact in binary)
        let pts: Vec<Point> = (0..7).map(|i| Point::new(0.25 * i as f64, 0.0)).collect();
        // 0.6 m of path reached at index 3 (0.75 m), again at 6
        assert_eq!(rpe_pairs(&pts, 0.6), vec![(0, 3), (3, 6)]);
        // exactly delta closes a pair
        assert_eq!(rpe_pairs(&pts, 0.5), vec![(0, 2), (2, 4), (4, 6)]);
        assert_eq!(
            rpe_pairs(&pts, 0.25),
            (0..6).map(|i| (i, i + 1)).collect::<Vec<_>>()
        );
        assert_eq!(rpe_pairs(&pts, 10.0), vec![]);
        // back and forth counts as path
        let zig = [
            Point::new(0.0, 0.0),
            Point::new(0.6, 0.0),
            Point::new(0.0, 0.0),
        ];
        assert_eq!(rpe_pairs(&zig, 1.0), vec![(0, 2)]);
    }

    fn truth_line(with_heading: bool) -> Vec<TruthPose> {
        (0..3)
            .map(|i| TruthPose {
                stamp: i,
                position: Point::new(i as f64, 0.0),
                yaw: with_heading.then_some(0.0),
            })
            .collect()
    }

    #[test]
    fn ape_of_a_constant_offset() {
        let truth = truth_line(true);
        let est: Vec<Pose2> = (0..3).map(|i| pose(i as f64 + 0.3, 0.4, 0.1)).collect();
        let (t, h) = ape_errors(&est, &truth);
        for e in t {
            close(e, 0.5);
        }
        for e in h.unwrap() {
            close(e, 0.1);
        }
        // a constant offset moves nothing relative
        let (frame, r, rot) = rpe_errors(&est, &truth, &[(0, 1), (1, 2)]);
        assert_eq!(frame, RpeFrame::Local);
        // but the heading of 0.1 rotates the estimate's own relative motion
        close(r[0], 2.0 * (0.05f64).sin());
        close(rot.unwrap()[0], 0.0);
        // without a truth heading: the displacement in the map frame is exact
        let (frame, r, rot) = rpe_errors(&est, &truth_line(false), &[(0, 1), (1, 2)]);
        assert_eq!(frame, RpeFrame::Map);
        close(r[0], 0.0);
        assert!(rot.is_none());
        let (_, h) = ape_errors(&est, &truth_line(false));
        assert!(h.is_none());
    }

    #[test]
    fn rpe_of_a_scale_error_and_a_heading_wrap() {
        let truth = truth_line(false);
        let est: Vec<Pose2> = (0..3).map(|i| pose(1.1 * i as f64, 0.0, 0.0)).collect();
        let (_, r, _) = rpe_errors(&est, &truth, &[(0, 2)]);
        close(r[0], 0.2);
        // headings across ±π: the error is the short way round
        let t = [TruthPose {
            stamp: 0,
            position: Point::origin(),
            yaw: Some(3.1),
        }];
        let (_, h) = ape_errors(&[pose(0.0, 0.0, -3.1)], &t);
        close(h.unwrap()[0], 2.0 * std::f64::consts::PI - 6.2);
    }

    #[test]
    fn trajectory_evaluation_matches_and_summarises() {
        let truth: Vec<TruthPose> = (0..5)
            .map(|i| TruthPose {
                stamp: i * 100,
                position: Point::new(0.5 * i as f64, 0.0),
                yaw: None,
            })
            .collect();
        // poses 3 ns late, the one at 250 has no truth within 10 ns
        let est: Vec<TimedPose> = [0u64, 100, 250, 300, 400]
            .iter()
            .map(|&s| TimedPose {
                stamp: s + 3,
                pose: pose(s as f64 * 0.005, 0.1, 0.0),
            })
            .collect();
        let e = evaluate_trajectory(
            &est,
            &truth,
            &EvalParams {
                max_dt_ns: 10,
                delta: 1.0,
            },
        );
        assert_eq!(e.poses, 5);
        assert_eq!(e.matched, 4);
        let ape = e.ape.unwrap();
        close(ape.translation_m.mean, 0.1);
        assert!(ape.heading_deg.is_none());
        // truth path of the matched: 0, 0.5, 1.5, 2.0 -> pairs (0,2) (2,3)? 1.5 >= 1 at index 2,
        // then 0.5 < 1: one pair
        let rpe = e.rpe.unwrap();
        assert_eq!(rpe.translation_m.n, 1);
        close(rpe.translation_m.max, 0.0);
        assert_eq!(e.per_pose.len(), 4);
        assert_eq!(e.per_pose[2].0, 303);
    }

    #[test]
    fn uncorrect_inverts_the_correction() {
        let t = Similarity {
            scale: 1.05,
            cos: 0.3f64.cos(),
            sin: 0.3f64.sin(),
            tx: 0.5,
            ty: -0.2,
        };
        let p = pose(1.2, -0.7, 2.9);
        let back = uncorrect(&t, &t.correct(&p));
        close(back.translation.x, 1.2);
        close(back.translation.y, -0.7);
        close(wrap_angle(yaw(&back) - 2.9), 0.0);
    }

    #[test]
    fn odometry_is_recovered_from_the_outputs() {
        // a run: initial map→odom, odometry poses, a correction at scan 0 and at scan 2
        let initial = pose(1.0, 2.0, 0.5);
        let odom = [
            pose(0.0, 0.0, 0.0),
            pose(0.3, 0.0, 0.1),
            pose(0.6, 0.1, 0.2),
        ];
        let t0 = Similarity {
            scale: 1.0,
            cos: 0.1f64.cos(),
            sin: 0.1f64.sin(),
            tx: 0.05,
            ty: -0.02,
        };
        let t2 = Similarity {
            scale: 1.0,
            cos: 1.0,
            sin: 0.0,
            tx: 0.1,
            ty: 0.0,
        };
        let mut map_from_odom = initial;
        let mut poses = Vec::new();
        let mut tfs = Vec::new();
        for (i, o) in odom.iter().enumerate() {
            let predicted = map_from_odom * o;
            let corrected = match i {
                0 => t0.correct(&predicted),
                2 => t2.correct(&predicted),
                _ => predicted,
            };
            map_from_odom = corrected * o.inverse();
            poses.push(TimedPose {
                stamp: i as u64,
                pose: corrected,
            });
            tfs.push(Some(map_from_odom));
        }
        let got = odometry_from_outputs(&poses, &tfs, Some(&t0)).unwrap();
        for (g, o) in got.iter().zip(&odom) {
            let want = initial * o;
            assert!((g.pose.translation.vector - want.translation.vector).norm() < 1e-12);
            close(wrap_angle(yaw(&g.pose) - yaw(&want)), 0.0);
        }
        // a missing map→odom: no odometry
        tfs[1] = None;
        assert!(odometry_from_outputs(&poses, &tfs, Some(&t0)).is_none());
    }

    #[test]
    fn evaluation_reports_the_gain() {
        let truth = truth_line(false);
        let pose_at = |i: u64, x: f64| TimedPose {
            stamp: i,
            pose: pose(x, 0.0, 0.0),
        };
        let log = RunLog {
            name: "x.mcap".into(),
            pose_topic: "/posefix/pose".into(),
            truth_topic: "/ground_truth".into(),
            truth_type: Some("geometry_msgs/msg/PointStamped".into()),
            truth: truth.clone(),
            // corrected 0.1 off, no corrections recorded: the odometry is the poses
            poses: (0..3).map(|i| pose_at(i, i as f64 + 0.1)).collect(),
            alignments: (0..3)
                .map(|i| AlignmentRecord {
                    stamp: i,
                    status: Some(if i == 2 {
                        Status::Lost
                    } else {
                        Status::Predicted
                    }),
                    detections: 0,
                    pairs: 0,
                    inliers: 0,
                    outliers: 0,
                    transform: None,
                    residual_rms: 0.0,
                    landmarks: Vec::new(),
                })
                .collect(),
            map_from_odom: (0..3).map(|i| pose_at(i, 0.0)).collect(),
            odometry: Vec::new(),
            landmarks: None,
        };
        let e = evaluate(&log, &EvalParams::default());
        assert_eq!(e.corrected.matched, 3);
        close(e.gain.unwrap().ape_rmse, 1.0);
        assert_eq!(
            e.scans,
            ScanCounts {
                aligned: 3,
                corrected: 0,
                predicted: 2,
                lost: 1,
                relocalized: 0,
            }
        );
        let text = e.render();
        assert!(
            text.contains("scans: 3 aligned, 0 corrected, 2 predicted, 1 lost\n"),
            "{text}"
        );
        assert!(
            text.contains("APE RMSE 0.100 m corrected vs 0.100 m odometry: 1.0x"),
            "{text}"
        );
        assert!(text.contains("position only"));
        assert_eq!(trim_float(0.01), "0.01");
        assert_eq!(trim_float(1.0), "1");
    }
}
