//! Validated run parameters: defaults, the TOML config file, and flag overrides, in that order.
//! The engine sees only [`RunConfig`]; the command line (in the binary) is made from it.
//!
//! Every key is in SI units (metres, radians, seconds). The keys are the long flag names with
//! `_` for `-`.

use crate::core::correct::AlignParams;
use crate::core::detect::DetectParams;
use crate::error::ParseError;
use crate::core::odometry::DiffDrive;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A parameter with a fixed set of values: each with its name (as in the config file and on
/// the command line) and a line of help. The command line offers exactly these.
pub trait Choice: Sized + Copy + PartialEq + Send + Sync + 'static {
    /// Every value, with its name and help.
    const CHOICES: &'static [(Self, &'static str, &'static str)];

    /// The value of a name.
    fn from_name(name: &str) -> Option<Self> {
        Self::CHOICES
            .iter()
            .find(|(_, n, _)| *n == name)
            .map(|(v, _, _)| *v)
    }
}

impl Choice for Mode {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            Mode::Track,
            "track",
            "The lecture's 04_d: each correction is carried into the next scan as map→odom",
        ),
        (
            Mode::Estimate,
            "estimate",
            "The lecture's 04_c: every scan is aligned from its odometry pose alone",
        ),
    ];
}

impl Choice for crate::io::mcap_writer::Compression {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = {
        use crate::io::mcap_writer::Compression as C;
        &[
            (
                C::Zstd,
                "zstd",
                "zstd at a fast level: small and quick to write and to read",
            ),
            (
                C::Lz4,
                "lz4",
                "LZ4 frames: quicker to read than zstd, about 15 % larger, and no quicker to write",
            ),
            (
                C::None,
                "none",
                "Uncompressed: the fastest to write and to read, the largest",
            ),
        ]
    };
}

/// Whether corrections feed the next scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// The lecture's 04_d: each correction is carried into the next scan as map→odom.
    #[default]
    Track,
    /// The lecture's 04_c: every scan is aligned from its odometry pose alone.
    Estimate,
}

/// Everything `posefix run` can be told, as read from a config file. Missing keys take the
/// defaults; unknown keys are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    pub mode: Mode,
    /// Estimate the scale too (similarity transform); rigid otherwise.
    pub similarity: bool,
    /// Worker threads; 0 means all cores.
    pub threads: usize,
    /// Topic of the laser scans; by default the first sensor_msgs/msg/LaserScan channel.
    pub scan_topic: Option<String>,
    /// Topic of the odometry; by default the first nav_msgs/msg/Odometry channel, else the first
    /// sensor_msgs/msg/JointState channel.
    pub odom_topic: Option<String>,
    /// Topic of the ground truth (geometry_msgs PointStamped or PoseStamped); by default
    /// `/ground_truth` if present, else none.
    pub truth_topic: Option<String>,
    /// Landmark map file (JSON, CSV or the lecture's text); by default the input's
    /// `landmarks.json` attachment. Relative paths in a config file are relative to it.
    pub landmarks: Option<PathBuf>,
    /// Initial map pose `[x, y, yaw]` of the odometry's child frame; by default the first
    /// `/initialpose` message, else odom coincides with map.
    pub initial_pose: Option<[f64; 3]>,
    /// Minimum derivative, metres per beam, that counts as a cylinder edge.
    pub depth_jump: f64,
    /// Distance from a cylinder's surface to its centre, metres.
    pub cylinder_offset: f64,
    /// Readings below this (metres) are invalid, on top of the scan's `range_min`.
    pub min_range: f64,
    /// A detection pairs with the closest landmark only within this distance, metres.
    pub max_pair_distance: f64,
    /// Wheel encoder odometry: travel per radian of wheel rotation, metres.
    pub wheel_radius: f64,
    /// Wheel encoder odometry: distance between the wheels, metres.
    pub wheel_base: f64,
    /// Wheel encoder odometry: the tracked frame (the scanner) is this far ahead of the axle.
    pub scanner_offset: f64,
    /// JointState name of the left wheel.
    pub left_joint: String,
    /// JointState name of the right wheel.
    pub right_joint: String,
    /// A scan between two odometry messages further apart than this (seconds) is skipped.
    pub max_odom_gap: f64,
    /// Frame of the landmark map and the corrected poses.
    pub map_frame: String,
    /// Frame of the odometry.
    pub odom_frame: String,
    /// Frame of the robot: the child of odom in `/tf` odometry, the parent of the laser mount.
    pub base_frame: String,
    /// Family of posefix's output channels; by default the family of the scans.
    pub output_family: Option<crate::family::Family>,
    /// Treat a damaged chunk as an error instead of skipping it.
    pub strict: bool,
    /// Write only posefix's own channels (a side file to open next to the input).
    pub only_new: bool,
    /// Compression of the chunks posefix writes (the input's are copied as they are).
    pub compression: crate::io::mcap_writer::Compression,
    /// Show a progress bar on stderr (set by the command when stderr is a terminal).
    #[serde(skip)]
    pub progress: bool,
}

