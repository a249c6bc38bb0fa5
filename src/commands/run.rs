//! `posefix run`: flags over config file over defaults, then the pipeline.

use super::Outcome;
use crate::cli::RunArgs;
use anyhow::{bail, Context, Result};
use posefix::batch;
use posefix::config::RunConfig;
use std::io::{IsTerminal, Write};
use std::path::Path;

/// Applies the flags over the config file (or the defaults).
pub fn config_from_args(args: &RunArgs) -> Result<RunConfig> {
    let mut c = match &args.config {
        Some(path) => RunConfig::from_path(path)?,
        None => RunConfig::default(),
    };
    for (key, text) in &args.parameters.0 {
        c.set(key, text)
            .map_err(|e| anyhow::anyhow!("--{}: {e}", key.replace('_', "-")))?;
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
    let warnings_ok = args.warnings_ok;
    // with --bag, an existing bag folder as -o is the output of one log, replaced
    let one_bag = args.bag
        && args.inputs.len() == 1
        && args.inputs[0].is_file()
        && posefix::io::bag::is_bag_folder(&args.output);
    if args.bag && args.output == Path::new("-") {
        return Err(usage_error(
            "--bag writes a folder (the MCAP and metadata.yaml): give -o FOLDER, not -o -",
        ));
    }
    let outcome = if !one_bag && batch::is_batch(&args.inputs, &args.output) {
        run_many(args)?
    } else {
        run_one(args)?
    };
    // --warnings-ok: a run that finished with warnings counts as done
    Ok(match outcome {
        Outcome::Warnings if warnings_ok => Outcome::Ok,
        outcome => outcome,
    })
}

/// `posefix run IN -o OUT`: one log.
fn run_one(args: RunArgs) -> Result<Outcome> {
    let stdout = Path::new("-");
    if args.summary.as_deref() == Some(stdout) && args.output == stdout {
        return Err(usage_error(
            "--summary - and -o - would both write to stdout: give one of them a file",
        ));
    }
    let input = &args.inputs[0];
    let mut config = config_from_args(&args)?;
    refuse_foxglove_bag(&args, &config)?;
    config.progress = !args.quiet && std::io::stderr().is_terminal();
    let landmarks = match &config.landmarks {
        Some(path) => Some(posefix::landmarks::from_path(path)?),
        None => None,
    };
    let summary = if args.bag {
        posefix::one_log::correct_log_to_bag(&config, landmarks, input, &args.output)?
    } else {
        posefix::one_log::correct_log(&config, landmarks, input, &args.output)?
    };
    if let Some(path) = &args.summary {
        let json = serde_json::to_string_pretty(&summary)? + "\n";
        if path == stdout {
            let mut out = std::io::stdout().lock();
            out.write_all(json.as_bytes())
                .and_then(|()| out.flush())
                .context("cannot write the summary to stdout")?;
        } else {
            std::fs::write(path, json)
                .with_context(|| format!("cannot write summary {}", path.display()))?;
        }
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

/// `posefix run IN... -o DIR`: the plan first (its problems are usage errors, exit code 2,
/// before anything runs), then every log; the exit code is the worst of the logs'.
fn run_many(args: RunArgs) -> Result<Outcome> {
    if args.summary.is_some() {
        return Err(usage_error(
            "--summary is for one log; a batch writes DIR/<name>.summary.json per log and the total DIR/posefix-batch.json",
        ));
    }
    if args.output == Path::new("-") {
        return Err(usage_error(
            "a batch writes into a folder: give -o DIR, not -o -",
        ));
    }
    let jobs =
        batch::plan_with(&args.inputs, &args.output, args.bag).map_err(|e| usage_error(&e.0))?;
    let config = config_from_args(&args)?;
    refuse_foxglove_bag(&args, &config)?;
    let landmarks = match &config.landmarks {
        Some(path) => Some(posefix::landmarks::from_path(path)?),
        None => None,
    };
    let mut options = batch::BatchOptions::new(
        jobs.len(),
        args.jobs.map(|n| n as usize),
        config.threads,
        args.force,
        args.quiet,
    );
    options.progress = !args.quiet && std::io::stderr().is_terminal();
    let dir = std::path::absolute(&args.output)
        .with_context(|| format!("cannot resolve {}", args.output.display()))?;
    let report = batch::run_batch(&config, landmarks.as_ref(), &dir, &jobs, options)?;
    if !args.quiet {
        eprint!("{}", report.render());
    }
    match report.exit_code {
        0 => Ok(Outcome::Ok),
        3 => Ok(Outcome::Warnings),
        _ => bail!(
            "{} of {} logs failed (see {})",
            report.failed,
            report.logs,
            dir.join(batch::BATCH_SUMMARY).display()
        ),
    }
}

/// `--bag` with a Foxglove output family: a rosbag2 bag holds ROS 2 topics only (see
/// `posefix::io::bag`), refused before anything runs.
fn refuse_foxglove_bag(args: &RunArgs, config: &RunConfig) -> Result<()> {
    match config.output_family {
        Some(family) if args.bag && family != posefix::Family::Ros2 => Err(usage_error(
            "--bag writes a rosbag2 bag, which holds ROS 2 topics only: drop --bag or --output-family",
        )),
        _ => Ok(()),
    }
}

/// A usage error (exit code 2), printed by `main` the way clap prints its own.
fn usage_error(message: &str) -> anyhow::Error {
    super::UsageError(message.to_owned()).into()
}
