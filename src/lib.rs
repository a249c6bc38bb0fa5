//! posefix: landmark-based pose correction of robot logs (MCAP).
//!
//! ```text
//! io::source ─▶ pipeline::worker ─▶ core::stream ─▶ core::{pair, estimate, correct} ─▶ family ─▶ io::sink
//! (records)     (decode, detect,     (scans lined     (the fold in track mode,          (encode)   (chunks)
//!                on the pool)         up with odom)    parallel in estimate mode)
//!    └──────────────────── every input record is copied through as it is ─────────────────────┘
//! ```
//!
//! The stages of [`core`] are pure: they take values and return values. The logs are read and
//! written through [`io`] (a batch only peeks at a failed input's first bytes, to say why it
//! failed); the other files are read where they are parsed (the config, the landmark map, the
//! LEGO log's text files), and a batch writes its summaries and its total itself ([`batch`]).
//! Only [`parallel`] starts threads.
//!
//! # The library
//!
//! [`run`] corrects one log file into another, as `posefix run IN -o OUT` does; [`run_bytes`]
//! does the same in memory. Both take a [`RunConfig`] (the defaults, a TOML file through
//! [`RunConfig::from_path`], or fields set in code) and return the run's [`Summary`], or an
//! [`Error`] naming the file and what is wrong with it (`{:#}` prints it with its causes).
//!
//! ```no_run
//! let config = posefix::RunConfig {
//!     max_pair_distance: 0.3,
//!     ..posefix::RunConfig::default()
//! };
//! let summary = posefix::run("drive.mcap".as_ref(), "drive.corrected.mcap".as_ref(), &config)?;
//! println!("{} of {} scans corrected", summary.scans_corrected, summary.scans);
//! # Ok::<(), posefix::Error>(())
//! ```
//!
//! The values that flow between the stages are in [`core::model`] and [`core::geometry`]; the
//! landmark map is a [`LandmarkMap`] ([`landmarks::from_path`] reads JSON, CSV and the lecture's
//! text); [`io::source`] and [`io::readback`] read logs and posefix's outputs. The other
//! modules are the parts the command line is built from, public for it and the tests but not
//! documented here.

// The library's API: the front door below, the parameters, the model's values, the map, the
// summary, and the readers of logs and outputs.
pub mod config;
pub mod core;
pub mod error;
pub mod family;
pub mod io;
pub mod landmarks;
pub mod summary;

// The parts the command line, the tests, the benchmark and the fuzz targets are built from:
// public for them, not documented as the library's API.
#[doc(hidden)]
pub mod batch;
#[doc(hidden)]
pub mod codec;
#[doc(hidden)]
pub mod eval;
#[doc(hidden)]
pub mod export;
#[doc(hidden)]
pub mod import;
#[doc(hidden)]
pub mod one_log;
#[doc(hidden)]
pub mod parallel;
#[doc(hidden)]
pub mod pipeline;
#[doc(hidden)]
pub mod plot;
#[doc(hidden)]
pub mod progress;
#[doc(hidden)]
pub mod simulate;
#[doc(hidden)]
pub mod viz;

/// The lecture robot's log format and constants, [`import::lego`], also at the crate root.
pub use import::lego;

pub use config::{Mode, RunConfig};
pub use core::geometry::{Point, Pose2};
pub use error::Error;
pub use family::Family;
pub use landmarks::{Landmark, LandmarkMap};
pub use summary::Summary;

use std::path::Path;

/// Corrects the log `input` (a file, or `-` for stdin) into `output` (a file, or `-` for
/// stdout), as `posefix run INPUT -o OUTPUT` does: the landmark map comes from
/// `config.landmarks`, else from the input's `landmarks.json` attachment.
pub fn run(input: &Path, output: &Path, config: &RunConfig) -> Result<Summary, Error> {
    let landmarks = config
        .landmarks
        .as_deref()
        .map(landmarks::from_path)
        .transpose()?;
    one_log::correct_log(config, landmarks, input, output)
}

/// Corrects a log held in memory and returns the output's bytes with the summary: the same
/// bytes [`run`] writes into a file.
pub fn run_bytes(input: &[u8], config: &RunConfig) -> Result<(Summary, Vec<u8>), Error> {
    let landmarks = config
        .landmarks
        .as_deref()
        .map(landmarks::from_path)
        .transpose()?;
    let peek = io::source::peek_summary_bytes(input, pipeline::LANDMARKS_ATTACHMENT);
    let reader = Box::new(std::io::Cursor::new(input.to_vec()));
    let mut source =
        io::source::Source::from_reader("<memory>".into(), reader, Some(input.len() as u64))?;
    Ok(pipeline::run_into(
        config,
        landmarks,
        peek,
        &mut source,
        Vec::new(),
    )?)
}
