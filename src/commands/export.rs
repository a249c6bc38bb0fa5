//! `posefix export`: read a posefix output back ([`posefix::io::readback`]), take one of its
//! trajectories and write it as text ([`posefix::export`]) to a file or stdout.

use super::Outcome;
use crate::cli::ExportArgs;
use anyhow::{Context, Result};
use posefix::export::{render, trajectory};
use posefix::io::readback::read_run;
use std::io::Write;
use std::path::Path;

pub fn export(args: ExportArgs) -> Result<Outcome> {
    let log = read_run(&args.input, &args.topics.pose, &args.topics.truth)?;
    let poses = trajectory(&log, args.which)?;
    let text = render(args.format, &poses);
    if args.output == Path::new("-") {
        let mut out = std::io::stdout().lock();
        out.write_all(text.as_bytes())
            .and_then(|()| out.flush())
            .context("cannot write the trajectory to stdout")?;
    } else {
        std::fs::write(&args.output, text)
            .with_context(|| format!("cannot write {}", args.output.display()))?;
    }
    Ok(Outcome::Ok)
}
