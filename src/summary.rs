//! What a run did: counts of scans and records by outcome and reason, the fit statistics, and
//! the position error against the ground truth when the log has one. Printed on stderr at the
//! end, and written as JSON with `--summary`.

use crate::core::correct::{Status, Tally};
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

/// Aligned scans by what became of them: the status each has on `/posefix/alignment`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct StatusCounts {
    pub corrected: usize,
    pub too_few_pairs: usize,
    pub degenerate: usize,
    pub predicted: usize,
    pub lost: usize,
    pub relocalized: usize,
}

impl StatusCounts {
    fn count_mut(&mut self, status: Status) -> &mut usize {
        match status {
            Status::Corrected => &mut self.corrected,
            Status::TooFewPairs => &mut self.too_few_pairs,
            Status::Degenerate => &mut self.degenerate,
            Status::Predicted => &mut self.predicted,
            Status::Lost => &mut self.lost,
            Status::Relocalized => &mut self.relocalized,
        }
    }

    /// The scans of one status.
    pub fn of(&self, status: Status) -> usize {
        match status {
            Status::Corrected => self.corrected,
            Status::TooFewPairs => self.too_few_pairs,
            Status::Degenerate => self.degenerate,
            Status::Predicted => self.predicted,
            Status::Lost => self.lost,
            Status::Relocalized => self.relocalized,
        }
    }

    fn add(&mut self, status: Status) {
        *self.count_mut(status) += 1;
    }
}

/// When a scan was, for the episodes of [`Tracking`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ScanTime {
    /// Position of the scan among the scans of the log.
    pub scan: usize,
    /// Log time, nanoseconds since the epoch.
    pub log_time: u64,
    /// Header stamp, nanoseconds since the epoch.
    pub stamp: u64,
}

/// A moment of the log, as the summary names it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LogMoment {
    /// Position of the scan among the scans of the log (0 first).
    pub scan: usize,
    /// Seconds of log time from the log's start (its first message).
    pub t_s: f64,
    /// Log time, nanoseconds since the epoch.
    pub log_time_ns: u64,
    /// The scan's header stamp, nanoseconds since the epoch.
    pub stamp_ns: u64,
}

impl LogMoment {
    fn of(t: ScanTime, log_start: u64) -> LogMoment {
        LogMoment {
            scan: t.scan,
            t_s: t.log_time.saturating_sub(log_start) as f64 / 1e9,
            log_time_ns: t.log_time,
            stamp_ns: t.stamp,
        }
    }
}

/// A stretch of lost track: from its first scan with status lost to the first scan after it
/// whose pose was corrected again (status corrected or relocalized), if one came.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LostEpisode {
    pub lost: LogMoment,
    pub regained: Option<LogMoment>,
    /// How tracking was regained: "relocalized" or "corrected".
    pub regained_by: Option<&'static str>,
    /// Scans from the first lost one to the one that regained tracking (that one not counted).
    pub scans: usize,
    /// Log time from `lost` to `regained`, seconds.
    pub duration_s: Option<f64>,
}

/// At most this many lost episodes and relocalizations are named (all are counted).
pub const MAX_EPISODES: usize = 20;

/// One lost episode as it is kept: its first scan, the scan that regained tracking and how,
/// the scans in between.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Episode {
    lost: ScanTime,
    regained: Option<(ScanTime, Status)>,
    scans: usize,
}

impl Episode {
    fn report(&self, log_start: u64) -> LostEpisode {
        LostEpisode {
            lost: LogMoment::of(self.lost, log_start),
            regained: self.regained.map(|(t, _)| LogMoment::of(t, log_start)),
            regained_by: self.regained.map(|(_, s)| s.name()),
            scans: self.scans,
            duration_s: self
                .regained
                .map(|(t, _)| t.log_time.saturating_sub(self.lost.log_time) as f64 / 1e9),
        }
    }
}

/// The bookkeeping of lost and regained tracking over a run's scans, in their order; bounded
/// memory (the first [`MAX_EPISODES`] of each are kept, all are counted).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackEpisodes {
    /// The first [`MAX_EPISODES`] episodes that ended.
    episodes: Vec<Episode>,
    episodes_total: usize,
    /// The episode under way.
    open: Option<Episode>,
    relocalizations: Vec<ScanTime>,
    relocalizations_total: usize,
}

