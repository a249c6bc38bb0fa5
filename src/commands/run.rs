//! `posefix run`: flags over config file over defaults, then the pipeline.

use super::Outcome;
use crate::cli::RunArgs;
use crate::config::RunConfig;
use crate::io::source::{peek_summary, Source};
use anyhow::{bail, Context, Result};
use std::path::Path;

/// Applies the flags over the config file (or the defaults).
pub fn config_from_args(args: &RunArgs) -> Result<RunConfig> {
    let mut c = match &args.config {
        Some(path) => RunConfig::from_path(path)?,
        None => RunConfig::default(),
    };
    macro_rules! set {
        ($($field:ident),*) => {$( if let Some(v) = &args.$field { c.$field = v.clone(); } )*};
    }
    set!(
        mode,
        threads,
        depth_jump,
        cylinder_offset,
        min_range,
        max_pair_distance,
        wheel_radius,
        wheel_base,
        scanner_offset,
        left_joint,
        right_joint,
        max_odom_gap,
        map_frame,
        odom_frame
    );
    macro_rules! set_opt {
        ($($field:ident),*) => {$( if args.$field.is_some() { c.$field = args.$field.clone(); } )*};
    }
    set_opt!(scan_topic, odom_topic, truth_topic, initial_pose, landmarks);
    if args.similarity {
        c.similarity = true;
    }
    if args.strict {
        c.strict = true;
    }
    if args.only_new {
        c.only_new = true;
    }
    let origin = args
        .config
        .as_ref()
        .map(|p| format!(" (in {})", p.display()))
        .unwrap_or_default();
    c.validate()
        .map_err(|e| anyhow::anyhow!("invalid parameter{origin}: {e}"))?;
    Ok(c)
}

pub fn run(args: RunArgs) -> Result<Outcome> {
    let config = config_from_args(&args)?;
    let landmarks = match &config.landmarks {
        Some(path) => Some(crate::landmarks::from_path(path)?),
        None => None,
    };
    refuse_overwriting_input(&args.input, &args.output)?;
    let mut source = Source::open(&args.input)?;
    let peek = if args.input == Path::new("-") {
        None
    } else {
        peek_summary(&args.input, crate::pipeline::LANDMARKS_ATTACHMENT)
    };
    let summary = crate::pipeline::run_with(&config, landmarks, peek, &mut source, &args.output)?;
    if let Some(path) = &args.summary {
        let json = serde_json::to_string_pretty(&summary)? + "\n";
        std::fs::write(path, json)
            .with_context(|| format!("cannot write summary {}", path.display()))?;
    }
    if !args.quiet {
        eprint!("{}", summary.render());
    }
    Ok(if summary.has_warnings() {
        Outcome::Warnings
    } else {
        Outcome::Ok
    })
}

/// The output must not be the input: not the same path, nor a link to the same file.
fn refuse_overwriting_input(input: &Path, output: &Path) -> Result<()> {
    if input == Path::new("-") || !output.exists() {
        return Ok(());
    }
    let same = match (std::fs::canonicalize(input), std::fs::canonicalize(output)) {
        (Ok(a), Ok(b)) => a == b || same_file(&a, &b),
        _ => false,
    };
    if same {
        bail!(
            "refusing to write the output over the input {} (same file as {})",
            input.display(),
            output.display()
        );
    }
    Ok(())
}

#[cfg(unix)]
fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_: &Path, _: &Path) -> bool {
    false
}
