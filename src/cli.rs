//! The command line, as clap structs only. [`crate::commands`] turns them into validated
//! configs; the library never sees these types.

use clap::{Args, Parser, Subcommand};
use posefix::config::{Choice, Parameter, PARAMETERS};
use posefix::import::Sync;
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
    /// the error and pairs per scan over time; where the track was lost and where it was
    /// relocalized are marked.
    Plot(PlotArgs),
    /// Write a trajectory of a posefix output as text for evo and other tools: TUM, KITTI or
    /// CSV, of the corrected poses, the odometry alone or the ground truth.
    Export(ExportArgs),
    /// Check that a posefix output is complete (the MCAP magic at both ends, the footer, the
    /// summary section's CRC, the message count of the run's summary): exit 0 when it is, 1
    /// naming what is wrong. The check a batch's resume and the Ray integration make.
    Verify(VerifyArgs),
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
    #[arg(long, conflicts_with = "fov")]
    pub fov_deg: Option<f64>,
    /// Field of view, radians (default 2π), e.g. 4.18879 for 240°.
    #[arg(long)]
    pub fov: Option<f64>,
    /// Standard deviation of the range noise, metres (default 0.01).
    #[arg(long)]
    pub range_noise: Option<f64>,
    /// Probability that a reading is dropped (written as +inf, no return) (default 0.01).
    #[arg(long)]
    pub dropout: Option<f64>,
    /// Number of cylinder landmarks (default 8).
    #[arg(long)]
    pub landmarks: Option<usize>,
    /// Arena size along x, metres (default 8).
    #[arg(long)]
    pub arena_width: Option<f64>,
    /// Arena size along y, metres (default 6).
    #[arg(long)]
    pub arena_height: Option<f64>,
    /// People walking through the arena: cylinders of 0.35-0.45 m at 0.5-1.2 m/s between
    /// random waypoints, pausing now and then, not in the map, occluding (default 0).
    #[arg(long, default_value_t = 0)]
    pub people: usize,
    /// Static cylinders that are not landmarks, 0.06-0.12 m or 0.30-0.50 m across, not in the
    /// map (default 0).
    #[arg(long, default_value_t = 0)]
    pub clutter: usize,
    /// Sudden heading jumps of the odometry, events per second (Poisson) (default 0).
    #[arg(long, value_name = "RATE", default_value_t = 0.0)]
    pub heading_jumps: f64,
    /// Largest heading jump, radians: each is uniform in +-RAD (default 0.25).
    #[arg(long, value_name = "RAD", default_value_t = 0.25)]
    pub heading_jump_max: f64,
    /// Distance slips of the odometry, events per second (Poisson): one control period's
    /// travel counted M longer or shorter along the heading (default 0).
    #[arg(long, value_name = "RATE", default_value_t = 0.0)]
    pub slips: f64,
    /// Largest slip, metres: each is uniform in +-M (default 0.3).
    #[arg(long, value_name = "M", default_value_t = 0.3)]
    pub slip_max: f64,
    /// Kidnap the robot just before scan SCAN (counted from 0): it is carried along its route,
    /// the odometry does not notice, the ground truth jumps.
    #[arg(long, value_name = "SCAN")]
    pub kidnap_at: Option<usize>,
    /// How far the kidnapped robot is carried, as a fraction of the route's length (default
    /// 1/3).
    #[arg(long, value_name = "F", requires = "kidnap_at")]
    pub kidnap_fraction: Option<f64>,
    /// Also write the landmark map as JSON to this file.
    #[arg(long)]
    pub landmarks_out: Option<PathBuf>,
    /// Family of the log: ROS 2, or the same values in Foxglove schemas (scans as
    /// foxglove.LaserScan; odometry, ground truth and initial pose as foxglove.PoseInFrame)
    /// (default ros2).
    #[arg(long, value_parser = choice::<posefix::Family>(), default_value = "ros2", hide_default_value = true)]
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
    #[arg(long, value_parser = choice::<Sync>(), default_value = "index")]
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
    /// Write the output as a rosbag2 bag folder, as `ros2 bag record -s mcap` does: -o names the
    /// folder, which holds OUTPUT_0.mcap and metadata.yaml (for `ros2 bag play OUTPUT` and the
    /// tools that open a bag by its folder); an existing bag folder there is replaced. ROS 2
    /// logs only. For a batch, DIR/<input stem>/ per log.
    #[arg(long)]
    pub bag: bool,
    /// Batch: redo every log, also those whose output and summary are already complete.
    #[arg(long)]
    pub force: bool,
    /// Batch: logs corrected at the same time (default: min(cores, logs)); the threads are
    /// shared out, each log getting max(1, threads / jobs).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub jobs: Option<u32>,
    /// TOML file with any of the parameters below.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also write the run's summary as JSON to this file, or to stdout with `-` (not with
    /// `-o -`, whose stdout is the output).
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Print nothing on stderr but errors.
    #[arg(short, long)]
    pub quiet: bool,
    /// Exit 0 when the run finished with warnings (skipped scans or records, a damaged chunk),
    /// instead of 3, for scripts under `set -e`; the warnings are still printed and in the
    /// summary. Errors still exit 1.
    #[arg(long)]
    pub warnings_ok: bool,
    /// The parameters, one flag each (from `posefix::config::PARAMETERS`).
    #[command(
        flatten,
        next_help_heading = "Parameters (each overrides the config file's key)"
    )]
    pub parameters: Parameters,
}

