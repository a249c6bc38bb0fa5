//! Many logs on one machine: `posefix run IN... -o DIR`.
//!
//! The plan (`plan.rs`, patterns in `glob.rs`: `expand`, `assign`, `plan`) turns the
//! command line's inputs (files, folders, glob patterns) into jobs, one per log, each with its
//! output and summary path under the output folder, and finds conflicts before anything runs.
//! The runner (here: [`run_batch`]) skips the logs found complete (`resume.rs`:
//! [`check_complete`]), corrects the others through [`crate::parallel::for_each_job`], each with
//! [`crate::one_log::correct_log`] (the call the single-log `posefix run` makes), and writes one
//! summary JSON per log and the total [`BATCH_SUMMARY`] (`report.rs`).
//!
//! **Naming.** A log `…/NAME.mcap` gives `DIR/NAME.mcap` (the input's file name) and
//! `DIR/NAME.summary.json` (the file name without its `.mcap` extension, plus
//! `.summary.json`); with `--bag`, the bag folder `DIR/NAME/` (`NAME/NAME_0.mcap` and
//! `NAME/metadata.yaml`, see [`crate::io::bag`]) instead of `DIR/NAME.mcap`. Two inputs with the same file name are refused before anything starts,
//! as is an output that would be its own input.
//!
//! **Resuming.** A log is skipped when its summary parses, names this input and this output,
//! is not older than the input, and the output is a complete MCAP file: the magic at both ends,
//! a footer whose summary section reads back with a matching CRC, and a Statistics record that
//! counts the messages the summary says were written. The output is renamed into place when
//! complete (see [`crate::io::sink`]), and the summary JSON is written under a temporary name
//! and renamed only after that, so "summary valid" implies "output complete"; an interrupted
//! batch leaves only temporary files (`.NAME.posefix-PID.tmp`), never a partial output or
//! summary under its final name.
//!
//! **Memory and cores.** `jobs` logs run at once; each log's pipeline gets
//! `max(1, threads / jobs)` worker threads and holds at most `2 · its threads + 2` chunks in
//! flight (see [`crate::pipeline`]), so the batch holds at most `jobs × (2 · threads_per_log + 2)`
//! chunks (and their decoded scans) plus two 1 MiB file buffers per log.

mod glob;
mod plan;
mod report;
mod resume;

pub use glob::glob;
pub use plan::{
    assign, assign_with, expand, has_glob_chars, is_batch, plan, plan_with, stem, summary_name,
    Job, PlanError,
};
pub use report::{write_json_atomically, BatchReport, LogReport, ReportError};
pub use resume::{check_complete, check_mcap_complete, Previous};

use crate::config::RunConfig;
use crate::error::Chain;
use crate::io::MAGIC;
use crate::landmarks::LandmarkMap;
use crate::one_log::{correct_log, correct_log_to_bag};
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The total of a batch, in the output folder.
pub const BATCH_SUMMARY: &str = "posefix-batch.json";

/// Why a batch could not run or report (a log that fails is in its report instead).
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error("cannot create the output folder {}", path.display())]
    OutputFolder {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The total could not be written.
    #[error(transparent)]
    Report(#[from] ReportError),
}

/// How a batch runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchOptions {
    /// Logs at the same time.
    pub jobs: usize,
    /// Worker threads of each log's pipeline.
    pub threads_per_log: usize,
    /// Redo complete logs too.
    pub force: bool,
    /// Print only errors.
    pub quiet: bool,
    /// Draw the overall progress bar (logs done of the total, scans per second) on stderr: set
    /// by the command when stderr is a terminal and not `--quiet`.
    pub progress: bool,
}

impl BatchOptions {
    /// `jobs` (default min(threads, logs)) and the threads shared out: `threads` in all (0: all
    /// cores), each log `max(1, threads / jobs)`.
    pub fn new(
        logs: usize,
        jobs: Option<usize>,
        threads: usize,
        force: bool,
        quiet: bool,
    ) -> BatchOptions {
        let total = if threads == 0 {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        } else {
            threads
        };
        let jobs = jobs.unwrap_or(total).min(logs).max(1);
        BatchOptions {
            jobs,
            threads_per_log: (total / jobs).max(1),
            force,
            quiet,
            progress: false,
        }
    }
}

