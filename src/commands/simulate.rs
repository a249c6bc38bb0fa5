//! `posefix simulate`: flags to options, then the generator.

use super::Outcome;
use crate::cli::SimulateArgs;
use anyhow::{Context, Result};
use posefix::simulate::{write_simulation, SimStats, SimulateOptions};

pub fn simulate(args: SimulateArgs) -> Result<Outcome> {
    let mut o = SimulateOptions {
        scans: args.scans,
        seed: args.seed,
        family: args.family,
        people: args.people,
        clutter: args.clutter,
        heading_jump_rate: args.heading_jumps,
        heading_jump_max: args.heading_jump_max,
        slip_rate: args.slips,
        slip_max: args.slip_max,
        kidnap_at: args.kidnap_at,
        ..SimulateOptions::default()
    };
    if let Some(v) = args.beams {
        o.beams = v;
    }
    if let Some(v) = args.fov_deg {
        o.fov = v.to_radians();
    }
    if let Some(v) = args.fov {
        o.fov = v;
    }
    if let Some(v) = args.arena_width {
        o.arena_width = v;
    }
    if let Some(v) = args.arena_height {
        o.arena_height = v;
    }
    if let Some(v) = args.kidnap_fraction {
        o.kidnap_fraction = v;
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
        "posefix: simulated {} scans, {} odometry, {} ground truth ({:.0} s, {:.0} m driven; odometry ends {:.2} m off){} -> {}",
        s.scans,
        s.odometry,
        s.ground_truth,
        s.duration_s,
        s.distance_m,
        s.final_position_error_m,
        hard_cases(s, o.epoch_ns),
        args.output.display()
    );
    Ok(Outcome::Ok)
}

/// What the hard cases did, for the summary line: empty when they are off.
fn hard_cases(s: &SimStats, epoch_ns: u64) -> String {
    let mut parts = Vec::new();
    if s.people > 0 {
        parts.push(format!("{} people", s.people));
    }
    if s.clutter > 0 {
        parts.push(format!("{} clutter", s.clutter));
    }
    if s.heading_jumps > 0 {
        parts.push(format!("{} heading jumps", s.heading_jumps));
    }
    if s.slips > 0 {
        parts.push(format!("{} slips", s.slips));
    }
    if let Some(t) = s.kidnap_ns {
        parts.push(format!(
            "kidnapped at {:.3} s",
            t.saturating_sub(epoch_ns) as f64 * 1e-9
        ));
    }
    if parts.is_empty() {
        String::new()
    } else {
        format!("; {}", parts.join(", "))
    }
}
