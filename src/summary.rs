//! What a run did: counts of scans and records by outcome and reason, the fit statistics, and
//! the position error against the ground truth when the log has one. Printed on stderr at the
//! end, and written as JSON with `--summary`.

use crate::core::correct::Corrected;
use crate::core::geometry::Point;
use crate::core::model::TruthSample;
use crate::core::odometry::{bracket, Bracket};
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use std::fmt::Write as _;

/// Why a record or scan was skipped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Counter {
    /// A scan message that does not decode.
    BadScan,
    /// An odometry message (Odometry or JointState) that does not decode.
    BadOdometry,
    /// A ground-truth or initial-pose message that does not decode.
    BadOther,
    /// A scan before the first or after the last odometry message.
    NoOdometryAround,
    /// A scan inside a gap of the odometry longer than `max_odom_gap`.
    OdometryGap,
    /// A chunk that does not decompress or whose CRC fails.
    BadChunk,
    /// An odometry or ground-truth sample that arrived later than the out-of-order window.
    LateSample,
}

impl Counter {
    fn name(self) -> &'static str {
        match self {
            Counter::BadScan => "bad_scan",
            Counter::BadOdometry => "bad_odometry",
            Counter::BadOther => "bad_other",
            Counter::NoOdometryAround => "no_odometry_around",
            Counter::OdometryGap => "odometry_gap",
            Counter::BadChunk => "bad_chunk",
            Counter::LateSample => "late_sample",
        }
    }
}

/// The map position of one scan's pose, corrected and from the odometry alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedPosition {
    pub stamp: u64,
    pub corrected: Point,
    pub odometry: Point,
}

/// Position error statistics against the ground truth, metres.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Poses for which a ground-truth position was found at their stamp.
    pub matched: usize,
    pub mean: f64,
    pub rms: f64,
    pub max: f64,
}

/// A running sum of errors, giving the same [`ErrorStats`] as the list of them in this order.
#[derive(Debug, Clone, Copy, Default)]
struct ErrorSum {
    n: usize,
    sum: f64,
    sum_sq: f64,
    max: f64,
}

impl ErrorSum {
    fn add(&mut self, e: f64) {
        self.n += 1;
        self.sum += e;
        self.sum_sq += e * e;
        self.max = self.max.max(e);
    }

    fn stats(self) -> Option<ErrorStats> {
        (self.n > 0).then(|| {
            let n = self.n as f64;
            ErrorStats {
                matched: self.n,
                mean: self.sum / n,
                rms: (self.sum_sq / n).sqrt(),
                max: self.max,
            }
        })
    }
}

/// How far back, in stamps behind the newest scan, ground truth is kept for scans that come
/// out of order, and how long a scan waits for the ground truth after its stamp. A scan whose
/// truth is further off counts as unmatched; this is what keeps the comparison's memory bounded
/// on logs of any length.
pub const TRUTH_WINDOW_NS: u64 = 60_000_000_000;

/// The error of the corrected and the odometry-only positions against the ground truth, matched
/// by stamp: exact when a truth sample has the stamp, else interpolated between the two around
/// it when they are at most `max_gap_ns` apart. Accumulated as positions and final truth
/// samples (in stamp order) arrive, holding only [`TRUTH_WINDOW_NS`] of either.
#[derive(Debug, Clone, Default)]
pub struct TruthErrors {
    max_gap_ns: u64,
    truth: VecDeque<TruthSample>,
    /// Positions waiting for a truth sample after their stamp.
    pending: VecDeque<TrackedPosition>,
    /// The newest position stamp so far.
    newest: u64,
    corrected: ErrorSum,
    odometry: ErrorSum,
}

impl TruthErrors {
    pub fn new(max_gap_ns: u64) -> Self {
        TruthErrors {
            max_gap_ns,
            ..TruthErrors::default()
        }
    }

