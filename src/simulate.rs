//! A generator of realistic robot logs (ROS 2, or the same in Foxglove schemas): the engine of
//! `posefix simulate`.
//!
//! ```text
//! arena (walls) + cylinders ─┐
//! figure-eight route ─▶ pure pursuit ─▶ true motion (v, ω per 20 ms) ─┬─▶ /ground_truth, /initialpose
//!                                                                   ├─▶ wheels + drift ─▶ /odom
//!                                                                   └─▶ ray casting + noise ─▶ /scan
//! ```
//!
//! **World.** A rectangular arena of `arena_width` × `arena_height` metres, the map origin at
//! its lower-left corner (x right, y up, REP-103), walls as four line segments. `landmarks`
//! cylinders are placed from the seed by rejection sampling: each centre at least `r + 0.3 m`
//! from every wall (so the wall behind stands well clear of the cylinder's surface for the
//! detector's 0.1 m depth jump), its surface at least 0.65 m from the route, and surfaces of
//! two cylinders at least 0.6 m apart. Positions and diameters are rounded to the millimetre and
//! the rounded values are both the simulated world and the published map.
//!
//! **Default diameter.** The detector (`crate::core::detect`) averages the readings strictly inside a
//! cylinder's two edges and puts the centre `cylinder_offset` (default 0.09 m) behind that mean
//! depth. Seen from 1–4 m, the mean of those readings lies about `0.92 r` in front of the centre
//! of a cylinder of radius `r`, so the default diameters 0.18–0.21 m (r ≈ 0.098 m) make 0.09 m
//! right: without noise the detected centres are on average 2 mm short of the true ones, with a
//! median error of 8 mm (`detector_sees_the_cylinders`). With 360 beams a 0.2 m cylinder spans
//! ~11 beams at 1 m and ~3 at 4 m.
//!
//! **Motion.** The route is a figure-eight (1:2 Lissajous curve) centred in the arena, 1.2 m
//! from the walls, driven in a direction and from a starting phase chosen by the seed. A
//! differential-drive robot follows it with pure pursuit (lookahead 0.5 m) at up to `speed`
//! (default 0.45 m/s), slowing in the tight loops so that |ω| ≤ 0.7 rad/s, never below
//! 0.25 m/s, with acceleration limits 0.5 m/s² and 3 rad/s²; it starts at rest. The command
//! (v, ω) is constant over each 20 ms control period, so the true motion is a chain of exact
//! circular arcs and the pose at any instant is exact.
//!
//! **Odometry** (`/odom`, 50 Hz, `odom` → `base_link`) integrates the wheels' travel over each
//! 20 ms period as one arc: each wheel's true travel is scaled by `1 + scale` and gets Gaussian
//! noise `wheel_noise · sqrt(|travel|)`, and the heading gets a slowly wandering bias (an
//! Ornstein–Uhlenbeck process). It starts at the identity at the first message, `t0`. The twist
//! is the measured velocity over the period that ends at the stamp. [`OdomDrift::none`] makes
//! the odometry exact: `odom_from_base = start⁻¹ · map_from_base` to rounding.
//!
//! **Laser** (`/scan`, 10 Hz, frame `laser`, mounted at `base_link` with the identity): one
//! ray per beam against the walls and the cylinders (circles), taken at the pose of the header
//! stamp (`time_increment` = 0), Gaussian range noise, random dropouts, and +inf (REP-117: no
//! return) for dropouts, misses and ranges beyond `range_max`.
//!
//! **Timing.** Header stamps are on the epoch `t0 = epoch_ns`: odometry at `t0 + 20 ms · j`,
//! scans and ground truth at `t0 + 100 ms · k + 13 ms`, so no scan falls on an odometry stamp.
//! Each message is logged (MCAP log and publish time) a little after its stamp: scans 2–8 ms,
//! odometry 1–3 ms, ground truth 0.5–1.5 ms, uniformly at random; `/initialpose` at `t0`
//! exactly. Messages come out in log-time order (ties in generation order).
//!
//! **Determinism.** Everything random comes from ChaCha8 generators seeded from `seed`, one
//! stream per concern (landmarks, route, odometry, laser, latency), read as raw 64-bit words
//! and turned into uniforms and Gaussians (Box–Muller) here, so the output does not depend on
//! the version of any distribution crate: same options → same messages → same bytes. (The
//! floating-point functions `sin`, `cos`, `ln`, `atan2` come from the platform's libm.)
//!
//! **Streaming.** [`Simulation`] is an iterator that generates one scan period (100 ms) at a
//! time and holds back only the messages whose log time may still be overtaken, so memory
//! stays constant however many scans are asked for. [`simulate`] collects it;
//! [`write_simulation`] streams it into an MCAP file.
//!
//! **Families.** The generator makes ROS 2 messages; [`write_simulation`] writes them as they
//! are, or, for `family` a Foxglove one, as the Foxglove schemas carry the same values, in JSON
//! or protobuf: the scans as `foxglove.LaserScan` (frame `laser`, identity pose, from
//! `angle_min` to `angle_max`), and the odometry (frame `odom`), the ground truth and the
//! initial pose (frame `map`) as `foxglove.PoseInFrame`, on the same topics. The twist and the
//! covariances have no place there and are left out.

use std::borrow::Cow;
use std::cmp::{Ordering, Reverse};
use std::collections::{BinaryHeap, VecDeque};
use std::f64::consts::{PI, TAU};
use std::path::Path;

use anyhow::{bail, Context, Result};
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::codec::foxglove as fx;
use crate::codec::ros2::{
    self, Header, LaserScan, Message, Odometry, Point, Pose, PoseStamped, PoseWithCovariance,
    PoseWithCovarianceStamped, Quaternion, Time, Twist, TwistWithCovariance, Vector3,
};
use crate::family::Family;
use crate::core::geometry::quaternion_from_yaw;
use crate::io::sink::{Sink, Written};
use crate::landmarks::{self, Landmark, LandmarkMap};

/// Topic of the laser scans (`sensor_msgs/msg/LaserScan`).
pub const TOPIC_SCAN: &str = "/scan";
/// Topic of the wheel odometry (`nav_msgs/msg/Odometry`).
pub const TOPIC_ODOM: &str = "/odom";
/// Topic of the true base pose at each scan stamp (`geometry_msgs/msg/PoseStamped`).
pub const TOPIC_GROUND_TRUTH: &str = "/ground_truth";
/// Topic of the true start pose (`geometry_msgs/msg/PoseWithCovarianceStamped`, latched).
pub const TOPIC_INITIALPOSE: &str = "/initialpose";
/// Name of the landmark map attachment.
pub const LANDMARKS_ATTACHMENT: &str = "landmarks.json";

/// Frame of the map (ground truth, initial pose, landmarks).
pub const FRAME_MAP: &str = "map";
/// Frame of the odometry.
pub const FRAME_ODOM: &str = "odom";
/// The odometry's child frame, the robot base.
pub const FRAME_BASE: &str = "base_link";
/// Frame of the scans; mounted at `base_link` with the identity.
pub const FRAME_LASER: &str = "laser";

/// Time between scans (10 Hz).
pub const SCAN_PERIOD_NS: u64 = 100_000_000;
/// Time between odometry messages (50 Hz); also the control period.
pub const ODOM_PERIOD_NS: u64 = 20_000_000;
/// Scans (and ground truth) are stamped this long after the start of their period.
pub const SCAN_OFFSET_NS: u64 = 13_000_000;
/// Odometry messages per scan period.
pub const ODOM_PER_SCAN: u64 = SCAN_PERIOD_NS / ODOM_PERIOD_NS;

/// Default epoch of the header stamps: 2023-11-14T22:13:20Z.
pub const DEFAULT_EPOCH_NS: u64 = 1_700_000_000_000_000_000;