/// The parameter flags given, as `(config key, text)`: one flag per entry of
/// [`PARAMETERS`], with its doc as help, so that a parameter is declared in one place.
#[derive(Debug, Clone, Default)]
pub struct Parameters(pub Vec<(&'static str, String)>);

impl clap::FromArgMatches for Parameters {
    fn from_arg_matches(matches: &clap::ArgMatches) -> Result<Self, clap::Error> {
        let mut given = Vec::new();
        for p in PARAMETERS {
            if p.value_name.is_none() {
                if matches.get_flag(p.key) {
                    given.push((p.key, "true".to_owned()));
                }
            } else if let Some(text) = matches.get_one::<String>(p.key) {
                given.push((p.key, text.clone()));
            }
        }
        Ok(Parameters(given))
    }

    fn update_from_arg_matches(&mut self, matches: &clap::ArgMatches) -> Result<(), clap::Error> {
        *self = Self::from_arg_matches(matches)?;
        Ok(())
    }
}

impl clap::Args for Parameters {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        PARAMETERS.iter().fold(cmd, |cmd, p| cmd.arg(flag(p)))
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

/// The flag of a parameter: a switch, one of its choices, or a value its type parses.
fn flag(p: &Parameter) -> clap::Arg {
    use clap::builder::{PossibleValue, PossibleValuesParser};
    use clap::{Arg, ArgAction};
    let arg = Arg::new(p.key).long(p.flag()).help(p.help());
    let Some(value_name) = p.value_name else {
        return arg.action(ArgAction::SetTrue);
    };
    let arg = arg.value_name(value_name).allow_hyphen_values(true);
    if p.choices.is_empty() {
        let check = p.check;
        arg.value_parser(move |text: &str| check(text).map(|()| text.to_owned()))
    } else {
        arg.value_parser(PossibleValuesParser::new(
            p.choices
                .iter()
                .map(|(name, help)| PossibleValue::new(*name).help(*help)),
        ))
    }
}

/// Flags of `posefix eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A posefix output (MCAP).
    pub input: PathBuf,
    #[command(flatten)]
    pub topics: Topics,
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

/// The topics `eval`, `plot` and `export` read a posefix output by.
#[derive(Debug, Args)]
pub struct Topics {
    /// Topic of the ground truth: PointStamped, PoseStamped, PoseWithCovarianceStamped or
    /// Odometry (the heading errors need one with a heading).
    #[arg(long, default_value = "/ground_truth")]
    pub truth: String,
    /// Topic of the poses to evaluate: PoseWithCovarianceStamped, PoseStamped or Odometry.
    #[arg(long, default_value = "/posefix/pose")]
    pub pose: String,
}

/// Flags of `posefix plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// A posefix output (MCAP).
    pub input: PathBuf,
    /// Picture to write: SVG, or PNG when the name ends in `.png`.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub topics: Topics,
    /// Match a pose with the truth sample of the nearest stamp only within this, seconds.
    #[arg(long, default_value_t = 0.01)]
    pub max_dt: f64,
}

/// Flags of `posefix export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// A posefix output (MCAP).
    pub input: PathBuf,
    /// Text format: TUM (evo's `tum`), KITTI (evo's `kitti`) or CSV.
    #[arg(long, value_parser = choice::<posefix::export::Format>())]
    pub format: posefix::export::Format,
    /// The trajectory: the corrected poses, the odometry alone (in the map frame) or the
    /// ground truth.
    #[arg(long, value_parser = choice::<posefix::export::Which>(), default_value = "corrected")]
    pub which: posefix::export::Which,
    /// File to write, or `-` for stdout.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub topics: Topics,
}

/// Flags of `posefix verify`.
#[derive(Debug, Args)]
pub struct VerifyArgs {
    /// A posefix output (MCAP).
    pub output: PathBuf,
    /// The run's summary JSON, whose `messages_written` the output must hold.
    #[arg(
        long,
        required_unless_present = "messages",
        conflicts_with = "messages"
    )]
    pub summary: Option<PathBuf>,
    /// The number of messages the output must hold.
    #[arg(long)]
    pub messages: Option<u64>,
}

/// The values of a [`Choice`] (an engine type with named values), with their help, for a flag
/// outside the run's parameters.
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
    fn every_parameter_is_a_flag_and_sets_its_key() {
        use clap::Parser;
        let cli = Cli::try_parse_from([
            "posefix",
            "run",
            "in.mcap",
            "-o",
            "out.mcap",
            "--depth-jump",
            "0.2",
            "--initial-pose",
            "1.5,-2,0.25",
            "--similarity",
            "--mode",
            "estimate",
            "--output-family",
            "foxglove-json",
        ])
        .unwrap();
        let Command::Run(args) = cli.command else {
            panic!("a run");
        };
        let mut config = posefix::RunConfig::default();
        for (key, text) in &args.parameters.0 {
            config.set(key, text).unwrap();
        }
        assert_eq!(config.depth_jump, 0.2);
        assert_eq!(config.initial_pose, Some([1.5, -2.0, 0.25]));
        assert!(config.similarity);
        assert_eq!(config.mode, posefix::Mode::Estimate);
        assert_eq!(config.output_family, Some(posefix::Family::FoxgloveJson));
        assert_eq!(args.parameters.0.len(), 5);
        for p in PARAMETERS {
            let cmd = <Cli as clap::CommandFactory>::command();
            let run = cmd.find_subcommand("run").unwrap();
            assert!(
                run.get_arguments()
                    .any(|a| a.get_long() == Some(p.flag().as_str())),
                "--{} is a flag",
                p.flag()
            );
        }
        let bad =
            Cli::try_parse_from(["posefix", "run", "i", "-o", "o", "--initial-pose", "1,x,3"]);
        assert!(bad
            .unwrap_err()
            .to_string()
            .contains("expected a number, found `x`"));
    }

    #[test]
    fn clap_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
