//! The command line, as clap structs only. [`crate::commands`] turns them into validated
//! configs; the library never sees these types.

use posefix::config::{Choice, Mode};
use posefix::import::Sync;
use posefix::io::mcap_writer::Compression;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// Landmark-based pose correction of robot logs (MCAP).
#[derive(Debug, Parser)]
#[command(name = "posefix", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
// parsed once per process: the size of the largest arguments does not matter
#[allow(clippy::large_enum_variant)]
pub enum Command {
    /// Correct the poses of a log: detect landmarks in every scan, align them with the map, and
    /// write the input with the corrected poses as new channels.
    Run(RunArgs),
    /// Generate a realistic log (ROS 2, or Foxglove schemas with --family): an arena with
    /// cylinder landmarks, a robot driving a smooth path, ray-cast scans, drifting odometry at a
    /// higher rate, ground truth.
    Simulate(SimulateArgs),
    /// Convert a log from another format into a ROS 2 MCAP.
    Import {
        #[command(subcommand)]
        format: ImportFormat,
    },
    /// Evaluate a posefix output against its ground truth, as evo does: absolute and relative
    /// pose error of the corrected poses and of the odometry alone.
    Eval(EvalArgs),
    /// Draw a posefix output as SVG or PNG: the map, the odometry, corrected and true paths, and
    /// the error and pairs per scan over time.
    Plot(PlotArgs),
}

/// Flags of `posefix simulate`; defaults in brackets.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Output MCAP file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Number of scans, at 10 Hz.
    #[arg(long, default_value_t = 600)]
    pub scans: usize,
    /// Seed of every random choice: the same seed gives the same bytes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Laser beams per scan (default 360).
    #[arg(long)]
    pub beams: Option<usize>,
    /// Field of view, degrees (default 360).
    #[arg(long)]
    pub fov_deg: Option<f64>,
    /// Standard deviation of the range noise, metres (default 0.01).
    #[arg(long)]
    pub range_noise: Option<f64>,
    /// Probability that a reading is dropped (written as +inf, no return) (default 0.01).
    #[arg(long)]
    pub dropout: Option<f64>,
    /// Number of cylinder landmarks (default 8).
    #[arg(long)]
    pub landmarks: Option<usize>,
    /// Also write the landmark map as JSON to this file.
    #[arg(long)]
    pub landmarks_out: Option<PathBuf>,
    /// Family of the log: ROS 2, or the same values in Foxglove schemas (scans as
    /// foxglove.LaserScan; odometry, ground truth and initial pose as foxglove.PoseInFrame)
    /// (default ros2).
    #[arg(long, value_enum, default_value = "ros2", hide_default_value = true)]
    pub family: posefix::family::Family,
}

#[derive(Debug, Subcommand)]
pub enum ImportFormat {
    /// The LEGO robot log of Claus Brenner's SLAM lectures (a folder with robot4_motors.txt,
    /// robot4_scan.txt, robot4_reference.txt and robot_arena_landmarks.txt).
    Lego(ImportLegoArgs),
}

#[derive(Debug, Args)]
pub struct ImportLegoArgs {
    /// Folder holding the four text files.
    pub dir: PathBuf,
    /// Output MCAP file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Stamps of the motor and reference records: `index` gives record i scan i's stamp (as the
    /// lecture pairs them), `timestamps` keeps their own times.
    #[arg(long, value_enum, default_value_t = Sync::Index)]
    pub sync: Sync,
    /// Seconds since the Unix epoch at which the files' millisecond clock starts.
    #[arg(long, default_value_t = 0)]
    pub epoch: u64,
}