/// Odometry error model. All zero ([`OdomDrift::none`]) gives exact odometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomDrift {
    /// Relative scale error of the left wheel's travel (0.01 = the left wheel reads 1 % long).
    pub left_scale: f64,
    /// Relative scale error of the right wheel's travel.
    pub right_scale: f64,
    /// Wheel travel noise, metres per sqrt(metre travelled), per wheel and control period.
    pub wheel_noise: f64,
    /// Stationary standard deviation of the heading-rate bias, rad/s.
    pub bias_sigma: f64,
    /// Correlation time of the heading-rate bias (Ornstein–Uhlenbeck), seconds.
    pub bias_tau: f64,
}

impl OdomDrift {
    /// No error at all: the odometry is the true motion.
    pub fn none() -> Self {
        OdomDrift {
            left_scale: 0.0,
            right_scale: 0.0,
            wheel_noise: 0.0,
            bias_sigma: 0.0,
            bias_tau: 60.0,
        }
    }
}

impl Default for OdomDrift {
    /// +1 % left, -0.5 % right (a heading drift of about 0.05 rad per metre with the 0.3 m
    /// wheel base, distances 0.25 % long), 5 mm/√m wheel noise, a heading bias of 0.002 rad/s
    /// wandering over about a minute.
    fn default() -> Self {
        OdomDrift {
            left_scale: 0.01,
            right_scale: -0.005,
            wheel_noise: 0.005,
            bias_sigma: 0.002,
            bias_tau: 60.0,
        }
    }
}

/// What a dropped laser reading is written as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Dropout {
    /// +inf, REP-117's "no return" (the default). Note that `crate::core::detect` takes +inf as "far"
    /// for its edges, so an isolated dropout in front of a wall makes a falling edge; at the
    /// default 1 % this yields about 1.3 spurious detections per scan (vs 0.02 without dropouts).
    #[default]
    NoReturn,
    /// NaN, REP-117's "erroneous measurement".
    Invalid,
}

/// Everything `posefix simulate` can be told. [`Default`] gives a one-minute log.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulateOptions {
    /// Number of scans (10 Hz); the log lasts `scans / 10` seconds. Default 600.
    pub scans: usize,
    /// Seed of every random choice. Default 1.
    pub seed: u64,
    /// Arena size along x, metres. Default 8.
    pub arena_width: f64,
    /// Arena size along y, metres. Default 6.
    pub arena_height: f64,
    /// Number of cylinders. Default 8.
    pub landmarks: usize,
    /// Smallest cylinder diameter, metres. Default 0.18.
    pub diameter_min: f64,
    /// Largest cylinder diameter, metres. Default 0.21.
    pub diameter_max: f64,
    /// Laser beams per scan. Default 360.
    pub beams: usize,
    /// Field of view, radians, centred on the laser's x axis (`angle_min = -fov/2`). Default 2π
    /// (then `angle_increment = fov / beams`, otherwise `fov / (beams - 1)`).
    pub fov: f64,
    /// Shortest valid range, metres. Default 0.05.
    pub range_min: f64,
    /// Longest valid range, metres; farther hits are written as +inf. Default 12.
    pub range_max: f64,
    /// Standard deviation of the Gaussian range noise, metres. Default 0.01.
    pub range_noise: f64,
    /// Probability that a reading is dropped. Default 0.01.
    pub dropout: f64,
    /// How a dropped reading is written. Default +inf.
    pub dropout_as: Dropout,
    /// Cruise speed, m/s (slower in the loops). Default 0.45.
    pub speed: f64,
    /// Distance between the wheels, metres. Default 0.3.
    pub wheel_base: f64,
    /// Odometry error model. Default [`OdomDrift::default`].
    pub drift: OdomDrift,
    /// The first header stamp `t0`, nanoseconds since the Unix epoch. Default 1.7e18.
    pub epoch_ns: u64,
    /// The family [`write_simulation`] writes (the [`Simulation`] itself makes ROS 2
    /// messages). Default ROS 2.
    pub family: Family,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        SimulateOptions {
            scans: 600,
            seed: 1,
            arena_width: 8.0,
            arena_height: 6.0,
            landmarks: 8,
            diameter_min: 0.18,
            diameter_max: 0.21,
            beams: 360,
            fov: TAU,
            range_min: 0.05,
            range_max: 12.0,
            range_noise: 0.01,
            dropout: 0.01,
            dropout_as: Dropout::NoReturn,
            speed: 0.45,
            wheel_base: 0.3,
            drift: OdomDrift::default(),
            epoch_ns: DEFAULT_EPOCH_NS,
            family: Family::Ros2,
        }
    }
}

impl SimulateOptions {
    /// Checks that the options describe a world that can be simulated.
    pub fn validate(&self) -> Result<()> {
        let finite = |v: f64, what: &str| -> Result<()> {
            if !v.is_finite() {
                bail!("{what} must be finite, found {v}");
            }
            Ok(())
        };
        if self.scans == 0 {
            bail!("expected at least 1 scan, found 0");
        }
        for (v, what) in [
            (self.arena_width, "arena width"),
            (self.arena_height, "arena height"),
            (self.diameter_min, "diameter_min"),
            (self.diameter_max, "diameter_max"),
            (self.fov, "fov"),
            (self.range_min, "range_min"),
            (self.range_max, "range_max"),
            (self.range_noise, "range noise"),
            (self.dropout, "dropout"),
            (self.speed, "speed"),
            (self.wheel_base, "wheel base"),
            (self.drift.left_scale, "left wheel scale"),
            (self.drift.right_scale, "right wheel scale"),
            (self.drift.wheel_noise, "wheel noise"),
            (self.drift.bias_sigma, "heading bias sigma"),
            (self.drift.bias_tau, "heading bias tau"),
        ] {
            finite(v, what)?;
        }
        if self.arena_width < 4.0 || self.arena_height < 4.0 {
            bail!(
                "expected an arena of at least 4 m x 4 m, found {} m x {} m",
                self.arena_width,
                self.arena_height
            );
        }
        if self.landmarks == 0 {
            bail!("expected at least 1 landmark, found 0");
        }
        if !(self.diameter_min > 0.0
            && self.diameter_min <= self.diameter_max
            && self.diameter_max <= 1.0)
        {
            bail!(
                "expected 0 < diameter_min <= diameter_max <= 1 m, found {} and {}",
                self.diameter_min,
                self.diameter_max
            );
        }
        if self.beams < 2 {
            bail!("expected at least 2 beams, found {}", self.beams);
        }
        if !(self.fov > 0.0 && self.fov <= TAU + 1e-9) {
            bail!("expected a field of view in (0, 2π], found {}", self.fov);
        }
        if !(self.range_min >= 0.0 && self.range_min < self.range_max) {
            bail!(
                "expected 0 <= range_min < range_max, found {} and {}",
                self.range_min,
                self.range_max
            );
        }
        if self.range_noise < 0.0 || self.drift.wheel_noise < 0.0 || self.drift.bias_sigma < 0.0 {
            bail!("noise levels must be >= 0");
        }
        if self.drift.bias_tau <= 0.0 {
            bail!(
                "expected a heading bias correlation time > 0, found {}",
                self.drift.bias_tau
            );
        }
        if !(0.0..=1.0).contains(&self.dropout) {
            bail!(
                "expected a dropout probability in [0, 1], found {}",
                self.dropout
            );
        }
        if !(self.speed > 0.0 && self.speed <= 2.0) {
            bail!("expected a speed in (0, 2] m/s, found {}", self.speed);
        }
        if self.wheel_base <= 0.0 {
            bail!("expected a wheel base > 0, found {}", self.wheel_base);
        }
        let duration = (self.scans as u64).checked_mul(SCAN_PERIOD_NS);
        let last = duration
            .and_then(|d| d.checked_add(self.epoch_ns))
            .and_then(|t| t.checked_add(SCAN_PERIOD_NS));
        if last.and_then(Time::from_nanos).is_none() {
            bail!("the log would end after 2038-01-19, where ROS 2 stamps (int32 seconds) end: lower epoch_ns or scans");
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Output types

/// The channels of a simulated log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SimChannel {
    Scan,
    Odom,
    GroundTruth,
    InitialPose,
}

impl SimChannel {
    /// Every channel, in the order [`write_simulation`] adds them.
    pub const ALL: [SimChannel; 4] = [
        SimChannel::Scan,
        SimChannel::Odom,
        SimChannel::GroundTruth,
        SimChannel::InitialPose,
    ];

    pub fn topic(self) -> &'static str {
        match self {
            SimChannel::Scan => TOPIC_SCAN,
            SimChannel::Odom => TOPIC_ODOM,
            SimChannel::GroundTruth => TOPIC_GROUND_TRUTH,
            SimChannel::InitialPose => TOPIC_INITIALPOSE,
        }
    }

    /// The ROS 2 type name, `pkg/msg/Type`.
    pub fn type_name(self) -> &'static str {
        match self {
            SimChannel::Scan => ros2::LASER_SCAN,
            SimChannel::Odom => ros2::ODOMETRY,
            SimChannel::GroundTruth => ros2::POSE_STAMPED,
            SimChannel::InitialPose => ros2::POSE_WITH_COVARIANCE_STAMPED,
        }
    }

