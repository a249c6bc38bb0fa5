//! Validated run parameters: defaults, the TOML config file, and flag overrides, in that order.
//! Each parameter is declared once, in the `parameters!` list: the field of [`RunConfig`], its
//! default, its config key and its flag (with the field's doc as help). The engine sees only
//! [`RunConfig`]; the command line (in the binary) is made from [`PARAMETERS`].
//!
//! Every key is in SI units (metres, radians, seconds). The keys are the long flag names with
//! `_` for `-`.

use crate::core::correct::AlignParams;
use crate::core::detect::DetectParams;
use crate::core::filter::{MeasurementNoise, MotionNoise};
use crate::core::odometry::DiffDrive;
use crate::error::ParseError;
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
                "LZ4 frames: quicker to read than zstd, larger, and no quicker to write",
            ),
            (
                C::None,
                "none",
                "Uncompressed: the fastest to write and to read, the largest",
            ),
        ]
    };
}

/// How scans are aligned with the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// A Kalman filter over the pose with outlier-proof association, lost-track detection,
    /// relocalization and a fixed-lag smoother.
    #[default]
    Robust,
    /// The lecture's: nearest landmark within max_pair_distance, the closed-form fit, the
    /// pose corrected by it.
    Lecture,
}

impl Choice for Method {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            Method::Robust,
            "robust",
            "A Kalman filter with outlier-proof association, relocalization and smoothing",
        ),
        (
            Method::Lecture,
            "lecture",
            "The lecture's: nearest landmarks within max_pair_distance, the closed-form fit",
        ),
    ];
}

/// From a detected cylinder's front surface to its centre: estimated from the data, or fixed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CylinderOffset {
    /// Estimated while the run goes (the robust method), starting from the map's radius; the
    /// lecture's 0.09 m for `--method lecture`.
    Auto,
    /// Fixed, metres.
    Fixed(f64),
}

/// The lecture's offset, for `--method lecture` with `auto`.
pub const LECTURE_CYLINDER_OFFSET: f64 = 0.09;

impl CylinderOffset {
    /// The offset the detector places the centres with (auto: the lecture's; the robust
    /// method corrects it afterwards).
    pub fn detector(self) -> f64 {
        match self {
            CylinderOffset::Auto => LECTURE_CYLINDER_OFFSET,
            CylinderOffset::Fixed(v) => v,
        }
    }
}

impl Serialize for CylinderOffset {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            CylinderOffset::Auto => s.serialize_str("auto"),
            CylinderOffset::Fixed(v) => s.serialize_f64(*v),
        }
    }
}

impl<'de> Deserialize<'de> for CylinderOffset {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Number(f64),
            Text(String),
        }
        match Raw::deserialize(d)? {
            Raw::Number(v) => Ok(CylinderOffset::Fixed(v)),
            Raw::Text(t) if t == "auto" => Ok(CylinderOffset::Auto),
            Raw::Text(t) => Err(serde::de::Error::custom(format!(
                "expected \"auto\" or a number of metres, found {t:?}"
            ))),
        }
    }
}