/// Flags of `posefix run`. Each parameter flag overrides the config file's key of the same name
/// (with `_` for `-`); see README.md for every key, default and unit.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Input MCAP file; or several inputs, folders (every *.mcap inside, recursively) and glob
    /// patterns (`logs/*.mcap`, `logs/**/*.mcap`) for a batch into the folder OUTPUT.
    #[arg(required = true, num_args = 1..)]
    pub inputs: Vec<PathBuf>,
    /// Output MCAP file (written under a temporary name, renamed when complete); for a batch,
    /// the output folder: `DIR/<input file name>`, `DIR/<stem>.summary.json`, DIR/posefix-batch.json.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Batch: redo every log, also those whose output and summary are already complete.
    #[arg(long)]
    pub force: bool,
    /// Batch: logs corrected at the same time (default: min(cores, logs)); the threads are
    /// shared out, each log getting max(1, threads / jobs).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub jobs: Option<u32>,
    /// Landmark map: JSON, CSV (header `x,y[,id][,diameter]`) in metres, or the lecture's
    /// `L C x y d` text in mm. Default: the input's landmarks.json attachment.
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// TOML file with any of the parameters below.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also write the run's summary as JSON to this file.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Print nothing on stderr but errors.
    #[arg(short, long)]
    pub quiet: bool,
    /// A chunk that does not decompress or fails its CRC is an error (default: skipped,
    /// reported, exit code 3).
    #[arg(long)]
    pub strict: bool,
    /// Write only the new channels: a side file that Foxglove opens next to the input.
    #[arg(long)]
    pub only_new: bool,
    /// Compression of the chunks of the new channels (the input's chunks are copied as they
    /// are) (default zstd).
    #[arg(long, value_parser = choice::<Compression>())]
    pub compression: Option<Compression>,

    /// track: corrections feed the next scan (default); estimate: every scan on its own.
    #[arg(long, value_parser = choice::<Mode>())]
    pub mode: Option<Mode>,
    /// Estimate the scale too (similarity transform) instead of a rigid motion.
    #[arg(long)]
    pub similarity: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Topic of the laser scans (default: the first sensor_msgs/msg/LaserScan channel).
    #[arg(long)]
    pub scan_topic: Option<String>,
    /// Topic of the odometry, Odometry or JointState (default: the first Odometry channel, else
    /// the first JointState channel).
    #[arg(long)]
    pub odom_topic: Option<String>,
    /// Topic of the ground truth, PointStamped or PoseStamped (default: /ground_truth).
    #[arg(long)]
    pub truth_topic: Option<String>,
    /// Initial map pose of the odometry's child frame, metres and radians (default: the first
    /// /initialpose message, else odom = map).
    #[arg(long, value_name = "X,Y,YAW", value_parser = parse_pose, allow_hyphen_values = true)]
    pub initial_pose: Option<[f64; 3]>,
    /// Scan derivative, metres per beam, that counts as a cylinder edge (default 0.1).
    #[arg(long)]
    pub depth_jump: Option<f64>,
    /// From a cylinder's surface to its centre, metres (default 0.09).
    #[arg(long)]
    pub cylinder_offset: Option<f64>,
    /// Readings below this are invalid, on top of the scan's range_min, metres (default 0).
    #[arg(long)]
    pub min_range: Option<f64>,
    /// Pair a detection with the closest landmark only within this distance, metres (default 0.4).
    #[arg(long)]
    pub max_pair_distance: Option<f64>,
    /// Wheel odometry: travel per radian of wheel rotation, metres (default 0.019996: the lecture's 0.349 mm per degree).
    #[arg(long)]
    pub wheel_radius: Option<f64>,
    /// Wheel odometry: distance between the wheels, metres (default 0.15).
    #[arg(long)]
    pub wheel_base: Option<f64>,
    /// Wheel odometry: the scanner sits this far ahead of the axle, metres (default 0.03).
    #[arg(long)]
    pub scanner_offset: Option<f64>,
    /// JointState name of the left wheel (default wheel_left_joint).
    #[arg(long)]
    pub left_joint: Option<String>,
    /// JointState name of the right wheel (default wheel_right_joint).
    #[arg(long)]
    pub right_joint: Option<String>,
    /// Skip a scan inside an odometry gap longer than this, seconds (default 0.5).
    #[arg(long)]
    pub max_odom_gap: Option<f64>,
    /// Frame of the map and the corrected poses (default map).
    #[arg(long)]
    pub map_frame: Option<String>,
    /// Frame of the odometry (default odom).
    #[arg(long)]
    pub odom_frame: Option<String>,
    /// Frame of the robot: child of odom in /tf odometry, parent of the laser mount (default base_link).
    #[arg(long)]
    pub base_frame: Option<String>,
    /// Family of the output channels (default: the family of the scans).
    #[arg(long, value_enum)]
    pub output_family: Option<posefix::family::Family>,
}

/// Flags of `posefix eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A posefix output (MCAP).
    pub input: PathBuf,
    /// Topic of the ground truth: PointStamped, PoseStamped, PoseWithCovarianceStamped or
    /// Odometry (the heading errors need one with a heading).
    #[arg(long, default_value = "/ground_truth")]
    pub truth: String,
    /// Topic of the poses to evaluate: PoseWithCovarianceStamped, PoseStamped or Odometry.
    #[arg(long, default_value = "/posefix/pose")]
    pub pose: String,
    /// Match a pose with the truth sample of the nearest stamp only within this, seconds.
    #[arg(long, default_value_t = 0.01)]
    pub max_dt: f64,
    /// Travelled truth distance of the relative pose error, metres.
    #[arg(long, default_value_t = 1.0)]
    pub delta: f64,
    /// Print the evaluation as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Flags of `posefix plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// A posefix output (MCAP).
    pub input: PathBuf,
    /// Picture to write: SVG, or PNG when the name ends in `.png`.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Topic of the ground truth (as for eval).
    #[arg(long, default_value = "/ground_truth")]
    pub truth: String,
    /// Topic of the corrected poses (as for eval).
    #[arg(long, default_value = "/posefix/pose")]
    pub pose: String,
    /// Match a pose with the truth sample of the nearest stamp only within this, seconds.
    #[arg(long, default_value_t = 0.01)]
    pub max_dt: f64,
}

fn parse_pose(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!(
            "expected X,Y,YAW (three numbers), found {} value(s) in `{s}`",
            parts.len()
        ));
    }
    let mut out = [0.0f64; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse()
            .map_err(|_| format!("expected a number, found `{p}`"))?;
        if !o.is_finite() {
            return Err(format!("expected a finite number, found `{p}`"));
        }
    }
    Ok(out)
}

/// The values of a [`Choice`] parameter, with their help, as clap offers them.
fn choice<T: Choice + Clone>() -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(
        T::CHOICES
            .iter()
            .map(|(_, name, help)| PossibleValue::new(*name).help(*help)),
    )
    .map(|name| T::from_name(&name).expect("clap offers only the choices"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_flag() {
        assert_eq!(parse_pose("1.5,-2,0.25"), Ok([1.5, -2.0, 0.25]));
        assert!(parse_pose("1,2").is_err());
        assert!(parse_pose("1,x,3").unwrap_err().contains("`x`"));
    }

    #[test]
    fn clap_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
