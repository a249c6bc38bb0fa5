//! What a run did: counts of scans and records by outcome and reason, the fit statistics, and
//! the position error against the ground truth when the log has one. Printed on stderr at the
//! end, and written as JSON with `--summary`.

use crate::correct::Corrected;
use crate::geometry::Point;
use crate::model::TruthSample;
use crate::odometry::{OdomSample, OdomTrack};
use serde::Serialize;
use std::collections::BTreeMap;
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

impl ErrorStats {
    pub fn of(errors: &[f64]) -> Option<ErrorStats> {
        if errors.is_empty() {
            return None;
        }
        let n = errors.len() as f64;
        Some(ErrorStats {
            matched: errors.len(),
            mean: errors.iter().sum::<f64>() / n,
            rms: (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
            max: errors.iter().cloned().fold(0.0, f64::max),
        })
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

    /// The error of the corrected and the odometry-only positions against the ground truth,
    /// matched by stamp: exact when a truth sample has the stamp, else interpolated between the
    /// two around it when they are at most `max_gap_ns` apart.
    pub fn add_truth_errors(
        &mut self,
        positions: &[TrackedPosition],
        truth: &[TruthSample],
        max_gap_ns: u64,
    ) {
        let truth_track = OdomTrack::new(
            truth
                .iter()
                .map(|t| OdomSample {
                    stamp: t.stamp,
                    odom_from_child: crate::geometry::pose(t.position.x, t.position.y, 0.0),
                })
                .collect(),
        );
        let (mut err_corr, mut err_odom) = (Vec::new(), Vec::new());
        for p in positions {
            if let Ok(t) = truth_track.at(p.stamp, max_gap_ns) {
                let t = Point::from(t.translation.vector);
                err_corr.push((p.corrected - t).norm());
                err_odom.push((p.odometry - t).norm());
            }
        }
        self.error_corrected = ErrorStats::of(&err_corr);
        self.error_odometry = ErrorStats::of(&err_odom);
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