/// Runs the jobs of a batch into `dir` (created), `options.jobs` at a time, and writes the
/// total `dir/posefix-batch.json`. A failed log does not stop the others. `config.threads` is
/// replaced by `options.threads_per_log`.
pub fn run_batch(
    config: &RunConfig,
    landmarks: Option<&LandmarkMap>,
    dir: &Path,
    jobs: &[Job],
    options: BatchOptions,
) -> Result<BatchReport, crate::Error> {
    let started = Instant::now();
    std::fs::create_dir_all(dir).map_err(|source| BatchError::OutputFolder {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut config = config.clone();
    config.threads = options.threads_per_log;
    let progress = options
        .progress
        .then(|| crate::progress::BatchProgress::new(jobs.len()));
    let per_log = crate::parallel::for_each_job(jobs, options.jobs, |_, job| {
        let report = run_job(&config, landmarks, job, options, progress.as_ref());
        if let Some(p) = &progress {
            // the rate counts the scans corrected in this run, not those of skipped logs
            p.log_done(if report.status == "skipped" {
                0
            } else {
                report.scans
            });
        }
        report
    });
    if let Some(p) = &progress {
        p.finish();
    }
    let mut report = BatchReport::total(dir, &options, per_log);
    report.wall_s = started.elapsed().as_secs_f64();
    write_json_atomically(&dir.join(BATCH_SUMMARY), &report).map_err(BatchError::from)?;
    Ok(report)
}

/// One log: skip it when complete (unless forced), else correct it, then write its summary.
fn run_job(
    config: &RunConfig,
    landmarks: Option<&LandmarkMap>,
    job: &Job,
    options: BatchOptions,
    progress: Option<&crate::progress::BatchProgress>,
) -> LogReport {
    let started = Instant::now();
    // above the batch's bar when there is one
    let print = |text: String| match progress {
        Some(p) => p.print(&text),
        None => eprint!("{text}"),
    };
    let mut report = LogReport {
        input: job.input.display().to_string(),
        output: job.output.display().to_string(),
        summary: job.summary.display().to_string(),
        status: "failed",
        exit_code: 1,
        message: None,
        reason: None,
        redone_because: None,
        scans: 0,
        scans_corrected: 0,
        elapsed_s: 0.0,
        skipped_records: BTreeMap::new(),
    };
    if options.force {
        if job.summary.exists() {
            report.redone_because = Some("--force".into());
        }
    } else {
        match check_complete(job) {
            Ok(previous) => {
                report.status = "skipped";
                report.exit_code = if previous.has_warnings { 3 } else { 0 };
                report.message = Some("already complete: output and summary checked".into());
                report.scans = previous.scans;
                report.scans_corrected = previous.scans_corrected;
                report.skipped_records = previous.skipped;
                if !options.quiet {
                    print(format!(
                        "posefix: {}: already complete, skipped ({})\n",
                        report.input, report.output
                    ));
                }
                return report;
            }
            Err(why) if job.summary.exists() => report.redone_because = Some(why),
            Err(_) => {}
        }
    }
    let fail = |mut report: LogReport, reason: &'static str, message: String| {
        if !message.contains(&report.input) {
            report.message = Some(format!("{}: {message}", report.input));
        } else {
            report.message = Some(message);
        }
        report.reason = Some(reason);
        report.elapsed_s = started.elapsed().as_secs_f64();
        print(format!(
            "posefix: error: {}\n",
            report.message.as_deref().unwrap_or_default()
        ));
        report
    };
    // the old summary goes first: from here until the new one is in place, none claims the output
    match std::fs::remove_file(&job.summary) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return fail(
                report,
                "cannot_write_summary",
                format!(
                    "cannot remove the old summary {}: {e}",
                    job.summary.display()
                ),
            )
        }
        _ => {}
    }
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        if job.bag {
            correct_log_to_bag(config, landmarks.cloned(), &job.input, &job.output)
        } else {
            correct_log(config, landmarks.cloned(), &job.input, &job.output)
        }
    }));
    let summary = match outcome {
        Ok(Ok(summary)) => summary,
        Ok(Err(e)) => return fail(report, classify_failure(&job.input), Chain(&e).to_string()),
        Err(panic) => {
            let what = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            return fail(report, "panic", format!("internal error (panic): {what}"));
        }
    };
    if let Err(e) = write_json_atomically(&job.summary, &summary) {
        return fail(report, "cannot_write_summary", Chain(&e).to_string());
    }
    if !options.quiet {
        print(summary.render());
    }
    let warnings = summary.has_warnings();
    report.status = if warnings { "warnings" } else { "done" };
    report.exit_code = if warnings { 3 } else { 0 };
    report.scans = summary.scans as u64;
    report.scans_corrected = summary.scans_corrected as u64;
    report.skipped_records = summary
        .skipped
        .iter()
        .map(|(k, n)| (k.to_string(), *n))
        .collect();
    report.elapsed_s = started.elapsed().as_secs_f64();
    report
}

/// Why a log failed, from its input: unreadable, not MCAP, or (readable MCAP) the processing.
fn classify_failure(input: &Path) -> &'static str {
    let mut head = Vec::with_capacity(8);
    match std::fs::File::open(input).and_then(|f| f.take(8).read_to_end(&mut head)) {
        Err(_) => "cannot_open",
        Ok(_) if head.as_slice() != MAGIC => "not_mcap",
        Ok(_) => "processing",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_share_the_threads() {
        let o = BatchOptions::new(10, None, 8, false, false);
        assert_eq!((o.jobs, o.threads_per_log), (8, 1));
        let o = BatchOptions::new(2, None, 8, false, false);
        assert_eq!((o.jobs, o.threads_per_log), (2, 4));
        let o = BatchOptions::new(5, Some(3), 8, false, false);
        assert_eq!((o.jobs, o.threads_per_log), (3, 2));
        let o = BatchOptions::new(5, Some(16), 4, false, false);
        assert_eq!((o.jobs, o.threads_per_log), (5, 1));
    }
}