    /// The schema name in a Foxglove family.
    pub fn foxglove_type_name(self) -> &'static str {
        match self {
            SimChannel::Scan => fx::LASER_SCAN,
            _ => fx::POSE_IN_FRAME,
        }
    }

    /// Whether the topic is latched (QoS durability transient_local).
    pub fn transient_local(self) -> bool {
        self == SimChannel::InitialPose
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// One generated message: CDR payload and times.
#[derive(Debug, Clone, PartialEq)]
pub struct SimMessage {
    pub channel: SimChannel,
    /// `channel.topic()`, for convenience.
    pub topic: &'static str,
    /// Per-channel counter, from 1.
    pub sequence: u32,
    /// The header stamp, nanoseconds.
    pub stamp: u64,
    /// When the message was logged (a little after `stamp`), nanoseconds.
    pub log_time: u64,
    /// When it was published; the same as `log_time`.
    pub publish_time: u64,
    /// CDR payload with encapsulation header.
    pub data: Vec<u8>,
}

/// A whole simulated log, in memory (for small logs and tests).
#[derive(Debug, Clone, PartialEq)]
pub struct SimLog {
    pub landmarks: LandmarkMap,
    /// In log-time order.
    pub messages: Vec<SimMessage>,
    pub stats: SimStats,
}

/// What happened during a simulation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimStats {
    pub scans: u64,
    pub odometry: u64,
    pub ground_truth: u64,
    /// Simulated time from the first to the last control period, seconds.
    pub duration_s: f64,
    /// Distance the robot truly travelled, metres.
    pub distance_m: f64,
    /// At the end: distance between the pose the odometry implies (`start · odom`) and the
    /// true pose, metres.
    pub final_position_error_m: f64,
    /// At the end: heading difference between the odometry-implied and the true pose, radians
    /// (in (-π, π]).
    pub final_heading_error_rad: f64,
}

/// What [`write_simulation`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct SimReport {
    pub landmarks: LandmarkMap,
    pub stats: SimStats,
    pub written: Written,
}

/// Simulates a whole log in memory. Panics if `options` fail [`SimulateOptions::validate`]
/// (or the landmarks cannot be placed); use [`Simulation::new`] to get an error instead.
pub fn simulate(options: &SimulateOptions) -> SimLog {
    let mut sim = Simulation::new(options).expect("invalid simulation options");
    let landmarks = sim.landmarks().clone();
    let messages: Vec<SimMessage> = sim.by_ref().collect();
    SimLog {
        landmarks,
        messages,
        stats: sim.stats(),
    }
}

/// Only the landmark map the options give (cheap: no motion is simulated).
pub fn landmark_map(options: &SimulateOptions) -> Result<LandmarkMap> {
    options.validate()?;
    let route = Route::new(options.arena_width, options.arena_height);
    place_landmarks(options, &route)
}

/// Simulates a log and streams it into an MCAP file at `output` (ros2 profile, written under a
/// temporary name and renamed when complete), with the landmark map as the attachment
/// `landmarks.json`. Memory use does not grow with `options.scans`.
pub fn write_simulation(options: &SimulateOptions, output: &Path) -> Result<SimReport> {
    let mut sim = Simulation::new(options)?;
    let landmarks = sim.landmarks().clone();
    let family = options.family;
    let ros = family == Family::Ros2;
    let mut sink = Sink::create(output, if ros { "ros2" } else { "" })?;
    let mut channel_ids = [0u16; 4];
    for channel in SimChannel::ALL {
        let schema = if ros {
            let definition = ros2::definition(channel.type_name())
                .with_context(|| format!("no embedded definition of {}", channel.type_name()))?;
            sink.add_schema(
                channel.type_name(),
                ros2::SCHEMA_ENCODING,
                definition.as_bytes(),
            )?
        } else {
            let name = channel.foxglove_type_name();
            let schema = family.encoder().schema(name);
            sink.add_schema(name, schema.encoding, &schema.data)?
        };
        let metadata = if ros {
            ros2::ros2_channel_metadata_with(channel.transient_local())
        } else {
            Default::default()
        };
        channel_ids[channel.index()] = sink.add_channel(
            schema,
            channel.topic(),
            family.message_encoding(),
            &metadata,
        )?;
    }
    let json = landmarks::to_json(&landmarks);
    sink.attach(&mcap::Attachment {
        log_time: options.epoch_ns,
        create_time: options.epoch_ns,
        name: LANDMARKS_ATTACHMENT.to_string(),
        media_type: "application/json".to_string(),
        data: Cow::Borrowed(json.as_bytes()),
    })?;
    for m in sim.by_ref() {
        let header = mcap::records::MessageHeader {
            channel_id: channel_ids[m.channel.index()],
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        if ros {
            sink.write(&header, &m.data)?;
        } else {
            let m = foxglove_message(&m)?;
            let encoding = match family {
                Family::FoxgloveProtobuf => crate::family::foxglove::Encoding::Protobuf,
                _ => crate::family::foxglove::Encoding::Json,
            };
            sink.write(&header, &crate::family::foxglove::encode(encoding, &m))?;
        }
    }
    let written = sink.finish()?;
    Ok(SimReport {
        landmarks,
        stats: sim.stats(),
        written,
    })
}

/// A generated ROS 2 message as the Foxglove schemas carry its values.
fn foxglove_message(m: &SimMessage) -> Result<fx::Message> {
    let timestamp = fx::Timestamp::from_nanos(m.stamp);
    let in_frame = |header: Header, p: &Pose| {
        fx::Message::PoseInFrame(fx::PoseInFrame {
            timestamp,
            frame_id: header.frame_id,
            pose: fx::Pose {
                position: fx::Vector3 {
                    x: p.position.x,
                    y: p.position.y,
                    z: p.position.z,
                },
                orientation: fx::Quaternion {
                    x: p.orientation.x,
                    y: p.orientation.y,
                    z: p.orientation.z,
                    w: p.orientation.w,
                },
            },
        })
    };
    Ok(match m.channel {
        SimChannel::Scan => {
            let s = LaserScan::decode(&m.data)?;
            fx::Message::LaserScan(fx::LaserScan {
                timestamp,
                frame_id: s.header.frame_id,
                pose: fx::Pose::default(),
                start_angle: f64::from(s.angle_min),
                end_angle: f64::from(s.angle_max),
                ranges: s.ranges.iter().map(|&r| f64::from(r)).collect(),
                intensities: Vec::new(),
            })
        }
        SimChannel::Odom => {
            let o = Odometry::decode(&m.data)?;
            in_frame(o.header, &o.pose.pose)
        }
        SimChannel::GroundTruth => {
            let t = PoseStamped::decode(&m.data)?;
            in_frame(t.header, &t.pose)
        }
        SimChannel::InitialPose => {
            let p = PoseWithCovarianceStamped::decode(&m.data)?;
            in_frame(p.header, &p.pose.pose)
        }
    })
}

// ---------------------------------------------------------------------------------------------
// Random numbers

/// Streams of the one seed, one per concern, so that e.g. changing the laser noise does not
/// change the route.
const STREAM_LANDMARKS: u64 = 1;
const STREAM_ROUTE: u64 = 2;
const STREAM_ODOMETRY: u64 = 3;
const STREAM_LASER: u64 = 4;
const STREAM_LATENCY: u64 = 5;

struct Rng(ChaCha8Rng);

impl Rng {
    fn new(seed: u64, stream: u64) -> Rng {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(stream);
        Rng(r)
    }

    /// Uniform in [0, 1), 53 bits.
    fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box–Muller, one value per pair of uniforms).
    fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }

    /// Uniform integer in [lo, hi].
    fn int(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.0.next_u64() % (hi - lo + 1)
    }
}