    /// A final truth sample, none older than the ones before.
    pub fn push_truth(&mut self, t: TruthSample) {
        self.truth.push_back(t);
        self.match_pending(false);
    }

    pub fn push_position(&mut self, p: TrackedPosition) {
        self.newest = self.newest.max(p.stamp);
        self.pending.push_back(p);
        self.match_pending(false);
    }

    /// The statistics, every position matched against all the truth there is.
    pub fn finish(mut self) -> (Option<ErrorStats>, Option<ErrorStats>) {
        self.match_pending(true);
        (self.corrected.stats(), self.odometry.stats())
    }

    fn match_pending(&mut self, end: bool) {
        let oldest_kept = self.newest.saturating_sub(TRUTH_WINDOW_NS);
        while let Some(p) = self.pending.front() {
            // the truth around `p` is final once a sample after it has come
            let settled = self.truth.back().is_some_and(|t| t.stamp > p.stamp);
            if !(end || settled || p.stamp < oldest_kept) {
                break;
            }
            if let Some(t) = self.truth_at(p.stamp) {
                self.corrected.add((p.corrected - t).norm());
                self.odometry.add((p.odometry - t).norm());
            }
            self.pending.pop_front();
        }
        // keep one sample at or before the window's start (the oldest position still waiting
        // is inside it: an older one was given up on above)
        while self.truth.get(1).is_some_and(|t| t.stamp <= oldest_kept) {
            self.truth.pop_front();
        }
    }

    /// The truth position at `stamp`, by the rule of every lookup by stamp ([`bracket`]).
    fn truth_at(&self, stamp: u64) -> Option<Point> {
        let truth = &self.truth;
        Some(
            match bracket(truth.len(), |i| truth[i].stamp, stamp, self.max_gap_ns).ok()? {
                Bracket::At(i) => truth[i].position,
                Bracket::Between(i, f) => truth[i].position.lerp(&truth[i + 1].position, f),
            },
        )
    }
}

/// The summary of one run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Summary {
    pub input: String,
    pub output: String,
    pub profile: String,
    pub scan_topic: Option<String>,
    pub odometry_topic: Option<String>,
    pub truth_topic: Option<String>,
    /// Scan messages in the log.
    pub scans: usize,
    /// Scans aligned whose pose was corrected.
    pub scans_corrected: usize,
    /// Scans aligned without a transform (fewer than 2 pairs, degenerate): uncorrected pose.
    pub scans_uncorrected: usize,
    /// Skipped scans and records by reason.
    pub skipped: BTreeMap<&'static str, u64>,
    /// `pairs_histogram[k]`: aligned scans with k pairs.
    pub pairs_histogram: Vec<u64>,
    /// Mean of the residual RMS over the corrected scans, metres.
    pub mean_residual: f64,
    /// Position error of the corrected poses against the ground truth.
    pub error_corrected: Option<ErrorStats>,
    /// Position error of the odometry alone (from the initial pose, never corrected).
    pub error_odometry: Option<ErrorStats>,
    pub messages_written: u64,
    pub elapsed_s: f64,
    /// Warnings, in the order they arose (the first ones of each kind).
    pub warnings: Vec<String>,
}

/// At most this many warnings of one counter are kept in the list.
const MAX_WARNINGS_PER_COUNTER: u64 = 5;

impl Summary {
    pub fn new(input: &str, output: &str) -> Summary {
        Summary {
            input: input.into(),
            output: output.into(),
            ..Summary::default()
        }
    }

    /// Counts a skipped record or scan; the first few keep their message.
    pub fn skip_record(&mut self, counter: Counter, message: String) {
        let n = self.skipped.entry(counter.name()).or_insert(0);
        *n += 1;
        if *n <= MAX_WARNINGS_PER_COUNTER {
            self.warnings.push(message);
        } else if *n == MAX_WARNINGS_PER_COUNTER + 1 {
            self.warnings
                .push(format!("(more {} not listed)", counter.name()));
        }
    }