impl TrackEpisodes {
    /// The next scan's status.
    pub fn push(&mut self, status: Status, at: ScanTime) {
        if status == Status::Relocalized {
            self.relocalizations_total += 1;
            if self.relocalizations.len() < MAX_EPISODES {
                self.relocalizations.push(at);
            }
        }
        match &mut self.open {
            None if status == Status::Lost => {
                self.open = Some(Episode {
                    lost: at,
                    regained: None,
                    scans: 1,
                });
                self.episodes_total += 1;
            }
            None => {}
            Some(e) if status.corrected() => {
                e.regained = Some((at, status));
                if self.episodes.len() < MAX_EPISODES {
                    self.episodes.push(*e);
                }
                self.open = None;
            }
            // lost, or predicted while lost
            Some(e) => e.scans += 1,
        }
    }

    /// Episodes begun so far (the one under way included).
    pub fn lost_episodes(&self) -> usize {
        self.episodes_total
    }

    /// The report, times from `log_start` (nanoseconds of log time); an episode still under
    /// way at the end is listed without a regaining.
    pub fn report(&self, log_start: u64) -> Tracking {
        let under_way = self.open.filter(|_| self.episodes.len() < MAX_EPISODES);
        Tracking {
            log_start_ns: log_start,
            lost_episodes: self
                .episodes
                .iter()
                .chain(&under_way)
                .map(|e| e.report(log_start))
                .collect(),
            lost_episodes_total: self.episodes_total,
            relocalizations: self
                .relocalizations
                .iter()
                .map(|&t| LogMoment::of(t, log_start))
                .collect(),
            relocalizations_total: self.relocalizations_total,
        }
    }
}

/// Where the robust method lost and regained the track.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Tracking {
    /// The log's start (its first message's log time), nanoseconds since the epoch: the zero of
    /// every `t_s`.
    pub log_start_ns: u64,
    /// The first [`MAX_EPISODES`] stretches of lost track, in log order.
    pub lost_episodes: Vec<LostEpisode>,
    pub lost_episodes_total: usize,
    /// The first [`MAX_EPISODES`] scans where tracking (re)started (status relocalized), after a
    /// lost stretch or by a consensus that moved the pose beyond its confidence region.
    pub relocalizations: Vec<LogMoment>,
    pub relocalizations_total: usize,
}

/// The robust method's cylinder offset (front surface to centre) for one diameter class of
/// the map, at the end of the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CylinderOffsetClass {
    /// The landmarks' diameter, metres; `None` where the map gives none.
    pub diameter_m: Option<f64>,
    pub offset_m: f64,
    /// Pairs of paired detections the estimate rests on (0: the starting value, or a fixed
    /// one).
    pub samples: u64,
}