// ---------------------------------------------------------------------------------------------
// World and ray casting

#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    a: [f64; 2],
    b: [f64; 2],
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Circle {
    c: [f64; 2],
    r: f64,
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Distance along the unit direction `u` from `p` to the segment, if the ray hits it.
fn ray_segment(p: [f64; 2], u: [f64; 2], s: &Segment) -> Option<f64> {
    let e = [s.b[0] - s.a[0], s.b[1] - s.a[1]];
    let denom = cross(u, e);
    if denom.abs() < 1e-15 {
        return None;
    }
    let ap = [s.a[0] - p[0], s.a[1] - p[1]];
    let t = cross(ap, e) / denom;
    let along = cross(ap, u) / denom;
    (t > 0.0 && (0.0..=1.0).contains(&along)).then_some(t)
}

/// Distance along the unit direction `u` from `p` (outside the circle) to the circle's near
/// surface, if the ray hits it.
fn ray_circle(p: [f64; 2], u: [f64; 2], c: &Circle) -> Option<f64> {
    let w = [c.c[0] - p[0], c.c[1] - p[1]];
    let b = w[0] * u[0] + w[1] * u[1];
    let disc = b * b - (w[0] * w[0] + w[1] * w[1] - c.r * c.r);
    if disc < 0.0 {
        return None;
    }
    let t = b - disc.sqrt();
    (t > 0.0).then_some(t)
}

/// The nearest hit of a ray against walls and cylinders; +inf when nothing is hit.
fn cast_ray(p: [f64; 2], u: [f64; 2], walls: &[Segment], circles: &[Circle]) -> f64 {
    let mut best = f64::INFINITY;
    for s in walls {
        if let Some(t) = ray_segment(p, u, s) {
            best = best.min(t);
        }
    }
    for c in circles {
        if let Some(t) = ray_circle(p, u, c) {
            best = best.min(t);
        }
    }
    best
}

fn arena_walls(w: f64, h: f64) -> Vec<Segment> {
    vec![
        Segment {
            a: [0.0, 0.0],
            b: [w, 0.0],
        },
        Segment {
            a: [w, 0.0],
            b: [w, h],
        },
        Segment {
            a: [w, h],
            b: [0.0, h],
        },
        Segment {
            a: [0.0, h],
            b: [0.0, 0.0],
        },
    ]
}

// ---------------------------------------------------------------------------------------------
// Route and landmarks

/// Distance of the route from the walls.
const ROUTE_MARGIN: f64 = 1.2;
/// Smallest radius of curvature of the route.
const ROUTE_MIN_RADIUS: f64 = 0.5;
const ROUTE_POINTS: usize = 4096;
/// Cylinder surface to route.
const ROUTE_CLEARANCE: f64 = 0.65;
/// Cylinder surface to wall.
const WALL_CLEARANCE: f64 = 0.3;
/// Cylinder surface to cylinder surface.
const CYLINDER_CLEARANCE: f64 = 0.6;

/// A closed figure-eight as a dense polyline, in driving order once a direction is chosen.
struct Route {
    points: Vec<[f64; 2]>,
}

impl Route {
    fn new(w: f64, h: f64) -> Route {
        let (cx, cy) = (w / 2.0, h / 2.0);
        let long = (w.max(h) / 2.0 - ROUTE_MARGIN).max(0.5);
        // curvature at the lobes' extremes is 8 a_short / a_long^2
        let short = (w.min(h) / 2.0 - ROUTE_MARGIN)
            .min(long * long / (8.0 * ROUTE_MIN_RADIUS))
            .max(0.2);
        let points = (0..ROUTE_POINTS)
            .map(|i| {
                let u = TAU * i as f64 / ROUTE_POINTS as f64;
                let (a, b) = (long * u.sin(), short * (2.0 * u).sin());
                if w >= h {
                    [cx + a, cy + b]
                } else {
                    [cx + b, cy + a]
                }
            })
            .collect();
        Route { points }
    }

    fn len(&self) -> usize {
        self.points.len()
    }

    fn at(&self, i: usize) -> [f64; 2] {
        self.points[i % self.points.len()]
    }

    /// Whether some route point lies closer than `min` to `p`.
    fn within(&self, p: [f64; 2], min: f64) -> bool {
        let min_sq = min * min;
        self.points
            .iter()
            .any(|q| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) < min_sq)
    }
}

fn place_landmarks(options: &SimulateOptions, route: &Route) -> Result<LandmarkMap> {
    let mut rng = Rng::new(options.seed, STREAM_LANDMARKS);
    let (w, h) = (options.arena_width, options.arena_height);
    let mm = |v: f64| (v * 1000.0).round() / 1000.0;
    let mut placed: Vec<Landmark> = Vec::with_capacity(options.landmarks);
    let attempts = (2000 * options.landmarks).min(100_000);
    for _ in 0..attempts {
        if placed.len() == options.landmarks {
            break;
        }
        let d = mm(rng.range(options.diameter_min, options.diameter_max));
        let r = d / 2.0;
        let x = mm(rng.range(0.0, w));
        let y = mm(rng.range(0.0, h));
        let wall = x.min(y).min(w - x).min(h - y);
        if wall < r + WALL_CLEARANCE {
            continue;
        }
        if placed
            .iter()
            .any(|l| (l.x - x).hypot(l.y - y) < r + l.diameter / 2.0 + CYLINDER_CLEARANCE)
        {
            continue;
        }
        if route.within([x, y], r + ROUTE_CLEARANCE) {
            continue;
        }
        placed.push(Landmark {
            id: placed.len() as u32,
            x,
            y,
            diameter: d,
        });
    }
    if placed.len() < options.landmarks {
        bail!(
            "cannot place {} landmarks in a {} m x {} m arena (placed {}): use fewer landmarks or a larger arena",
            options.landmarks,
            w,
            h,
            placed.len()
        );
    }
    Ok(LandmarkMap {
        frame_id: FRAME_MAP.to_string(),
        landmarks: placed,
    })
}

// ---------------------------------------------------------------------------------------------
// Motion

/// A planar pose with unwrapped heading.
#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    x: f64,
    y: f64,
    th: f64,
}

/// `sin(a) / a`.
fn sinc(a: f64) -> f64 {
    if a.abs() < 1e-4 {
        1.0 - a * a / 6.0
    } else {
        a.sin() / a
    }
}