impl Default for RunConfig {
    fn default() -> Self {
        let robot = crate::import::lego::ROBOT;
        let detect = DetectParams::default();
        let align = AlignParams::default();
        RunConfig {
            mode: Mode::Track,
            similarity: align.similarity,
            threads: 0,
            scan_topic: None,
            odom_topic: None,
            truth_topic: None,
            landmarks: None,
            initial_pose: None,
            depth_jump: detect.depth_jump,
            cylinder_offset: detect.cylinder_offset,
            min_range: detect.min_range,
            max_pair_distance: align.max_pair_distance,
            wheel_radius: robot.wheel_radius,
            wheel_base: robot.wheel_base,
            scanner_offset: robot.scanner_offset,
            left_joint: "wheel_left_joint".into(),
            right_joint: "wheel_right_joint".into(),
            max_odom_gap: 0.5,
            map_frame: "map".into(),
            odom_frame: "odom".into(),
            base_frame: "base_link".into(),
            output_family: None,
            strict: false,
            only_new: false,
            compression: crate::io::mcap_writer::Compression::Zstd,
            progress: false,
        }
    }
}

impl RunConfig {
    /// Parses a TOML config; errors name the file, line and column.
    pub fn from_toml(text: &str, source: &str) -> Result<RunConfig, ParseError> {
        toml::from_str::<RunConfig>(text).map_err(|e| {
            let (line, column) = e.span().map_or((0, 0), |s| line_column(text, s.start));
            ParseError::new(source, line, column, e.message().to_string())
        })
    }

    /// Reads a config file; a relative `landmarks` path is taken relative to the file.
    pub fn from_path(path: &Path) -> anyhow::Result<RunConfig> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("cannot read config file {}: {e}", path.display()))?;
        let mut config = RunConfig::from_toml(&text, &path.display().to_string())?;
        if let Some(l) = &config.landmarks {
            if l.is_relative() {
                config.landmarks = Some(path.parent().unwrap_or(Path::new(".")).join(l));
            }
        }
        Ok(config)
    }

    /// Checks ranges of values; the message names the key, the value and what is allowed.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("depth_jump", self.depth_jump),
            ("max_pair_distance", self.max_pair_distance),
            ("wheel_radius", self.wheel_radius),
            ("wheel_base", self.wheel_base),
            ("max_odom_gap", self.max_odom_gap),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{key} must be a positive number, found {v}"));
            }
        }
        for (key, v) in [
            ("cylinder_offset", self.cylinder_offset),
            ("scanner_offset", self.scanner_offset),
        ] {
            if !v.is_finite() {
                return Err(format!("{key} must be a finite number, found {v}"));
            }
        }
        if !(self.min_range.is_finite() && self.min_range >= 0.0) {
            return Err(format!(
                "min_range must be a number >= 0, found {}",
                self.min_range
            ));
        }
        for (key, frame) in [
            ("map_frame", &self.map_frame),
            ("odom_frame", &self.odom_frame),
            ("base_frame", &self.base_frame),
        ] {
            if crate::core::tf::normalize_frame(frame).is_empty() {
                return Err(format!("{key} must name a frame, found {frame:?}"));
            }
        }
        let (map, odom, base) = (self.map_frame(), self.odom_frame(), self.base_frame());
        if map == odom || odom == base || map == base {
            return Err(format!("map_frame, odom_frame and base_frame must differ, found {map:?}, {odom:?}, {base:?}"));
        }
        if let Some(p) = self.initial_pose {
            if p.iter().any(|v| !v.is_finite()) {
                return Err(format!(
                    "initial_pose must be three finite numbers, found {p:?}"
                ));
            }
        }
        Ok(())
    }

    pub fn detect_params(&self) -> DetectParams {
        DetectParams {
            depth_jump: self.depth_jump,
            cylinder_offset: self.cylinder_offset,
            min_range: self.min_range,
        }
    }

    pub fn align_params(&self) -> AlignParams {
        AlignParams {
            max_pair_distance: self.max_pair_distance,
            similarity: self.similarity,
        }
    }

    pub fn robot(&self) -> DiffDrive {
        DiffDrive {
            wheel_radius: self.wheel_radius,
            wheel_base: self.wheel_base,
            scanner_offset: self.scanner_offset,
        }
    }

    /// `map_frame` without a leading `/`.
    pub fn map_frame(&self) -> &str {
        crate::core::tf::normalize_frame(&self.map_frame)
    }

    /// `odom_frame` without a leading `/`.
    pub fn odom_frame(&self) -> &str {
        crate::core::tf::normalize_frame(&self.odom_frame)
    }

    /// `base_frame` without a leading `/`.
    pub fn base_frame(&self) -> &str {
        crate::core::tf::normalize_frame(&self.base_frame)
    }

    /// `max_odom_gap` in nanoseconds.
    pub fn max_odom_gap_ns(&self) -> u64 {
        (self.max_odom_gap * 1e9).round() as u64
    }
}