/// The cylinder offsets the robust method used.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CylinderOffsets {
    /// "auto" (estimated from the data, `--cylinder-offset auto`) or "fixed".
    pub mode: &'static str,
    pub classes: Vec<CylinderOffsetClass>,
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
    /// The robot's base frame: `--base-frame`, or the one the log names (the child of the
    /// odometry's odom frame); `None` with wheel odometry, which tracks the scanner.
    pub base_frame: Option<String>,
    /// Scan messages in the log.
    pub scans: usize,
    /// Scans aligned whose pose was corrected.
    pub scans_corrected: usize,
    /// Scans aligned without a transform (fewer than 2 pairs, degenerate): uncorrected pose.
    pub scans_uncorrected: usize,
    /// Aligned scans by status.
    pub statuses: StatusCounts,
    /// Where the track was lost and regained (the robust method only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracking: Option<Tracking>,
    /// The cylinder offsets the robust method ended with (the robust method only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cylinder_offsets: Option<CylinderOffsets>,
    /// The odometry's distance scale the robust method learnt (what its travel is
    /// multiplied by; the robust method only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub odometry_scale: Option<f64>,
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
    /// The lost and regained tracking so far, for [`Summary::tracking`].
    #[serde(skip)]
    episodes: TrackEpisodes,
    /// The earliest log time seen so far, nanoseconds.
    #[serde(skip)]
    log_start: Option<u64>,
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

    /// Notes a message's log time: the earliest is the log's start.
    pub fn note_log_time(&mut self, log_time: u64) {
        self.log_start = Some(self.log_start.map_or(log_time, |s| s.min(log_time)));
    }

    /// The log's start: the earliest log time noted.
    pub fn log_start(&self) -> Option<u64> {
        self.log_start
    }

    /// Fills [`Summary::tracking`] from the episodes (the robust method's runs).
    pub fn report_tracking(&mut self) {
        self.tracking = Some(self.episodes.report(self.log_start.unwrap_or(0)));
    }

    /// Tallies one aligned scan, at `at`.
    pub fn tally(&mut self, a: &Tally, at: ScanTime) {
        self.statuses.add(a.status);
        self.note_log_time(at.log_time);
        self.episodes.push(a.status, at);
        if a.transformed {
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
        let statuses: Vec<String> = Status::ALL
            .iter()
            .map(|&st| (st, self.statuses.of(st)))
            .filter(|&(_, n)| n > 0)
            .map(|(st, n)| format!("{n} {}", st.name()))
            .collect();
        if !statuses.is_empty() {
            let _ = writeln!(s, "  status: {}", statuses.join(", "));
        }
        if let Some(t) = &self.tracking {
            self.render_tracking(&mut s, t);
        }
        if let Some(o) = &self.cylinder_offsets {
            let classes: Vec<String> = o
                .classes
                .iter()
                .map(|c| {
                    let of = match c.diameter_m {
                        Some(d) => format!(" for diameter {:.0} mm", d * 1e3),
                        None => String::new(),
                    };
                    format!("{:.1} mm{of} ({} samples)", c.offset_m * 1e3, c.samples)
                })
                .collect();
            let _ = writeln!(s, "  cylinder offset ({}): {}", o.mode, classes.join(", "));
        }
        if let Some(k) = self.odometry_scale {
            let _ = writeln!(s, "  odometry distance scale (learnt): {k:.4}");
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

impl Summary {
    /// The lost episodes and relocalizations, a line each.
    fn render_tracking(&self, s: &mut String, t: &Tracking) {
        let moment = |m: &LogMoment| {
            format!(
                "{:.3} s (scan {}, stamp {})",
                m.t_s,
                m.scan,
                seconds_exact(m.stamp_ns)
            )
        };
        for e in &t.lost_episodes {
            let regained = match (&e.regained, e.regained_by, e.duration_s) {
                (Some(r), Some(by), Some(d)) => {
                    format!("regained ({by}) at {} after {d:.3} s", moment(r))
                }
                _ => "not regained by the end".to_owned(),
            };
            let _ = writeln!(
                s,
                "  track lost at {}, {} scans; {regained}",
                moment(&e.lost),
                e.scans
            );
        }
        if t.lost_episodes_total > t.lost_episodes.len() {
            let _ = writeln!(
                s,
                "  ({} more lost episodes not listed)",
                t.lost_episodes_total - t.lost_episodes.len()
            );
        }
        if !t.relocalizations.is_empty() {
            let at: Vec<String> = t
                .relocalizations
                .iter()
                .map(|m| format!("{:.3} s", m.t_s))
                .collect();
            let more = t.relocalizations_total - t.relocalizations.len();
            let _ = writeln!(
                s,
                "  relocalized at {}{}",
                at.join(", "),
                if more > 0 {
                    format!(" ({more} more)")
                } else {
                    String::new()
                }
            );
        }
    }
}

/// A nanosecond time as seconds with all nine digits, for a stamp.
fn seconds_exact(ns: u64) -> String {
    format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000)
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
    use crate::core::correct::Corrected;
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

    const START: u64 = 1_700_000_000_000_000_000;

    /// Scan `k` of a log at 10 Hz: its log time 5 ms after its stamp.
    fn scan_time(k: usize) -> ScanTime {
        let stamp = START + 13_000_000 + k as u64 * 100_000_000;
        ScanTime {
            scan: k,
            log_time: stamp + 5_000_000,
            stamp,
        }
    }

    fn episodes_of(statuses: &[Status]) -> TrackEpisodes {
        let mut e = TrackEpisodes::default();
        for (k, &s) in statuses.iter().enumerate() {
            e.push(s, scan_time(k));
        }
        e
    }

    #[test]
    fn lost_episodes_run_from_the_first_lost_scan_to_the_next_corrected_one() {
        use Status::*;
        let e = episodes_of(&[
            Corrected,   // 0
            Predicted,   // 1: not lost
            Lost,        // 2: lost
            Lost,        // 3
            Predicted,   // 4: still lost
            Lost,        // 5
            Relocalized, // 6: regained
            Corrected,   // 7
            Relocalized, // 8: a consensus restart, not after a loss
            Lost,        // 9: lost again, to the end
            Lost,        // 10
        ]);
        assert_eq!(e.lost_episodes(), 2);
        let r = e.report(START);
        assert_eq!(r.log_start_ns, START);
        assert_eq!((r.lost_episodes_total, r.lost_episodes.len()), (2, 2));
        let first = &r.lost_episodes[0];
        assert_eq!(first.lost.scan, 2);
        assert_eq!(first.lost.stamp_ns, START + 213_000_000);
        assert_eq!(first.lost.log_time_ns, START + 218_000_000);
        assert_eq!(first.lost.t_s, 0.218);
        let regained = first.regained.unwrap();
        assert_eq!((regained.scan, regained.t_s), (6, 0.618));
        assert_eq!(first.regained_by, Some("relocalized"));
        assert_eq!(first.scans, 4);
        assert_eq!(first.duration_s, Some(0.4));
        // the second is still under way at the end
        let second = &r.lost_episodes[1];
        assert_eq!((second.lost.scan, second.scans), (9, 2));
        assert_eq!(
            (second.regained, second.regained_by, second.duration_s),
            (None, None, None)
        );
        // every relocalization, after a loss or not
        let at: Vec<usize> = r.relocalizations.iter().map(|m| m.scan).collect();
        assert_eq!(at, [6, 8]);
        assert_eq!(r.relocalizations_total, 2);
    }

    #[test]
    fn a_corrected_scan_regains_the_track_too_and_the_lecture_never_loses_it() {
        use Status::*;
        let r = episodes_of(&[Lost, Corrected]).report(START);
        assert_eq!(r.lost_episodes[0].regained_by, Some("corrected"));
        assert_eq!(
            (r.lost_episodes[0].lost.scan, r.lost_episodes[0].scans),
            (0, 1)
        );
        // times before the log's start (a scan logged early) are not negative
        assert_eq!(r.lost_episodes[0].lost.t_s, 0.018);
        assert_eq!(
            episodes_of(&[Lost]).report(u64::MAX).lost_episodes[0]
                .lost
                .t_s,
            0.0
        );
        let lecture = episodes_of(&[Corrected, TooFewPairs, Degenerate, TooFewPairs, Corrected]);
        assert_eq!(lecture, TrackEpisodes::default());
    }

    #[test]
    fn only_the_first_episodes_are_named_but_all_are_counted() {
        use Status::*;
        let statuses: Vec<Status> = (0..3 * 50)
            .map(|k| [Corrected, Lost, Relocalized][k % 3])
            .collect();
        let r = episodes_of(&statuses).report(START);
        assert_eq!(r.lost_episodes.len(), MAX_EPISODES);
        assert_eq!(r.lost_episodes_total, 50);
        assert_eq!(r.relocalizations.len(), MAX_EPISODES);
        assert_eq!(r.relocalizations_total, 50);
        assert_eq!(r.lost_episodes[19].lost.scan, 3 * 19 + 1);
        // an episode under way past the limit is counted, not listed
        let mut e = episodes_of(&statuses);
        e.push(Lost, scan_time(150));
        let r = e.report(START);
        assert_eq!(
            (r.lost_episodes.len(), r.lost_episodes_total),
            (MAX_EPISODES, 51)
        );
        let text = Summary {
            tracking: Some(r),
            ..Summary::default()
        }
        .render();
        assert!(
            text.contains("(31 more lost episodes not listed)"),
            "{text}"
        );
        assert!(text.contains("relocalized at 0.218 s, 0.518 s,"), "{text}");
        assert!(text.contains(" (30 more)\n"), "{text}");
    }

    /// A scan's result with `status` (the transform as the status says).
    fn corrected(status: Status) -> Corrected {
        use crate::core::correct::Alignment;
        use crate::core::estimate::{NoTransform, Similarity};
        use crate::core::geometry::Pose2;
        Corrected {
            alignment: Alignment {
                detections: 3,
                pairs: if status.corrected() { 3 } else { 0 },
                transform: if status.corrected() {
                    Ok(Similarity::IDENTITY)
                } else {
                    Err(NoTransform::TooFewPairs)
                },
                residual_rms: 0.01,
                spread_sq: 0.0,
                landmark_centroid: Point::origin(),
                paired: (0..3).map(|l| status.corrected().then_some(l)).collect(),
            },
            predicted: Pose2::identity(),
            map_from_child: Pose2::identity(),
            map_from_odom: Pose2::identity(),
            detections_map: Vec::new(),
            status,
            outliers: 0,
            covariance: [0.0; 36],
        }
    }

    #[test]
    fn the_summary_counts_scans_by_status_and_names_where_the_track_was_lost() {
        use Status::*;
        let mut s = Summary::new("in.mcap", "out.mcap");
        s.note_log_time(START);
        for (k, st) in [Corrected, Predicted, Lost, Lost, Relocalized, Corrected]
            .into_iter()
            .enumerate()
        {
            s.tally(&corrected(st).tally(), scan_time(k));
        }
        s.scans = 6;
        assert_eq!(
            s.statuses,
            StatusCounts {
                corrected: 2,
                too_few_pairs: 0,
                degenerate: 0,
                predicted: 1,
                lost: 2,
                relocalized: 1,
            }
        );
        assert_eq!((s.scans_corrected, s.scans_uncorrected), (3, 3));
        s.report_tracking();
        s.cylinder_offsets = Some(CylinderOffsets {
            mode: "auto",
            classes: vec![CylinderOffsetClass {
                diameter_m: Some(0.11),
                offset_m: 0.0551,
                samples: 321,
            }],
        });
        s.odometry_scale = Some(1.0213);
        let text = s.render();
        assert!(
            text.contains("  status: 2 corrected, 1 predicted, 2 lost, 1 relocalized\n"),
            "{text}"
        );
        assert!(
            text.contains("  track lost at 0.218 s (scan 2, stamp 1700000000.213000000), 2 scans; regained (relocalized) at 0.418 s (scan 4, stamp 1700000000.413000000) after 0.200 s\n"),
            "{text}"
        );
        assert!(text.contains("  relocalized at 0.418 s\n"), "{text}");
        assert!(
            text.contains("  cylinder offset (auto): 55.1 mm for diameter 110 mm (321 samples)\n"),
            "{text}"
        );
        assert!(
            text.contains("  odometry distance scale (learnt): 1.0213\n"),
            "{text}"
        );
        let j = serde_json::to_value(&s).unwrap();
        assert_eq!(j["statuses"]["lost"], 2);
        assert_eq!(j["tracking"]["lost_episodes"][0]["lost"]["t_s"], 0.218);
        assert_eq!(
            j["tracking"]["lost_episodes"][0]["regained_by"],
            "relocalized"
        );
        assert_eq!(j["cylinder_offsets"]["classes"][0]["samples"], 321);
        assert_eq!(j["odometry_scale"], 1.0213);
        assert!(j.get("episodes").is_none() && j.get("log_start").is_none());
    }

    #[test]
    fn the_lecture_summary_only_gains_the_status_counts() {
        use Status::*;
        let mut s = Summary::new("in.mcap", "out.mcap");
        for (k, st) in [Corrected, TooFewPairs, Degenerate, Corrected]
            .into_iter()
            .enumerate()
        {
            s.tally(&corrected(st).tally(), scan_time(k));
        }
        s.scans = 4;
        // the pipeline reports tracking and offsets for the robust method only
        let j = serde_json::to_value(&s).unwrap();
        assert!(
            j.get("tracking").is_none()
                && j.get("cylinder_offsets").is_none()
                && j.get("odometry_scale").is_none(),
            "{j}"
        );
        assert_eq!(j["statuses"]["too_few_pairs"], 1);
        let text = s.render();
        assert!(
            text.contains("  status: 2 corrected, 1 too few pairs, 1 degenerate\n"),
            "{text}"
        );
        assert!(!text.contains("lost") && !text.contains("offset"), "{text}");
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