/// Moves along a circular arc of length `d` turning by `dth` (a straight line when `dth` = 0).
fn arc(s: State, d: f64, dth: f64) -> State {
    let chord = d * sinc(dth / 2.0);
    let dir = s.th + dth / 2.0;
    State {
        x: s.x + chord * dir.cos(),
        y: s.y + chord * dir.sin(),
        th: s.th + dth,
    }
}

fn wrap(a: f64) -> f64 {
    let w = a.sin().atan2(a.cos());
    if w == -PI {
        PI
    } else {
        w
    }
}

const LOOKAHEAD: f64 = 0.5;
const MIN_SPEED: f64 = 0.25;
const MAX_TURN_RATE: f64 = 0.7;
const MAX_ACCEL: f64 = 0.5;
const MAX_TURN_ACCEL: f64 = 3.0;

/// Pure pursuit on the route.
struct Driver {
    route: Route,
    index: usize,
    cruise: f64,
}

impl Driver {
    /// Next command (v, ω) for one control period `dt`, from the true state and the current one.
    fn command(&mut self, s: State, v: f64, w: f64, dt: f64) -> (f64, f64) {
        let n = self.route.len();
        // nearest route point, searching a little behind and well ahead of the last one
        let mut best = (self.index, f64::INFINITY);
        for k in 0..400 {
            let i = (self.index + n - 20 + k) % n;
            let q = self.route.at(i);
            let d = (q[0] - s.x).powi(2) + (q[1] - s.y).powi(2);
            if d < best.1 {
                best = (i, d);
            }
        }
        self.index = best.0;
        // lookahead point
        let mut i = self.index;
        let mut target = self.route.at(i);
        for _ in 0..n {
            i = (i + 1) % n;
            target = self.route.at(i);
            if (target[0] - s.x).powi(2) + (target[1] - s.y).powi(2) >= LOOKAHEAD * LOOKAHEAD {
                break;
            }
        }
        let (dx, dy) = (target[0] - s.x, target[1] - s.y);
        let (sn, cs) = s.th.sin_cos();
        let (lx, ly) = (cs * dx + sn * dy, -sn * dx + cs * dy);
        let curvature = 2.0 * ly / (lx * lx + ly * ly).max(1e-6);
        let v_target = if curvature.abs() > 1e-9 {
            (MAX_TURN_RATE / curvature.abs()).clamp(MIN_SPEED.min(self.cruise), self.cruise)
        } else {
            self.cruise
        };
        let v_next = v + (v_target - v).clamp(-MAX_ACCEL * dt, MAX_ACCEL * dt);
        let w_target = curvature * v_next;
        let w_next = w + (w_target - w).clamp(-MAX_TURN_ACCEL * dt, MAX_TURN_ACCEL * dt);
        (v_next, w_next)
    }
}

// ---------------------------------------------------------------------------------------------
// The generator

/// One message waiting in the reorder buffer, ordered by (log time, generation order).
struct Pending {
    log_time: u64,
    order: u64,
    message: SimMessage,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        (self.log_time, self.order) == (other.log_time, other.order)
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> Ordering {
        (self.log_time, self.order).cmp(&(other.log_time, other.order))
    }
}

/// The streaming generator: an iterator over the log's messages in log-time order.
pub struct Simulation {
    opts: SimulateOptions,
    landmarks: LandmarkMap,
    walls: Vec<Segment>,
    circles: Vec<Circle>,
    driver: Driver,
    /// Beam directions in the laser frame.
    beam_dirs: Vec<[f64; 2]>,
    angle_min: f32,
    angle_max: f32,
    angle_increment: f32,
    rng_odom: Rng,
    rng_laser: Rng,
    rng_latency: Rng,
    /// Next scan period to generate.
    period: u64,
    start: State,
    truth: State,
    v: f64,
    w: f64,
    odom: State,
    /// Measured velocities over the last control period.
    odom_v: f64,
    odom_w: f64,
    bias: f64,
    sequence: [u32; 4],
    order: u64,
    pending: BinaryHeap<Reverse<Pending>>,
    ready: VecDeque<SimMessage>,
    stats: SimStats,
}

impl Simulation {
    /// Validates the options, places the landmarks and puts the robot at its start.
    pub fn new(options: &SimulateOptions) -> Result<Simulation> {
        options.validate()?;
        let route = Route::new(options.arena_width, options.arena_height);
        let landmarks = place_landmarks(options, &route)?;
        let circles = landmarks
            .landmarks
            .iter()
            .map(|l| Circle {
                c: [l.x, l.y],
                r: l.diameter / 2.0,
            })
            .collect();

        // start: a random point of the route, driven in a random direction
        let mut rng_route = Rng::new(options.seed, STREAM_ROUTE);
        let n = route.len();
        let first = rng_route.int(0, n as u64 - 1) as usize;
        let mut route = route;
        if rng_route.uniform() < 0.5 {
            route.points.reverse();
        }
        let index = (n - first) % n;
        let (p, q) = (route.at(index), route.at(index + 1));
        let start = State {
            x: p[0],
            y: p[1],
            th: (q[1] - p[1]).atan2(q[0] - p[0]),
        };

        let full = options.fov >= TAU - 1e-9;
        let increment = if full {
            options.fov / options.beams as f64
        } else {
            options.fov / (options.beams - 1) as f64
        };
        let angle_min = (-options.fov / 2.0) as f32;
        let angle_increment = increment as f32;
        let angle_max =
            (f64::from(angle_min) + (options.beams - 1) as f64 * f64::from(angle_increment)) as f32;
        let beam_dirs = (0..options.beams)
            .map(|i| {
                let a = f64::from(angle_min) + i as f64 * f64::from(angle_increment);
                [a.cos(), a.sin()]
            })
            .collect();

        Ok(Simulation {
            opts: options.clone(),
            landmarks,
            walls: arena_walls(options.arena_width, options.arena_height),
            circles,
            driver: Driver {
                route,
                index,
                cruise: options.speed,
            },
            beam_dirs,
            angle_min,
            angle_max,
            angle_increment,
            rng_odom: Rng::new(options.seed, STREAM_ODOMETRY),
            rng_laser: Rng::new(options.seed, STREAM_LASER),
            rng_latency: Rng::new(options.seed, STREAM_LATENCY),
            period: 0,
            start,
            truth: start,
            v: 0.0,
            w: 0.0,
            odom: State {
                x: 0.0,
                y: 0.0,
                th: 0.0,
            },
            odom_v: 0.0,
            odom_w: 0.0,
            bias: 0.0,
            sequence: [0; 4],
            order: 0,
            pending: BinaryHeap::new(),
            ready: VecDeque::new(),
            stats: SimStats::default(),
        })
    }

    /// The landmark map of this world (also attached to the log).
    pub fn landmarks(&self) -> &LandmarkMap {
        &self.landmarks
    }

    /// Counts and errors so far (final once the iterator is exhausted).
    pub fn stats(&self) -> SimStats {
        let mut s = self.stats;
        let implied = compose(self.start, self.odom);
        s.final_position_error_m = (implied.x - self.truth.x).hypot(implied.y - self.truth.y);
        s.final_heading_error_rad = wrap(implied.th - self.truth.th);
        s
    }

    fn push(&mut self, channel: SimChannel, stamp: u64, log_time: u64, data: Vec<u8>) {
        let seq = &mut self.sequence[channel.index()];
        *seq += 1;
        let message = SimMessage {
            channel,
            topic: channel.topic(),
            sequence: *seq,
            stamp,
            log_time,
            publish_time: log_time,
            data,
        };
        self.order += 1;
        self.pending.push(Reverse(Pending {
            log_time,
            order: self.order,
            message,
        }));
    }

    /// Moves every pending message logged before `before` to the output queue.
    fn release(&mut self, before: u64) {
        while let Some(Reverse(p)) = self.pending.peek() {
            if p.log_time >= before {
                break;
            }
            let Reverse(p) = self.pending.pop().expect("peeked");
            self.ready.push_back(p.message);
        }
    }

