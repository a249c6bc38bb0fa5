//! `posefix plot`: read a posefix output back, evaluate it, and draw it as SVG (or PNG by the
//! output's extension).

use super::eval::eval_params;
use super::Outcome;
use crate::cli::PlotArgs;
use anyhow::{Context, Result};
use posefix::io::readback::read_run;
use posefix::plot::{png_from_svg, render_svg, subtitle, PlotData};

pub fn plot(args: PlotArgs) -> Result<Outcome> {
    let params = eval_params(args.max_dt, 1.0)?;
    let log = read_run(&args.input, &args.topics.pose, &args.topics.truth)?;
    let evaluation = posefix::eval::evaluate(&log, &params);
    let odometry = posefix::eval::odometry_of(&log);
    let mut truth = log.truth.clone();
    truth.sort_by_key(|t| t.stamp);
    let file = args
        .input
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| log.name.clone());
    let title = format!("posefix: {file}");
    let summary = subtitle(&evaluation);
    let data = PlotData {
        title: &title,
        subtitle: &summary,
        landmarks: log.landmarks.as_ref(),
        truth: &truth,
        odometry: odometry.as_deref(),
        corrected: &log.poses,
        error_corrected: &evaluation.corrected.per_pose,
        error_odometry: evaluation
            .odometry
            .as_ref()
            .map(|o| o.per_pose.as_slice())
            .unwrap_or(&[]),
        alignments: &log.alignments,
    };
    let svg = render_svg(&data);
    let png = args
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    let bytes = if png {
        png_from_svg(&svg).map_err(|e| anyhow::anyhow!("{}: {e}", args.output.display()))?
    } else {
        svg.into_bytes()
    };
    std::fs::write(&args.output, bytes)
        .with_context(|| format!("cannot write {}", args.output.display()))?;
    Ok(Outcome::Ok)
}
