//! The progress bars of long runs: of one log, bytes of input read of the total, scans per
//! second, time left ([`Progress`]); of a batch, logs done of the total and scans per second
//! ([`BatchProgress`]). Only on a terminal, never with `--quiet` (the command decides).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::time::{Duration, Instant};

/// Redraws at most this often.
const TICK: Duration = Duration::from_millis(100);

pub struct Progress {
    bar: ProgressBar,
    started: Instant,
    last: Instant,
}

impl Progress {
    /// `total`: the input's size when known (a file; not a pipe).
    pub fn new(total: Option<u64>) -> Progress {
        let bar = match total {
            Some(n) => ProgressBar::with_draw_target(Some(n), ProgressDrawTarget::stderr()),
            None => ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr()),
        };
        let template = if total.is_some() {
            "{bar:30} {bytes}/{total_bytes} {msg} eta {eta}"
        } else {
            "{spinner} {bytes} {msg}"
        };
        bar.set_style(ProgressStyle::with_template(template).expect("a valid template"));
        let now = Instant::now();
        // the first update draws at once
        Progress {
            bar,
            started: now,
            last: now.checked_sub(TICK).unwrap_or(now),
        }
    }

    /// Notes that `bytes` of the input were read and `scans` scans seen.
    pub fn update(&mut self, bytes: u64, scans: usize) {
        let now = Instant::now();
        if now.duration_since(self.last) < TICK {
            return;
        }
        self.last = now;
        let secs = now.duration_since(self.started).as_secs_f64().max(1e-3);
        self.bar.set_position(bytes);
        self.bar
            .set_message(format!("{scans} scans, {:.0} scans/s", scans as f64 / secs));
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// The overall bar of a batch: logs done (corrected, skipped or failed) of the total, the scans
/// of the logs done and their rate since the batch started. Shared by the batch's workers; the
/// lines a log prints go above it ([`BatchProgress::print`]).
pub struct BatchProgress {
    bar: ProgressBar,
    started: Instant,
    scans: std::sync::atomic::AtomicU64,
}

impl BatchProgress {
    pub fn new(logs: usize) -> BatchProgress {
        let bar = ProgressBar::with_draw_target(Some(logs as u64), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} logs, {msg}, eta {eta}")
                .expect("a valid template"),
        );
        bar.set_message("0 scans, 0 scans/s");
        bar.tick();
        BatchProgress {
            bar,
            started: Instant::now(),
            scans: std::sync::atomic::AtomicU64::new(0),
        }
    }

    /// Notes a log done with its `scans`.
    pub fn log_done(&self, scans: u64) {
        use std::sync::atomic::Ordering;
        let total = self.scans.fetch_add(scans, Ordering::Relaxed) + scans;
        let secs = self.started.elapsed().as_secs_f64().max(1e-3);
        self.bar
            .set_message(format!("{total} scans, {:.0} scans/s", total as f64 / secs));
        self.bar.inc(1);
    }

    /// Prints `text` on stderr above the bar.
    pub fn print(&self, text: &str) {
        self.bar.suspend(|| eprint!("{text}"));
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