    fn generate_period(&mut self) {
        let k = self.period;
        let t0 = self.opts.epoch_ns;
        let dt = ODOM_PERIOD_NS as f64 * 1e-9;
        if k == 0 {
            let msg = initial_pose(self.start, t0);
            self.push(SimChannel::InitialPose, t0, t0, msg.encode());
        }
        for i in 0..ODOM_PER_SCAN {
            let j = k * ODOM_PER_SCAN + i;
            let t = t0 + j * ODOM_PERIOD_NS;
            // odometry at the start of control period j
            let msg = odometry(self.odom, self.odom_v, self.odom_w, t);
            let latency = self.rng_latency.int(1_000_000, 3_000_000);
            self.push(SimChannel::Odom, t, t + latency, msg.encode());
            self.stats.odometry += 1;

            let (v, w) = self.driver.command(self.truth, self.v, self.w, dt);
            (self.v, self.w) = (v, w);

            if i == 0 {
                let ts = t + SCAN_OFFSET_NS;
                let tau = SCAN_OFFSET_NS as f64 * 1e-9;
                let at_scan = arc(self.truth, v * tau, w * tau);
                let scan = self.scan(at_scan, ts);
                let latency = self.rng_latency.int(2_000_000, 8_000_000);
                self.push(SimChannel::Scan, ts, ts + latency, scan.encode());
                let gt = PoseStamped {
                    header: header(ts, FRAME_MAP),
                    pose: ros_pose(at_scan),
                };
                let latency = self.rng_latency.int(500_000, 1_500_000);
                self.push(SimChannel::GroundTruth, ts, ts + latency, gt.encode());
                self.stats.scans += 1;
                self.stats.ground_truth += 1;
            }

            // true motion over the period, and what the wheels make of it
            let (d, dth) = (v * dt, w * dt);
            self.truth = arc(self.truth, d, dth);
            self.stats.distance_m += d.abs();
            self.measure(d, dth, dt);
        }
        self.stats.duration_s = ((k + 1) * ODOM_PER_SCAN - 1) as f64 * dt;
        self.period += 1;
    }

    /// Integrates one control period of wheel odometry with the drift model.
    fn measure(&mut self, d: f64, dth: f64, dt: f64) {
        let drift = self.opts.drift;
        let half = self.opts.wheel_base / 2.0;
        let (left, right) = (d - dth * half, d + dth * half);
        let mut noisy = |travel: f64, scale: f64| {
            let mut m = travel * (1.0 + scale);
            if drift.wheel_noise > 0.0 {
                m += drift.wheel_noise * travel.abs().sqrt() * self.rng_odom.normal();
            }
            m
        };
        let left_m = noisy(left, drift.left_scale);
        let right_m = noisy(right, drift.right_scale);
        let d_m = (left_m + right_m) / 2.0;
        let dth_m = (right_m - left_m) / self.opts.wheel_base + self.bias * dt;
        self.odom = arc(self.odom, d_m, dth_m);
        (self.odom_v, self.odom_w) = (d_m / dt, dth_m / dt);
        if drift.bias_sigma > 0.0 {
            let decay = (-dt / drift.bias_tau).exp();
            self.bias = self.bias * decay
                + drift.bias_sigma * (1.0 - decay * decay).sqrt() * self.rng_odom.normal();
        }
    }

    /// One scan from the base pose `s` (the laser sits at the base).
    fn scan(&mut self, s: State, stamp: u64) -> LaserScan {
        let (sn, cs) = s.th.sin_cos();
        let p = [s.x, s.y];
        let o = &self.opts;
        let mut ranges = Vec::with_capacity(self.beam_dirs.len());
        for d in &self.beam_dirs {
            let u = [cs * d[0] - sn * d[1], sn * d[0] + cs * d[1]];
            let mut r = cast_ray(p, u, &self.walls, &self.circles);
            if r.is_finite() && o.range_noise > 0.0 {
                r += o.range_noise * self.rng_laser.normal();
            }
            let dropped = o.dropout > 0.0 && self.rng_laser.uniform() < o.dropout;
            let value = if dropped {
                match o.dropout_as {
                    Dropout::NoReturn => f32::INFINITY,
                    Dropout::Invalid => f32::NAN,
                }
            } else if r > o.range_max || !r.is_finite() {
                f32::INFINITY
            } else {
                r.max(o.range_min) as f32
            };
            ranges.push(value);
        }
        LaserScan {
            header: header(stamp, FRAME_LASER),
            angle_min: self.angle_min,
            angle_max: self.angle_max,
            angle_increment: self.angle_increment,
            time_increment: 0.0,
            scan_time: (SCAN_PERIOD_NS as f64 * 1e-9) as f32,
            range_min: o.range_min as f32,
            range_max: o.range_max as f32,
            ranges,
            intensities: Vec::new(),
        }
    }
}

impl Iterator for Simulation {
    type Item = SimMessage;

    fn next(&mut self) -> Option<SimMessage> {
        loop {
            if let Some(m) = self.ready.pop_front() {
                return Some(m);
            }
            if self.period < self.opts.scans as u64 {
                self.generate_period();
                // everything later has a stamp, and so a log time, at or after the next period
                let next = self.opts.epoch_ns + self.period * SCAN_PERIOD_NS;
                self.release(next);
            } else if !self.pending.is_empty() {
                self.release(u64::MAX);
            } else {
                return None;
            }
        }
    }
}

/// `a ∘ b`: the pose `b`, given relative to `a`.
fn compose(a: State, b: State) -> State {
    let (sn, cs) = a.th.sin_cos();
    State {
        x: a.x + cs * b.x - sn * b.y,
        y: a.y + sn * b.x + cs * b.y,
        th: a.th + b.th,
    }
}

fn header(stamp: u64, frame: &str) -> Header {
    Header {
        stamp: Time::from_nanos(stamp).expect("validated stamp range"),
        frame_id: frame.to_string(),
    }
}

fn ros_pose(s: State) -> Pose {
    let [x, y, z, w] = quaternion_from_yaw(s.th);
    Pose {
        position: Point {
            x: s.x,
            y: s.y,
            z: 0.0,
        },
        orientation: Quaternion { x, y, z, w },
    }
}

/// Diagonal 6x6 covariance (x, y, z, roll, pitch, yaw).
fn diagonal(d: [f64; 6]) -> [f64; 36] {
    let mut c = [0.0; 36];
    for (i, v) in d.into_iter().enumerate() {
        c[i * 7] = v;
    }
    c
}

fn odometry(s: State, v: f64, w: f64, stamp: u64) -> Odometry {
    // the diagonals ros2_control's diff_drive_controller publishes by default
    let cov = diagonal([0.001, 0.001, 0.001, 0.001, 0.001, 0.01]);
    Odometry {
        header: header(stamp, FRAME_ODOM),
        child_frame_id: FRAME_BASE.to_string(),
        pose: PoseWithCovariance {
            pose: ros_pose(s),
            covariance: cov,
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: v,
                    y: 0.0,
                    z: 0.0,
                },
                angular: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: w,
                },
            },
            covariance: cov,
        },
    }
}