/// 1-based line and column of a byte offset.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names the command line offers are the config file's.
    fn names_are_serdes<T: Choice + Serialize + std::fmt::Debug>() {
        for (value, name, help) in T::CHOICES {
            assert_eq!(serde_json::to_value(value).unwrap(), *name);
            assert_eq!(T::from_name(name), Some(*value));
            assert!(!help.is_empty());
        }
        assert_eq!(T::from_name("no such value"), None);
    }

    #[test]
    fn choices_are_named_as_in_the_config_file() {
        names_are_serdes::<Mode>();
        names_are_serdes::<crate::io::mcap_writer::Compression>();
    }

    #[test]
    fn defaults_are_the_lectures() {
        let c = RunConfig::default();
        assert_eq!(
            (c.depth_jump, c.cylinder_offset, c.max_pair_distance),
            (0.1, 0.09, 0.4)
        );
        assert!((c.wheel_radius * std::f64::consts::PI / 180.0 - 0.349e-3).abs() < 1e-15);
        assert_eq!(c.validate(), Ok(()));
    }

    #[test]
    fn partial_file_keeps_the_other_defaults() {
        let c = RunConfig::from_toml("mode = \"estimate\"\ndepth_jump = 0.2\n", "c.toml").unwrap();
        assert_eq!(c.mode, Mode::Estimate);
        assert_eq!(c.depth_jump, 0.2);
        assert_eq!(c.cylinder_offset, 0.09);
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = RunConfig::from_toml("mode = \"track\"\ndepth_jupm = 0.2\n", "c.toml").unwrap_err();
        assert_eq!((e.source.as_str(), e.line, e.column), ("c.toml", 2, 1));
        assert!(e.message.contains("depth_jupm"), "{e}");
        let e = RunConfig::from_toml("depth_jump = \"far\"\n", "c.toml").unwrap_err();
        assert_eq!(e.line, 1);
        assert!(e.to_string().starts_with("c.toml:1:"), "{e}");
    }

    #[test]
    fn frames_and_output_family() {
        let c = RunConfig::from_toml(
            "base_frame = \"/base_footprint\"\noutput_family = \"foxglove-protobuf\"\n",
            "c.toml",
        )
        .unwrap();
        assert_eq!(c.base_frame(), "base_footprint");
        assert_eq!(
            c.output_family,
            Some(crate::family::Family::FoxgloveProtobuf)
        );
        assert!(RunConfig::from_toml("output_family = \"flatbuffer\"\n", "c.toml").is_err());
        let same = RunConfig {
            odom_frame: "/map".into(),
            ..RunConfig::default()
        };
        assert!(same.validate().unwrap_err().contains("must differ"));
    }

    #[test]
    fn validation_names_the_key() {
        let c = RunConfig {
            max_pair_distance: -1.0,
            ..RunConfig::default()
        };
        assert!(c.validate().unwrap_err().contains("max_pair_distance"));
    }
}