/// `auto` or metres.
impl Value for CylinderOffset {
    const VALUE_NAME: Option<&'static str> = Some("auto|X");
    fn parse_flag(text: &str) -> Result<Self, String> {
        match text.trim() {
            "auto" => Ok(CylinderOffset::Auto),
            t => t
                .parse()
                .map(CylinderOffset::Fixed)
                .map_err(|_| format!("expected auto or a number, found `{text}`")),
        }
    }
    fn show(&self) -> Option<String> {
        match self {
            CylinderOffset::Auto => Some("auto".into()),
            CylinderOffset::Fixed(v) => v.show(),
        }
    }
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

/// Declares every parameter of `posefix run` once: its config key (the flag is the key with `-`
/// for `_`), type, default and doc, which is also the flag's help. Makes [`RunConfig`], its
/// `Default`, [`PARAMETERS`] (what the command line offers) and [`RunConfig::set`].
macro_rules! parameters {
    ($( $(#[doc = $doc:literal])+ $key:ident: $ty:ty = $default:expr, )*) => {
        /// Everything `posefix run` can be told, as read from a config file. Missing keys take
        /// the defaults; unknown keys are errors.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct RunConfig {
            $( $(#[doc = $doc])+ pub $key: $ty, )*
            /// Show a progress bar on stderr (set by the command when stderr is a terminal).
            #[serde(skip)]
            pub progress: bool,
        }

        impl Default for RunConfig {
            fn default() -> Self {
                RunConfig {
                    $( $key: $default, )*
                    progress: false,
                }
            }
        }

        /// Every parameter of [`RunConfig`], in the order of its fields.
        pub const PARAMETERS: &[Parameter] = &[$(
            Parameter {
                key: stringify!($key),
                doc: &[$($doc),+],
                value_name: <$ty as Value>::VALUE_NAME,
                choices: <$ty as Value>::CHOICES,
                check: check::<$ty>,
                default: |c| c.$key.show(),
            },
        )*];

        impl RunConfig {
            /// Sets the parameter `key` from the text of its flag; errors say what was expected.
            pub fn set(&mut self, key: &str, text: &str) -> Result<(), String> {
                match key {
                    $( stringify!($key) => self.$key = Value::parse_flag(text)?, )*
                    _ => return Err(format!("no parameter `{key}`")),
                }
                Ok(())
            }
        }
    };
}

/// The largest smoothing lag, scans: the smoother holds its window in memory and walks it back
/// at every scan.
const MAX_SMOOTHING_LAG: usize = 10_000;

parameters! {
    /// robust: a Kalman filter with outlier-proof association, global relocalization and
    /// fixed-lag smoothing; lecture: the lecture's nearest-landmark fit, bit for bit.
    method: Method = Method::Robust,
    /// track: corrections feed the next scan; estimate: every scan on its own (the lecture's
    /// method only).
    mode: Mode = Mode::Track,
    /// Estimate the scale too (similarity transform) instead of a rigid motion.
    similarity: bool = false,
    /// Worker threads; 0 means all cores.
    threads: usize = 0,
    /// Topic of the laser scans (default: the first sensor_msgs/msg/LaserScan or
    /// foxglove.LaserScan channel).
    scan_topic: Option<String> = None,
    /// Topic of the odometry: Odometry, PoseInFrame(s), TFMessage / FrameTransform(s) or
    /// JointState (default: the first Odometry channel, else PoseInFrame(s) in the odom frame,
    /// an odom→base transform, or the first JointState channel).
    odom_topic: Option<String> = None,
    /// Topic of the ground truth: PointStamped or PoseStamped, or foxglove.PoseInFrame in the
    /// map frame (default: /ground_truth if present).
    truth_topic: Option<String> = None,
    /// Landmark map file: JSON, CSV (header `x,y[,id][,diameter]`) in metres, or the lecture's
    /// `L C x y d` text in mm (default: the input's landmarks.json attachment). A relative path
    /// in a config file is relative to that file.
    landmarks: Option<PathBuf> = None,
    /// Initial map pose of the odometry's child frame, metres and radians (default: the first
    /// /initialpose message, else odom coincides with map).
    initial_pose: Option<[f64; 3]> = None,
    /// Scan derivative, metres per beam, that counts as a cylinder edge.
    depth_jump: f64 = DetectParams::default().depth_jump,
    /// From a cylinder's front surface to its centre, metres, or auto: estimated from the
    /// paired detections (robust method, starting from the map's radius; 0.09 for the
    /// lecture's method).
    cylinder_offset: CylinderOffset = CylinderOffset::Auto,
    /// Readings below this are invalid, on top of the scan's range_min, metres.
    min_range: f64 = DetectParams::default().min_range,
    /// Robust method: odometry's error in distance along the motion, as a fraction of the
    /// distance driven (across it, the error follows from the heading's).
    odom_noise_distance: f64 = MotionNoise::default().distance,
    /// Robust method: odometry's heading error as a fraction of the angle turned, rad/rad.
    odom_noise_turn: f64 = MotionNoise::default().turn,
    /// Robust method: odometry's heading error per metre driven, rad/m.
    odom_noise_heading: f64 = MotionNoise::default().heading_per_metre,
    /// Robust method: a detected centre's error (standard deviation) at the scanner, metres.
    detection_noise: f64 = MeasurementNoise::default().base,
    /// Robust method: how much the detected centre's error grows per metre of range.
    detection_noise_per_metre: f64 = MeasurementNoise::default().per_metre,
    /// Robust method: each pose is smoothed (fixed-lag Rauch–Tung–Striebel) with at least this
    /// many scans after it (at most twice as many); 0: the filter's poses as they are.
    smoothing_lag: usize = 40,
    /// Pair a detection with the closest landmark only within this distance, metres.
    max_pair_distance: f64 = AlignParams::default().max_pair_distance,
    /// Wheel odometry: travel per radian of wheel rotation, metres (the lecture's 0.349 mm per
    /// degree).
    wheel_radius: f64 = crate::lego::ROBOT.wheel_radius,
    /// Wheel odometry: distance between the wheels, metres.
    wheel_base: f64 = crate::lego::ROBOT.wheel_base,
    /// Wheel odometry: the scanner sits this far ahead of the axle, metres; the tracked pose is
    /// the scanner's.
    scanner_offset: f64 = crate::lego::ROBOT.scanner_offset,
    /// JointState name of the left wheel.
    left_joint: String = "wheel_left_joint".into(),
    /// JointState name of the right wheel.
    right_joint: String = "wheel_right_joint".into(),
    /// Skip a scan inside an odometry gap longer than this, seconds.
    max_odom_gap: f64 = 0.5,
    /// Frame of the landmark map and the corrected poses.
    map_frame: String = "map".into(),
    /// Frame of the odometry.
    odom_frame: String = "odom".into(),
    /// Frame of the robot: the child of odom in /tf odometry, the parent of the laser mount
    /// (default: from the log: the Odometry's child_frame_id, or the child of odom on /tf;
    /// base_link when the log names none).
    base_frame: Option<String> = None,
    /// Topic of posefix's map→odom transform: /tf, or a topic of its own when the log's /tf
    /// already carries another localizer's map→odom.
    tf_topic: String = "/tf".into(),
    /// Family of posefix's output channels (default: the family of the scans).
    output_family: Option<crate::family::Family> = None,
    /// A chunk that does not decompress or fails its CRC is an error (default: skipped,
    /// reported, exit code 3).
    strict: bool = false,
    /// Write only posefix's own channels: a side file to open in Foxglove next to the input.
    only_new: bool = false,
    /// Compression of the chunks of posefix's own channels (the input's chunks are copied as
    /// they are).
    compression: crate::io::mcap_writer::Compression = crate::io::mcap_writer::Compression::Zstd,
}

/// One parameter of [`RunConfig`], as the command line offers it.
#[derive(Clone, Copy)]
pub struct Parameter {
    /// The config file's key; the flag is `--` and the key with `-` for `_`.
    pub key: &'static str,
    /// The doc of the field, a line each: the flag's help.
    pub doc: &'static [&'static str],
    /// What the value looks like (`None`: a switch, given without a value).
    pub value_name: Option<&'static str>,
    /// The values a choice can take, with their help (empty: not a choice).
    pub choices: &'static [(&'static str, &'static str)],
    /// Whether a flag's text parses as the parameter's type.
    pub check: fn(&str) -> Result<(), String>,
    /// The default as `--help` shows it (`None`: none to show).
    pub default: fn(&RunConfig) -> Option<String>,
}

impl Parameter {
    /// The flag's name, without the leading `--`.
    pub fn flag(&self) -> String {
        self.key.replace('_', "-")
    }

    /// The doc as one paragraph, with the default when there is one to show.
    pub fn help(&self) -> String {
        let text = self
            .doc
            .iter()
            .map(|l| l.trim())
            .collect::<Vec<_>>()
            .join(" ");
        let text = text.trim_end_matches('.');
        match (self.default)(&RunConfig::default()) {
            Some(d) => format!("{text} [default: {d}]"),
            None => text.to_owned(),
        }
    }
}

fn check<T: Value>(text: &str) -> Result<(), String> {
    T::parse_flag(text).map(|_| ())
}

/// How a parameter's type is given on the command line and shown as a default.
pub trait Value: Sized {
    /// What a flag's value looks like in `--help` (`None`: a switch).
    const VALUE_NAME: Option<&'static str> = Some("VALUE");
    /// The names and help of a choice's values.
    const CHOICES: &'static [(&'static str, &'static str)] = &[];
    /// Parses the text of a flag.
    fn parse_flag(text: &str) -> Result<Self, String>;
    /// The value as a default in `--help`.
    fn show(&self) -> Option<String>;
}

impl Value for bool {
    const VALUE_NAME: Option<&'static str> = None;
    fn parse_flag(text: &str) -> Result<Self, String> {
        text.parse()
            .map_err(|_| format!("expected true or false, found `{text}`"))
    }
    fn show(&self) -> Option<String> {
        None
    }
}

impl Value for usize {
    const VALUE_NAME: Option<&'static str> = Some("N");
    fn parse_flag(text: &str) -> Result<Self, String> {
        text.parse()
            .map_err(|_| format!("expected a whole number >= 0, found `{text}`"))
    }
    fn show(&self) -> Option<String> {
        Some(self.to_string())
    }
}

impl Value for f64 {
    const VALUE_NAME: Option<&'static str> = Some("X");
    fn parse_flag(text: &str) -> Result<Self, String> {
        text.trim()
            .parse()
            .map_err(|_| format!("expected a number, found `{text}`"))
    }
    fn show(&self) -> Option<String> {
        let short = self.to_string();
        Some(if short.len() <= 8 {
            short
        } else {
            format!("{self:.6}")
        })
    }
}

impl Value for String {
    const VALUE_NAME: Option<&'static str> = Some("NAME");
    fn parse_flag(text: &str) -> Result<Self, String> {
        Ok(text.to_owned())
    }
    fn show(&self) -> Option<String> {
        Some(self.clone())
    }
}

impl Value for PathBuf {
    const VALUE_NAME: Option<&'static str> = Some("FILE");
    fn parse_flag(text: &str) -> Result<Self, String> {
        Ok(PathBuf::from(text))
    }
    fn show(&self) -> Option<String> {
        Some(self.display().to_string())
    }
}

/// `X,Y,YAW`: a pose in the plane, metres and radians.
impl Value for [f64; 3] {
    const VALUE_NAME: Option<&'static str> = Some("X,Y,YAW");
    fn parse_flag(text: &str) -> Result<Self, String> {
        let parts: Vec<&str> = text.split(',').map(str::trim).collect();
        if parts.len() != 3 {
            return Err(format!(
                "expected X,Y,YAW (three numbers), found {} value(s) in `{text}`",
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
    fn show(&self) -> Option<String> {
        Some(format!("{},{},{}", self[0], self[1], self[2]))
    }
}

impl<T: Value> Value for Option<T> {
    const VALUE_NAME: Option<&'static str> = T::VALUE_NAME;
    const CHOICES: &'static [(&'static str, &'static str)] = T::CHOICES;
    fn parse_flag(text: &str) -> Result<Self, String> {
        T::parse_flag(text).map(Some)
    }
    fn show(&self) -> Option<String> {
        self.as_ref().and_then(Value::show)
    }
}

/// The [`Value`] of [`Choice`] types: one of their names.
macro_rules! choice_values {
    ($($t:ty),*) => {$(
        impl Value for $t {
            const VALUE_NAME: Option<&'static str> = Some("NAME");
            const CHOICES: &'static [(&'static str, &'static str)] = &{
                const N: usize = <$t as Choice>::CHOICES.len();
                let mut out = [("", ""); N];
                let mut i = 0;
                while i < N {
                    out[i] = (<$t as Choice>::CHOICES[i].1, <$t as Choice>::CHOICES[i].2);
                    i += 1;
                }
                out
            };
            fn parse_flag(text: &str) -> Result<Self, String> {
                <$t as Choice>::from_name(text).ok_or_else(|| {
                    let names: Vec<&str> = <$t as Value>::CHOICES.iter().map(|c| c.0).collect();
                    format!("expected one of {}, found `{text}`", names.join(", "))
                })
            }
            fn show(&self) -> Option<String> {
                <$t as Choice>::CHOICES
                    .iter()
                    .find(|c| c.0 == *self)
                    .map(|c| c.1.to_owned())
            }
        }
    )*};
}

choice_values!(
    Method,
    Mode,
    crate::io::mcap_writer::Compression,
    crate::family::Family
);

impl Choice for crate::family::Family {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = {
        use crate::family::Family as F;
        &[
            (
                F::Ros2,
                "ros2",
                "ROS 2: `cdr` messages with `ros2msg` schemas",
            ),
            (
                F::FoxgloveJson,
                "foxglove-json",
                "Foxglove schemas, `json` messages with `jsonschema` schemas",
            ),
            (
                F::FoxgloveProtobuf,
                "foxglove-protobuf",
                "Foxglove schemas, `protobuf` messages with FileDescriptorSet schemas",
            ),
        ]
    };
}

/// Why a config file could not be read: the file, or its text (file, line and column).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The cause is part of the message.
    #[error("cannot read config file {}: {error}", path.display())]
    Read {
        path: std::path::PathBuf,
        error: std::io::Error,
    },
    #[error(transparent)]
    Parse(#[from] ParseError),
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
    pub fn from_path(path: &Path) -> Result<RunConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Read {
            path: path.to_path_buf(),
            error,
        })?;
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
            ("detection_noise", self.detection_noise),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{key} must be a positive number, found {v}"));
            }
        }
        let offset = match self.cylinder_offset {
            CylinderOffset::Fixed(v) => v,
            CylinderOffset::Auto => 0.0,
        };
        for (key, v) in [
            ("cylinder_offset", offset),
            ("scanner_offset", self.scanner_offset),
        ] {
            if !v.is_finite() {
                return Err(format!("{key} must be a finite number, found {v}"));
            }
        }
        for (key, v) in [
            ("odom_noise_distance", self.odom_noise_distance),
            ("odom_noise_turn", self.odom_noise_turn),
            ("odom_noise_heading", self.odom_noise_heading),
            ("detection_noise_per_metre", self.detection_noise_per_metre),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{key} must be a number >= 0, found {v}"));
            }
        }
        if self.smoothing_lag > MAX_SMOOTHING_LAG {
            return Err(format!(
                "smoothing_lag must be at most {MAX_SMOOTHING_LAG} scans (the window is held in memory), found {}",
                self.smoothing_lag
            ));
        }
        if self.method == Method::Robust && self.mode == Mode::Estimate {
            return Err(
                "mode estimate is the lecture's 04_c: give --method lecture with it".into(),
            );
        }
        if !(self.min_range.is_finite() && self.min_range >= 0.0) {
            return Err(format!(
                "min_range must be a number >= 0, found {}",
                self.min_range
            ));
        }
        for (key, frame) in [
            ("map_frame", Some(&self.map_frame)),
            ("odom_frame", Some(&self.odom_frame)),
            ("base_frame", self.base_frame.as_ref()),
        ] {
            if frame.is_some_and(|f| crate::core::tf::normalize_frame(f).is_empty()) {
                return Err(format!("{key} must name a frame, found {frame:?}"));
            }
        }
        let (map, odom) = (self.map_frame(), self.odom_frame());
        let base = self.base_frame();
        if map == odom || base.is_some_and(|b| b == odom || b == map) {
            return Err(format!("map_frame, odom_frame and base_frame must differ, found {map:?}, {odom:?}, {base:?}"));
        }
        let own = crate::family::OUTPUT_CHANNELS
            .iter()
            .filter(|c| c.output != crate::family::Output::Tf)
            .map(|c| c.topic);
        if self.tf_topic.is_empty()
            || crate::core::tf::normalize_frame(&self.tf_topic) == "tf_static"
            || own.clone().any(|t| t == self.tf_topic)
        {
            return Err(format!(
                "tf_topic must be a topic of its own (not /tf_static nor one of {}), found {:?}",
                own.collect::<Vec<_>>().join(", "),
                self.tf_topic
            ));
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
            cylinder_offset: self.cylinder_offset.detector(),
            min_range: self.min_range,
            // the lecture's detector has ends; the robust method's wraps a full circle
            wrap: self.method == Method::Robust,
            edge_beams: self.method == Method::Robust,
            series_sin_cos: self.method == Method::Robust,
        }
    }

    /// The robust method's parameters.
    pub fn robust_params(&self) -> crate::core::robust::RobustParams {
        crate::core::robust::RobustParams {
            motion: MotionNoise {
                distance: self.odom_noise_distance,
                turn: self.odom_noise_turn,
                heading_per_metre: self.odom_noise_heading,
            },
            measurement: MeasurementNoise {
                base: self.detection_noise,
                per_metre: self.detection_noise_per_metre,
            },
            ..Default::default()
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

    /// `base_frame` without a leading `/`, when given (else the run takes it from the log).
    pub fn base_frame(&self) -> Option<&str> {
        self.base_frame
            .as_deref()
            .map(crate::core::tf::normalize_frame)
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
        names_are_serdes::<Method>();
        names_are_serdes::<Mode>();
        names_are_serdes::<crate::io::mcap_writer::Compression>();
        names_are_serdes::<crate::family::Family>();
    }

    #[test]
    fn defaults_are_the_lectures() {
        let c = RunConfig::default();
        assert_eq!(
            (
                c.depth_jump,
                c.cylinder_offset.detector(),
                c.max_pair_distance
            ),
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
        assert_eq!(c.cylinder_offset, CylinderOffset::Auto);
        let c = RunConfig::from_toml("cylinder_offset = 0.055\n", "c.toml").unwrap();
        assert_eq!(c.cylinder_offset, CylinderOffset::Fixed(0.055));
        let c = RunConfig::from_toml(
            "cylinder_offset = \"auto\"\nmethod = \"lecture\"\n",
            "c.toml",
        );
        assert_eq!(c.unwrap().method, Method::Lecture);
        assert!(RunConfig::from_toml("cylinder_offset = \"big\"\n", "c.toml").is_err());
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
        assert_eq!(c.base_frame(), Some("base_footprint"));
        assert_eq!(RunConfig::default().base_frame(), None, "from the log");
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