fn initial_pose(s: State, stamp: u64) -> PoseWithCovarianceStamped {
    PoseWithCovarianceStamped {
        header: header(stamp, FRAME_MAP),
        // the true pose: a tiny covariance (1 mm, 1 mrad)
        pose: PoseWithCovariance {
            pose: ros_pose(s),
            covariance: diagonal([1e-6, 1e-6, 0.0, 0.0, 0.0, 1e-6]),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::detect::{detect, BeamGeometry, DetectParams};
    use crate::core::geometry::yaw_from_quaternion;

    fn small(scans: usize) -> SimulateOptions {
        SimulateOptions {
            scans,
            ..SimulateOptions::default()
        }
    }

    fn state_of(p: &Pose) -> State {
        let q = p.orientation;
        State {
            x: p.position.x,
            y: p.position.y,
            th: yaw_from_quaternion(q.x, q.y, q.z, q.w),
        }
    }

    fn of(log: &SimLog, channel: SimChannel) -> Vec<&SimMessage> {
        log.messages
            .iter()
            .filter(|m| m.channel == channel)
            .collect()
    }

    #[test]
    fn same_seed_same_messages_other_seed_other_messages() {
        let a = simulate(&small(30));
        let b = simulate(&small(30));
        assert_eq!(a, b);
        let c = simulate(&SimulateOptions {
            seed: 2,
            ..small(30)
        });
        assert_ne!(a.landmarks, c.landmarks);
        assert_ne!(a.messages, c.messages);
        // the laser noise stream does not move the route or the landmarks
        let d = simulate(&SimulateOptions {
            range_noise: 0.0,
            ..small(30)
        });
        assert_eq!(a.landmarks, d.landmarks);
        assert_eq!(
            of(&a, SimChannel::GroundTruth),
            of(&d, SimChannel::GroundTruth)
        );
        assert_ne!(of(&a, SimChannel::Scan), of(&d, SimChannel::Scan));
    }

    #[test]
    fn rays_hit_one_wall_and_one_cylinder() {
        let wall = [Segment {
            a: [5.0, -10.0],
            b: [5.0, 10.0],
        }];
        let cyl = [Circle {
            c: [3.0, 0.0],
            r: 0.5,
        }];
        // along +x: the cylinder's front at 2.5 m, in front of the wall at 5 m
        assert!((cast_ray([0.0, 0.0], [1.0, 0.0], &wall, &cyl) - 2.5).abs() < 1e-12);
        assert!((cast_ray([0.0, 0.0], [1.0, 0.0], &wall, &[]) - 5.0).abs() < 1e-12);
        // passing above the cylinder (y = 1): the wall
        assert!((cast_ray([0.0, 1.0], [1.0, 0.0], &wall, &cyl) - 5.0).abs() < 1e-12);
        // grazing chord at y = 0.3: 3 - sqrt(0.25 - 0.09) = 2.6
        assert!((cast_ray([0.0, 0.3], [1.0, 0.0], &wall, &cyl) - 2.6).abs() < 1e-12);
        // diagonal to the wall: 45°, x = 5 at distance 5·√2
        let u = [0.5f64.sqrt(), 0.5f64.sqrt()];
        assert!((cast_ray([0.0, 0.0], u, &wall, &[]) - 50f64.sqrt()).abs() < 1e-12);
        // away from both, and past the wall's end
        assert_eq!(
            cast_ray([0.0, 0.0], [-1.0, 0.0], &wall, &cyl),
            f64::INFINITY
        );
        assert_eq!(
            cast_ray([0.0, 20.0], [1.0, 0.0], &wall, &cyl),
            f64::INFINITY
        );
    }

    #[test]
    fn message_counts_and_log_order() {
        let log = simulate(&small(7));
        assert_eq!(of(&log, SimChannel::Scan).len(), 7);
        assert_eq!(of(&log, SimChannel::GroundTruth).len(), 7);
        assert_eq!(of(&log, SimChannel::Odom).len(), 35);
        assert_eq!(of(&log, SimChannel::InitialPose).len(), 1);
        assert_eq!(log.messages.len(), 50);
        assert_eq!(log.messages[0].channel, SimChannel::InitialPose);
        assert!(log
            .messages
            .windows(2)
            .all(|w| w[0].log_time <= w[1].log_time));
        for ch in SimChannel::ALL {
            let seqs: Vec<u32> = of(&log, ch).iter().map(|m| m.sequence).collect();
            assert_eq!(seqs, (1..=seqs.len() as u32).collect::<Vec<_>>());
        }
        assert_eq!(
            (log.stats.scans, log.stats.odometry, log.stats.ground_truth),
            (7, 35, 7)
        );
    }

    #[test]
    fn stamps_are_staggered_and_logged_late() {
        let log = simulate(&small(50));
        let t0 = DEFAULT_EPOCH_NS;
        let odom: Vec<u64> = of(&log, SimChannel::Odom).iter().map(|m| m.stamp).collect();
        assert_eq!(odom[0], t0);
        assert!(odom.windows(2).all(|w| w[1] - w[0] == ODOM_PERIOD_NS));
        for (k, m) in of(&log, SimChannel::Scan).iter().enumerate() {
            assert_eq!(m.stamp, t0 + k as u64 * SCAN_PERIOD_NS + SCAN_OFFSET_NS);
            assert_ne!((m.stamp - t0) % ODOM_PERIOD_NS, 0);
            assert!((2_000_000..=8_000_000).contains(&(m.log_time - m.stamp)));
            let scan = LaserScan::decode(&m.data).unwrap();
            assert_eq!(scan.header.stamp.to_nanos(), Some(m.stamp));
        }
        for m in &log.messages {
            assert!(m.log_time >= m.stamp);
            if m.channel != SimChannel::InitialPose {
                assert!(m.log_time > m.stamp);
            }
        }
    }

    #[test]
    fn every_message_decodes() {
        let o = small(3);
        let log = simulate(&o);
        let scan = LaserScan::decode(&of(&log, SimChannel::Scan)[0].data).unwrap();
        assert_eq!(scan.header.frame_id, FRAME_LASER);
        assert_eq!(scan.ranges.len(), 360);
        assert_eq!(scan.angle_min, -PI as f32);
        assert!((f64::from(scan.angle_increment) - TAU / 360.0).abs() < 1e-7);
        assert_eq!((scan.range_min, scan.range_max), (0.05, 12.0));
        assert!(scan
            .ranges
            .iter()
            .all(|r| r.is_infinite() || (0.05..=12.0).contains(r)));
        let odom = Odometry::decode(&of(&log, SimChannel::Odom)[0].data).unwrap();
        assert_eq!(
            (odom.header.frame_id.as_str(), odom.child_frame_id.as_str()),
            (FRAME_ODOM, FRAME_BASE)
        );
        assert_eq!(
            odom.pose.pose,
            ros_pose(State {
                x: 0.0,
                y: 0.0,
                th: 0.0
            })
        );
        let gt = PoseStamped::decode(&of(&log, SimChannel::GroundTruth)[0].data).unwrap();
        assert_eq!(gt.header.frame_id, FRAME_MAP);
        let init =
            PoseWithCovarianceStamped::decode(&of(&log, SimChannel::InitialPose)[0].data).unwrap();
        assert_eq!(init.header.frame_id, FRAME_MAP);
        assert_eq!(init.header.stamp.to_nanos(), Some(DEFAULT_EPOCH_NS));
        let (p, s) = (state_of(&init.pose.pose), state_of(&gt.pose));
        // 13 ms after a standing start: nearly the same pose
        assert!((p.x - s.x).hypot(p.y - s.y) < 1e-3);
        // the landmarks lie inside the arena, and are the ones attached
        assert_eq!(log.landmarks.landmarks.len(), 8);
        assert_eq!(landmark_map(&o).unwrap(), log.landmarks);
        for l in &log.landmarks.landmarks {
            assert!((0.18..=0.21).contains(&l.diameter));
            assert!(l.x > 0.3 && l.x < 7.7 && l.y > 0.3 && l.y < 5.7, "{l:?}");
        }
    }

    /// Odometry pose composed with the constant true motion up to the scan stamp.
    fn odom_at_scans(log: &SimLog) -> Vec<State> {
        let odom: Vec<Odometry> = of(log, SimChannel::Odom)
            .iter()
            .map(|m| Odometry::decode(&m.data).unwrap())
            .collect();
        let tau = SCAN_OFFSET_NS as f64 * 1e-9;
        (0..log.stats.scans as usize)
            .map(|k| {
                let base = &odom[k * ODOM_PER_SCAN as usize];
                let next = &odom[k * ODOM_PER_SCAN as usize + 1].twist.twist;
                arc(
                    state_of(&base.pose.pose),
                    next.linear.x * tau,
                    next.angular.z * tau,
                )
            })
            .collect()
    }

    #[test]
    fn exact_odometry_without_drift_and_plausible_drift_with_it() {
        let exact = simulate(&SimulateOptions {
            drift: OdomDrift::none(),
            ..small(300)
        });
        let init = PoseWithCovarianceStamped::decode(&of(&exact, SimChannel::InitialPose)[0].data)
            .unwrap();
        let start = state_of(&init.pose.pose);
        let truth: Vec<State> = of(&exact, SimChannel::GroundTruth)
            .iter()
            .map(|m| state_of(&PoseStamped::decode(&m.data).unwrap().pose))
            .collect();
        for (o, t) in odom_at_scans(&exact).iter().zip(&truth) {
            let implied = compose(start, *o);
            assert!(
                (implied.x - t.x).abs() < 1e-9 && (implied.y - t.y).abs() < 1e-9,
                "{implied:?} {t:?}"
            );
            assert!(wrap(implied.th - t.th).abs() < 1e-9);
        }
        assert!(exact.stats.final_position_error_m < 1e-9);
        assert!(exact.stats.distance_m > 10.0, "{:?}", exact.stats);

        // 30 s, ~12 m with the default drift: a clear but plausible error
        let drifting = simulate(&small(300));
        assert_eq!(drifting.landmarks, exact.landmarks);
        let s = drifting.stats;
        assert!(
            s.final_position_error_m > 0.05 && s.final_position_error_m < 5.0,
            "{s:?}"
        );
        assert!(
            s.final_heading_error_rad.abs() > 0.05 && s.final_heading_error_rad.abs() < 1.5,
            "{s:?}"
        );
        // the truth is the same, only the odometry differs
        assert_eq!(
            of(&drifting, SimChannel::GroundTruth),
            of(&exact, SimChannel::GroundTruth)
        );
    }

    #[test]
    fn the_robot_keeps_clear_of_the_cylinders_and_walls() {
        for seed in 1..6 {
            let log = simulate(&SimulateOptions {
                seed,
                beams: 2, // only the motion matters here
                ..small(1500)
            });
            for m in of(&log, SimChannel::GroundTruth) {
                let p = PoseStamped::decode(&m.data).unwrap().pose.position;
                for l in &log.landmarks.landmarks {
                    let d = (p.x - l.x).hypot(p.y - l.y) - l.diameter / 2.0;
                    assert!(d >= 0.5, "seed {seed}: {d} m from cylinder {l:?} at {p:?}");
                }
                assert!(p.x > 0.8 && p.x < 7.2 && p.y > 0.8 && p.y < 5.2, "{p:?}");
            }
            // speed in range
            let d = log.stats.distance_m / log.stats.duration_s;
            assert!((0.3..=0.5).contains(&d), "mean speed {d}");
        }
    }

    #[test]
    fn detector_sees_the_cylinders() {
        let log = simulate(&SimulateOptions {
            range_noise: 0.0,
            dropout: 0.0,
            ..small(400)
        });
        let lms = &log.landmarks.landmarks;
        let (mut errors, mut radial) = (Vec::new(), Vec::new());
        let truths = of(&log, SimChannel::GroundTruth);
        for (m, g) in of(&log, SimChannel::Scan).iter().zip(truths) {
            let scan = LaserScan::decode(&m.data).unwrap();
            let pose = state_of(&PoseStamped::decode(&g.data).unwrap().pose);
            let beams = BeamGeometry {
                angle_min: f64::from(scan.angle_min),
                angle_increment: f64::from(scan.angle_increment),
                range_min: f64::from(scan.range_min),
                range_max: f64::from(scan.range_max),
            };
            for c in detect(&scan.ranges, &beams, &DetectParams::default()) {
                let q = compose(
                    pose,
                    State {
                        x: c.cyl_laser.x,
                        y: c.cyl_laser.y,
                        th: 0.0,
                    },
                );
                let (e, l) = lms.iter().map(|l| ((q.x - l.x).hypot(q.y - l.y), l)).fold(
                    (f64::INFINITY, &lms[0]),
                    |a, b| if b.0 < a.0 { b } else { a },
                );
                let range = (l.x - pose.x).hypot(l.y - pose.y);
                if (1.0..=4.0).contains(&range) && e < 0.3 {
                    errors.push(e);
                    radial.push(c.depth + DetectParams::default().cylinder_offset - range);
                }
            }
        }
        errors.sort_by(f64::total_cmp);
        let median = errors[errors.len() / 2];
        assert!(
            errors.len() > 400 * 3,
            "{} detections at 1–4 m in 400 scans",
            errors.len()
        );
        assert!(median < 0.015, "median centre error {median} m");
        // the default offset suits the default diameters: no bias along the beam
        let bias = radial.iter().sum::<f64>() / radial.len() as f64;
        assert!(bias.abs() < 0.006, "mean radial error {bias} m");
    }

    #[test]
    fn options_are_checked() {
        assert!(SimulateOptions::default().validate().is_ok());
        assert!(Simulation::new(&small(0)).is_err());
        assert!(Simulation::new(&SimulateOptions {
            landmarks: 200,
            ..small(1)
        })
        .is_err());
        assert!(Simulation::new(&SimulateOptions {
            epoch_ns: 2_200_000_000_000_000_000,
            ..small(1)
        })
        .is_err());
        assert!(Simulation::new(&SimulateOptions {
            fov: 7.0,
            ..small(1)
        })
        .is_err());
        let narrow = simulate(&SimulateOptions {
            fov: PI,
            beams: 181,
            ..small(1)
        });
        let scan = LaserScan::decode(&of(&narrow, SimChannel::Scan)[0].data).unwrap();
        assert_eq!((scan.angle_min, scan.ranges.len()), (-PI as f32 / 2.0, 181));
        assert!((f64::from(scan.angle_max) - PI / 2.0).abs() < 1e-5);
    }

    #[test]
    fn writes_a_readable_mcap() {
        let dir = std::env::temp_dir().join(format!("posefix-simulate-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("sim.mcap");
        let o = small(20);
        let report = write_simulation(&o, &out).unwrap();
        assert_eq!(report.written.messages, 20 * 7 + 1);
        assert_eq!(report.written.attachments, 1);
        let bytes = std::fs::read(&out).unwrap();
        let log = simulate(&o);
        let read: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(read.len(), log.messages.len());
        for (r, m) in read.iter().zip(&log.messages) {
            assert_eq!(
                (r.channel.topic.as_str(), r.log_time, &r.data[..]),
                (m.topic, m.log_time, &m.data[..])
            );
        }
        let again = dir.join("again.mcap");
        write_simulation(&o, &again).unwrap();
        assert_eq!(
            std::fs::read(&again).unwrap(),
            bytes,
            "same options, same bytes"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// `cargo test --release --lib simulate::tests::timing -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn timing() {
        let dir =
            std::env::temp_dir().join(format!("posefix-simulate-timing-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("sim.mcap");
        let o = small(20_000);
        let start = std::time::Instant::now();
        let n = Simulation::new(&o).unwrap().count();
        let generate = start.elapsed();
        let start = std::time::Instant::now();
        let report = write_simulation(&o, &out).unwrap();
        let write = start.elapsed();
        let size = std::fs::metadata(&out).unwrap().len();
        println!(
            "20000 scans: {n} messages generated in {generate:?}, written in {write:?}, {size} bytes; {:?}",
            report.stats
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
