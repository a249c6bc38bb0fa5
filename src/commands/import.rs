//! `posefix import lego`: the lecture's text files to a ROS 2 MCAP.

use super::Outcome;
use crate::cli::ImportLegoArgs;
use anyhow::Result;
use posefix::import::{import_lego, ImportOptions};

pub fn lego(args: ImportLegoArgs) -> Result<Outcome> {
    let options = ImportOptions {
        sync: args.sync,
        epoch_ns: args.epoch.saturating_mul(1_000_000_000),
    };
    let report = import_lego(&args.dir, &args.output, &options)?;
    eprintln!(
        "posefix: imported {} -> {}: {} scans, {} joint states, {} ground-truth points ({} messages)",
        args.dir.display(),
        args.output.display(),
        report.scans,
        report.joint_states,
        report.ground_truth,
        report.messages
    );
    Ok(Outcome::Ok)
}
