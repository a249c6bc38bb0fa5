//! `posefix simulate`: flags to options, then the generator.

use super::Outcome;
use crate::cli::SimulateArgs;
use anyhow::{Context, Result};
use posefix::simulate::{write_simulation, SimulateOptions};

pub fn simulate(args: SimulateArgs) -> Result<Outcome> {
    let mut o = SimulateOptions {
        scans: args.scans,
        seed: args.seed,
        family: args.family,
        ..SimulateOptions::default()
    };
    if let Some(v) = args.beams {
        o.beams = v;
    }
    if let Some(v) = args.fov_deg {
        o.fov = v.to_radians();
    }
    if let Some(v) = args.range_noise {
        o.range_noise = v;
    }
    if let Some(v) = args.dropout {
        o.dropout = v;
    }
    if let Some(v) = args.landmarks {
        o.landmarks = v;
    }
    o.validate()?;
    let report = write_simulation(&o, &args.output)?;
    if let Some(path) = &args.landmarks_out {
        std::fs::write(path, posefix::landmarks::to_json(&report.landmarks))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let s = &report.stats;
    eprintln!(
        "posefix: simulated {} scans, {} odometry, {} ground truth ({:.0} s, {:.0} m driven; odometry ends {:.2} m off) -> {}",
        s.scans,
        s.odometry,
        s.ground_truth,
        s.duration_s,
        s.distance_m,
        s.final_position_error_m,
        args.output.display()
    );
    Ok(Outcome::Ok)
}
