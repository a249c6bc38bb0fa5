//! What a batch writes besides the outputs: one summary JSON per log (the run's
//! [`crate::summary::Summary`]) and the total [`BATCH_SUMMARY`], each renamed into place whole.

use super::{BatchOptions, BATCH_SUMMARY};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why a summary JSON could not be written, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    #[error("cannot write {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot move {} to {}", from.display(), to.display())]
    Move {
        from: PathBuf,
        to: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// How one log of a batch ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LogReport {
    pub input: String,
    pub output: String,
    pub summary: String,
    /// `done` (exit code 0), `warnings` (done, exit code 3), `failed` (1), `skipped` (already
    /// complete; the exit code is that of the run that made it).
    pub status: &'static str,
    pub exit_code: u8,
    /// The error of a failed log (naming the file), or why a skipped log was skipped.
    pub message: Option<String>,
    /// Why a failed log failed: `cannot_open`, `not_mcap`, `processing`, `cannot_write_summary`,
    /// `panic`.
    pub reason: Option<&'static str>,
    /// Why a log with an existing summary was done again (`--force`, or what its check found).
    pub redone_because: Option<String>,
    pub scans: u64,
    pub scans_corrected: u64,
    pub elapsed_s: f64,
    #[serde(skip)]
    pub skipped_records: BTreeMap<String, u64>,
}

/// The total of a batch, written as [`BATCH_SUMMARY`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BatchReport {
    pub output_dir: String,
    pub logs: usize,
    /// Corrected in this run (with or without warnings).
    pub done: usize,
    /// Of `done`, those with warnings (exit code 3).
    pub done_with_warnings: usize,
    pub failed: usize,
    /// Already complete, left as they were.
    pub skipped: usize,
    /// Scans in, and scans corrected of, every log complete after this run (done or skipped).
    pub scans: u64,
    pub scans_corrected: u64,
    /// Failed logs by reason (see [`LogReport::reason`]).
    pub failures_by_reason: BTreeMap<&'static str, usize>,
    /// Records and scans skipped inside the complete logs, by reason (as in each summary).
    pub skipped_records_by_reason: BTreeMap<String, u64>,
    /// The worst of the logs' exit codes (0 < 3 < 1).
    pub exit_code: u8,
    pub jobs: usize,
    pub threads_per_log: usize,
    pub wall_s: f64,
    pub per_log: Vec<LogReport>,
}

impl BatchReport {
    /// The total of the logs' reports, in the order given; `wall_s` is left 0.
    pub fn total(dir: &Path, options: &BatchOptions, per_log: Vec<LogReport>) -> BatchReport {
        let mut report = BatchReport {
            output_dir: dir.display().to_string(),
            logs: per_log.len(),
            done: 0,
            done_with_warnings: 0,
            failed: 0,
            skipped: 0,
            scans: 0,
            scans_corrected: 0,
            failures_by_reason: BTreeMap::new(),
            skipped_records_by_reason: BTreeMap::new(),
            exit_code: 0,
            jobs: options.jobs,
            threads_per_log: options.threads_per_log,
            wall_s: 0.0,
            per_log: Vec::new(),
        };
        for r in &per_log {
            match r.status {
                "done" => report.done += 1,
                "warnings" => {
                    report.done += 1;
                    report.done_with_warnings += 1;
                }
                "skipped" => report.skipped += 1,
                _ => report.failed += 1,
            }
            if let Some(reason) = r.reason {
                *report.failures_by_reason.entry(reason).or_insert(0) += 1;
            } else {
                report.scans += r.scans;
                report.scans_corrected += r.scans_corrected;
                for (k, n) in &r.skipped_records {
                    *report
                        .skipped_records_by_reason
                        .entry(k.clone())
                        .or_insert(0) += n;
                }
            }
            if severity(r.exit_code) > severity(report.exit_code) {
                report.exit_code = r.exit_code;
            }
        }
        report.per_log = per_log;
        report
    }

    /// One line for stderr.
    pub fn render(&self) -> String {
        format!(
            "posefix batch: {} logs: {} done ({} with warnings), {} failed, {} skipped (already complete); {} of {} scans corrected; {:.2} s; {}\n",
            self.logs,
            self.done,
            self.done_with_warnings,
            self.failed,
            self.skipped,
            self.scans_corrected,
            self.scans,
            self.wall_s,
            Path::new(&self.output_dir).join(BATCH_SUMMARY).display()
        )
    }
}

/// 0 < 3 < 1.
fn severity(code: u8) -> u8 {
    match code {
        0 => 0,
        3 => 1,
        _ => 2,
    }
}

/// Writes `value` as pretty JSON under a temporary name next to `path`, then renames it into
/// place: a reader sees the old file, or the whole new one.
pub fn write_json_atomically<T: Serialize>(path: &Path, value: &T) -> Result<(), ReportError> {
    let json = serde_json::to_string_pretty(value)? + "\n";
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "summary".into());
    let tmp = dir.join(format!(".{name}.posefix-{}.tmp", std::process::id()));
    let result = std::fs::write(&tmp, json)
        .map_err(|source| ReportError::Write {
            path: tmp.clone(),
            source,
        })
        .and_then(|()| {
            std::fs::rename(&tmp, path).map_err(|source| ReportError::Move {
                from: tmp.clone(),
                to: path.to_path_buf(),
                source,
            })
        });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