    /// Counts `n` skipped records of one kind with one message.
    pub fn skip_many(&mut self, counter: Counter, n: u64, message: String) {
        *self.skipped.entry(counter.name()).or_insert(0) += n;
        self.warnings.push(message);
    }

    pub fn warn(&mut self, message: String) {
        self.warnings.push(message);
    }

    /// Whether the run finished with warnings (exit code 3).
    pub fn has_warnings(&self) -> bool {
        !self.warnings.is_empty() || self.skipped.values().any(|&n| n > 0)
    }

    /// Tallies one aligned scan.
    pub fn tally(&mut self, corrected: &Corrected) {
        let a = &corrected.alignment;
        if a.transform.is_ok() {
            self.scans_corrected += 1;
            // running mean
            self.mean_residual +=
                (a.residual_rms - self.mean_residual) / self.scans_corrected as f64;
        } else {
            self.scans_uncorrected += 1;
        }
        if self.pairs_histogram.len() <= a.pairs {
            self.pairs_histogram.resize(a.pairs + 1, 0);
        }
        self.pairs_histogram[a.pairs] += 1;
    }

    /// The position errors against the ground truth, from all the run's positions.
    pub fn add_truth_errors(&mut self, errors: TruthErrors) {
        (self.error_corrected, self.error_odometry) = errors.finish();
    }

    /// The human-readable summary for stderr.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "posefix: {} -> {} ({:.2} s)",
            self.input, self.output, self.elapsed_s
        );
        let _ = writeln!(
            s,
            "  scans: {} in the log, {} corrected, {} without a transform, {} skipped",
            self.scans,
            self.scans_corrected,
            self.scans_uncorrected,
            self.scans - self.scans_corrected - self.scans_uncorrected
        );
        let hist: Vec<String> = self
            .pairs_histogram
            .iter()
            .enumerate()
            .map(|(k, n)| format!("{k}:{n}"))
            .collect();
        if !hist.is_empty() {
            let _ = writeln!(s, "  pairs per scan: {}", hist.join(" "));
            let _ = writeln!(s, "  mean residual: {:.1} mm", self.mean_residual * 1e3);
        }
        for (label, stats) in [
            ("corrected", &self.error_corrected),
            ("odometry alone", &self.error_odometry),
        ] {
            if let Some(e) = stats {
                let _ = writeln!(
                    s,
                    "  error vs ground truth, {label}: mean {:.1} mm, rms {:.1} mm, max {:.1} mm ({} poses)",
                    e.mean * 1e3,
                    e.rms * 1e3,
                    e.max * 1e3,
                    e.matched
                );
            }
        }
        for (k, n) in &self.skipped {
            let _ = writeln!(s, "  skipped {k}: {n}");
        }
        for w in &self.warnings {
            let _ = writeln!(s, "  warning: {w}");
        }
        s
    }
}

