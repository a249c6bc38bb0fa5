//! posefix: landmark-based pose correction of robot logs.
//!
//! ```text
//! source ─▶ decode ─▶ detect ─▶ pair ─▶ estimate ─▶ correct ─▶ encode ─▶ sink
//! (io)      (codec)   (parallel per scan)  (fold in track mode)   (codec)  (io)
//!   └──────────── every input record is copied through ─────────────────┘
//! ```
//!
//! The stages in the middle are pure: they take values and return values. Only [`io`] touches
//! bytes and files, and only [`pipeline`] uses threads.

pub mod batch;
pub mod codec;
pub mod config;
pub mod core;
pub mod error;
pub mod eval;
pub mod family;
pub mod import;
pub mod io;
pub mod landmarks;
pub mod parallel;
pub mod pipeline;
pub mod plot;
pub mod progress;
pub mod run;
pub mod simulate;
pub mod summary;
pub mod viz;

/// The lecture robot's log format and constants, [`import::lego`], also at the crate root.
pub use import::lego;
