//! `posefix eval`: read a posefix output back ([`posefix::io::readback`]), then
//! [`posefix::eval::evaluate`], printed as text or JSON.

use super::Outcome;
use crate::cli::EvalArgs;
use anyhow::{bail, Context, Result};
use posefix::eval::EvalParams;
use posefix::io::readback::read_run;
use std::io::Write;

pub fn eval(args: EvalArgs) -> Result<Outcome> {
    let params = eval_params(args.max_dt, args.delta)?;
    let log = read_run(&args.input, &args.topics.pose, &args.topics.truth)?;
    if log.truth.is_empty() {
        bail!(
            "{}: no ground truth on {} (PointStamped, PoseStamped or Odometry); name the topic with --truth TOPIC",
            log.name,
            log.truth_topic
        );
    }
    let evaluation = posefix::eval::evaluate(&log, &params);
    if evaluation.corrected.matched == 0 {
        bail!(
            "{}: no pose of {} has a ground-truth stamp on {} within {} s; allow more with --max-dt SECONDS",
            log.name,
            log.pose_topic,
            log.truth_topic,
            args.max_dt
        );
    }
    let text = if args.json {
        serde_json::to_string_pretty(&evaluation)? + "\n"
    } else {
        evaluation.render()
    };
    // not print!: it panics on a closed pipe (`posefix eval OUT | head`); main ends quietly
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .context("cannot write to stdout")?;
    Ok(Outcome::Ok)
}

/// Checks the flags and turns them into the evaluation's parameters.
pub(super) fn eval_params(max_dt: f64, delta: f64) -> Result<EvalParams> {
    if !(max_dt.is_finite() && max_dt >= 0.0) {
        bail!("--max-dt must be a number of seconds >= 0, found {max_dt}");
    }
    if !(delta.is_finite() && delta > 0.0) {
        bail!("--delta must be a distance in metres > 0, found {delta}");
    }
    Ok(EvalParams {
        max_dt_ns: (max_dt * 1e9).round() as u64,
        delta,
    })
}