/// A nanosecond time as seconds with millisecond digits, for messages.
pub fn seconds(ns: u64) -> String {
    format!(
        "{}.{:03} s",
        ns / 1_000_000_000,
        (ns % 1_000_000_000) / 1_000_000
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::odometry::{OdomSample, OdomTrack};

    /// The comparison as it was made at the end of a run, over every position and truth sample.
    fn at_the_end(
        positions: &[TrackedPosition],
        truth: &[TruthSample],
        max_gap_ns: u64,
    ) -> (Option<ErrorStats>, Option<ErrorStats>) {
        let track = OdomTrack::new(
            truth
                .iter()
                .map(|t| OdomSample {
                    stamp: t.stamp,
                    odom_from_child: crate::core::geometry::pose(t.position.x, t.position.y, 0.0),
                })
                .collect(),
        );
        let (mut corrected, mut odometry) = (ErrorSum::default(), ErrorSum::default());
        for p in positions {
            if let Ok(t) = track.at(p.stamp, max_gap_ns) {
                let t = Point::from(t.translation.vector);
                corrected.add((p.corrected - t).norm());
                odometry.add((p.odometry - t).norm());
            }
        }
        (corrected.stats(), odometry.stats())
    }

    fn position(stamp: u64, x: f64) -> TrackedPosition {
        TrackedPosition {
            stamp,
            corrected: Point::new(x, 0.5 * x),
            odometry: Point::new(x + 0.3, -x),
        }
    }

    proptest::proptest! {
        /// Streamed, in any interleaving, the statistics are those of the whole lists, to the
        /// bit: exact stamps, interpolation, gaps, positions before, between and after the truth.
        #[test]
        fn streamed_errors_equal_the_errors_of_the_whole_lists(
            // coarse stamps, so that positions fall on truth samples, several share a stamp,
            // and some truth samples are further apart than the gap
            truth_steps in proptest::collection::vec(0u64..4, 0..60),
            position_steps in proptest::collection::vec(0u64..6, 0..60),
            order in proptest::collection::vec(proptest::bool::ANY, 120),
            gap in 50u64..350,
        ) {
            let mut stamp = 0;
            let truth: Vec<TruthSample> = truth_steps.iter().enumerate().map(|(k, step)| {
                stamp += 100 * step;
                TruthSample { stamp, position: Point::new(k as f64 * 0.1, (k % 7) as f64) }
            }).collect();
            let mut stamp = 0;
            let positions: Vec<TrackedPosition> = position_steps.iter().enumerate().map(|(k, step)| {
                stamp += 50 * step;
                position(stamp, k as f64 * 0.07)
            }).collect();
            let mut streamed = TruthErrors::new(gap);
            let (mut t, mut p) = (truth.iter(), positions.iter());
            for &truth_first in &order {
                match (truth_first, t.next(), p.next()) {
                    (true, Some(a), b) => { streamed.push_truth(*a); if let Some(b) = b { streamed.push_position(*b) } }
                    (_, a, Some(b)) => { streamed.push_position(*b); if let Some(a) = a { streamed.push_truth(*a) } }
                    (false, Some(a), None) => streamed.push_truth(*a),
                    (_, None, None) => {}
                }
            }
            t.for_each(|a| streamed.push_truth(*a));
            p.for_each(|b| streamed.push_position(*b));
            proptest::prop_assert_eq!(streamed.finish(), at_the_end(&positions, &truth, gap));
        }
    }

    #[test]
    fn memory_stays_bounded_on_a_long_run() {
        // a day of scans at 10 Hz and truth at 50 Hz, interleaved as in a log
        let mut errors = TruthErrors::new(100_000_000);
        let (mut most_truth, mut most_pending) = (0, 0);
        for k in 0..864_000u64 {
            let stamp = k * 100_000_000;
            for i in 0..5 {
                let t = stamp + i * 20_000_000;
                errors.push_truth(TruthSample {
                    stamp: t,
                    position: Point::new(t as f64 * 1e-9, 0.0),
                });
            }
            errors.push_position(position(stamp, stamp as f64 * 1e-9));
            most_truth = most_truth.max(errors.truth.len());
            most_pending = most_pending.max(errors.pending.len());
        }
        // 60 s of truth at 50 Hz, one before them and four ahead of the newest position; no
        // position waits once the truth has passed it
        assert!(most_truth <= 3_005, "{most_truth} truth samples held");
        assert!(most_pending <= 1, "{most_pending} positions held");
        let (corrected, _) = errors.finish();
        assert_eq!(corrected.map(|c| c.matched), Some(864_000));
    }

    #[test]
    fn without_truth_positions_are_not_held_past_the_window() {
        let mut errors = TruthErrors::new(100_000_000);
        for k in 0..100_000u64 {
            errors.push_position(position(k * 100_000_000, 1.0));
        }
        // 60 s at 10 Hz
        assert!(errors.pending.len() <= 601, "{} held", errors.pending.len());
        assert_eq!(errors.finish(), (None, None));
    }
}
