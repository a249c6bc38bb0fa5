//! `posefix import lego`: turns the lecture's LEGO robot log folder (see `shared/lego/README.md`)
//! into an MCAP that `posefix run` (and any ROS 2 tool) reads. [`lego`] parses the folder's
//! files (and holds the lecture robot's constants); [`lego_mcap`] builds the ROS 2 messages from
//! its records and writes them through [`crate::io::sink`].
//!
//! ```text
//! robot4_*.txt, robot_arena_landmarks.txt ─▶ lego::LegoLog ─▶ lego_mcap::lego_messages ─▶ sink
//! ```

pub mod lego;
pub mod lego_mcap;

pub use lego_mcap::{import_lego, ImportError, ImportOptions, ImportReport, Sync};
