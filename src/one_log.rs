//! One log: [`correct_log`] opens the input, reads what its summary says up front (ids in use,
//! the landmark attachment) and runs the pipeline into the output. The call `posefix run IN -o
//! OUT` makes (`commands/run.rs`; [`correct_log_to_bag`] with `--bag`), and the one [`crate::batch`] makes for each log.

use crate::config::RunConfig;
use crate::io::source::{peek_summary, Source};
use crate::landmarks::LandmarkMap;
use crate::summary::Summary;
use std::path::{Path, PathBuf};

/// The output given is the input (the same path, or a link to the same file).
#[derive(Debug, thiserror::Error)]
#[error(
    "refusing to write the output over the input {} (same file as {})",
    input.display(),
    output.display()
)]
pub struct OverwriteError {
    pub input: PathBuf,
    pub output: PathBuf,
}

/// Corrects one log: `input` (a file, or `-` for stdin) into `output` (a file, or `-`).
pub fn correct_log(
    config: &RunConfig,
    landmarks: Option<LandmarkMap>,
    input: &Path,
    output: &Path,
) -> Result<Summary, crate::Error> {
    refuse_overwriting_input(input, output)?;
    let mut source = Source::open(input)?;
    let peek = if input == Path::new("-") {
        None
    } else {
        peek_summary(input, crate::pipeline::LANDMARKS_ATTACHMENT)
    };
    Ok(crate::pipeline::run_with(
        config,
        landmarks,
        peek,
        &mut source,
        output,
    )?)
}

/// Corrects one log into the rosbag2 bag folder `folder` (`--bag`): `folder/NAME_0.mcap` and
/// `folder/metadata.yaml`, the folder renamed into place when both are written (see
/// [`crate::io::bag`]). The summary's `output` is the folder.
pub fn correct_log_to_bag(
    config: &RunConfig,
    landmarks: Option<LandmarkMap>,
    input: &Path,
    folder: &Path,
) -> Result<Summary, crate::Error> {
    let mut summary = crate::io::bag::write_bag(folder, Some(input), |mcap| {
        correct_log(config, landmarks, input, mcap)
    })?;
    summary.output = folder.display().to_string();
    Ok(summary)
}

/// The output must not be the input: not the same path, nor a link to the same file.
pub fn refuse_overwriting_input(input: &Path, output: &Path) -> Result<(), OverwriteError> {
    if input == Path::new("-") || !output.exists() {
        return Ok(());
    }
    if same_file(input, output) {
        return Err(OverwriteError {
            input: input.to_path_buf(),
            output: output.to_path_buf(),
        });
    }
    Ok(())
}

/// Whether two existing paths are the same file (same canonical path, or same device and inode).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y || same_inode(&x, &y),
        _ => false,
    }
}

#[cfg(unix)]
fn same_inode(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_inode(_: &Path, _: &Path) -> bool {
    false
}
