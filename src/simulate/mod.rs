//! A generator of realistic robot logs (ROS 2, or the same in Foxglove schemas): the engine of
//! `posefix simulate`.
//!
//! ```text
//! arena (walls) + cylinders (+ clutter, walking people) ─┐
//! figure-eight route ─▶ pure pursuit ─▶ true motion (v, ω per 20 ms) ─┬─▶ /ground_truth, /initialpose
//!                       (+ a kidnap along the route)                  ├─▶ wheels + drift (+ jumps, slips) ─▶ /odom
//!                                                                     └─▶ ray casting + noise ─▶ /scan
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
//! **The hard cases** (issue 15), each off by default and each from a stream of its own, so
//! that with them off not a bit of the output changes (`default_output_is_unchanged`):
//!
//! - *People* (`people`): walking cylinders 0.35–0.45 m across, not in the map. Each walks in
//!   a straight line at 0.5–1.2 m/s (drawn per leg) to a random waypoint 0.2 m clear of the
//!   walls, and there pauses 0.5–3 s half of the time. One about to walk into a cylinder or
//!   another person (closer than 0.1 m surface to surface, and getting closer) turns to a new
//!   waypoint; one about to come within 0.8 m (surface to the robot's centre) of the robot
//!   waits. The robot does not see them (its motion and odometry are those without people),
//!   so a person it comes too close to is pushed aside to 0.5 m (along the wall when cornered):
//!   the robot's centre is always at least 0.5 m from a person's surface. They move once per
//!   control period; a scan sees them where they are at its stamp, and they occlude. (A pushed
//!   person may touch a cylinder; after a kidnap one may be pushed a long way at once.)
//! - *Clutter* (`clutter`): static cylinders of 0.06–0.12 m or 0.30–0.50 m (a fair coin),
//!   placed after the landmarks by the same rules and clear of them, not in the map: a
//!   detector that checks the diameter can tell them apart.
//! - *Heading jumps* (`heading_jump_rate` per second, a Poisson process): at each event the
//!   odometry's heading turns by a uniform ±`heading_jump_max` (default 0.25 rad) at the end of
//!   the control period it falls in, as when a wheel slips; the robot itself does not turn.
//! - *Slips* (`slip_rate` per second, Poisson): the odometry counts the travel of the control
//!   period the event falls in `slip_max · U(-1, 1)` (default 0.3 m) longer, along the period's
//!   arc, as when the wheels spin or skid. Jumps and slips change the odometry's pose only: its
//!   twist stays the wheels' measure, which does not show them.
//! - *Kidnap* (`kidnap_at` = scan K, from 0): at the start of scan K's period, 13 ms before
//!   its stamp, the true robot is carried `kidnap_fraction` (default 1/3) of the route's length
//!   ahead along the route, put on the route heading along it, and drives on at its speed. The
//!   odometry is not told: it goes on without a jump; `/ground_truth` shows the jump.
//!
//! [`SimStats`] counts the people, clutter, jumps and slips and gives the kidnap's time;
//! [`Simulation::events`] (and [`SimLog::events`]) lists each jump, slip and the kidnap with
//! its stamp, [`Simulation::clutter`] the clutter.
//!
//! **Timing.** Header stamps are on the epoch `t0 = epoch_ns`: odometry at `t0 + 20 ms · j`,
//! scans and ground truth at `t0 + 100 ms · k + 13 ms`, so no scan falls on an odometry stamp.
//! Each message is logged (MCAP log and publish time) a little after its stamp: scans 2–8 ms,
//! odometry 1–3 ms, ground truth 0.5–1.5 ms, uniformly at random; `/initialpose` at `t0`
//! exactly. Messages come out in log-time order (ties in generation order).
//!
//! **Determinism.** Everything random comes from ChaCha8 generators seeded from `seed`, one
//! stream per concern (landmarks, route, odometry, laser, latency; people, clutter, heading
//! jumps, slips), read as raw 64-bit words
//! and turned into uniforms and Gaussians (Box–Muller) here, so the output does not depend on
//! the version of any distribution crate: same options → same messages → same bytes. (The
//! floating-point functions `sin`, `cos`, `ln`, `atan2` come from the platform's libm.)
//!
//! **Streaming.** [`Simulation`] is an iterator that generates one scan period (100 ms) at a
//! time and holds back only the messages whose log time may still be overtaken, so memory
//! stays constant however many scans are asked for. [`simulate`] collects it;
//! [`write_simulation`] streams it into an MCAP file.
//!
//! **Families.** The generator makes values ([`SimValue`]); [`write_simulation`] encodes each
//! straight in the family of `family` through its [`Encoder`]: ROS 2 as above, or the Foxglove
//! schemas in JSON or protobuf: the scans as `foxglove.LaserScan` (frame `laser`, identity
//! pose, from `angle_min` to `angle_max`), and the odometry (frame `odom`), the ground truth and
//! the initial pose (frame `map`) as `foxglove.PoseInFrame`, on the same topics. The twist and
//! the covariances have no place there and are left out.
//!
//! ```text
//! options.rs    SimulateOptions and their checks
//! world.rs      the arena's walls, the route, the cylinders and clutter, ray casting
//! people.rs     the walking people
//! drive.rs      planar poses, arcs, pure pursuit
//! random.rs     the seeded streams
//! generator.rs  Simulation: one scan period at a time, in log-time order
//! write.rs      the MCAP file in the family asked for
//! ```

mod drive;
mod generator;
mod options;
mod people;
mod random;
#[cfg(test)]
mod tests;
mod world;
mod write;

pub use generator::Simulation;
pub use options::{Dropout, OdomDrift, SimulateOptions};
pub use write::write_simulation;

use crate::family::encode::{Encoder, Input, OdometryValues, PlanarPose, ScanValues};
use crate::io::sink::SinkError;
use crate::io::sink::Written;
use crate::landmarks::{Landmark, LandmarkMap};
#[cfg(test)]
use {drive::*, world::*};

/// Why a simulation cannot be made or written.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// An option outside its range: what was expected against what was found.
    #[error("{0}")]
    InvalidOption(String),
    /// The cylinders or people (`what`) do not fit into the arena.
    #[error(
        "cannot place {wanted} {what} in a {width} m x {height} m arena (placed {placed}): use fewer {what} or a larger arena"
    )]
    Crowded {
        what: &'static str,
        wanted: usize,
        placed: usize,
        width: f64,
        height: f64,
    },
    /// The output file.
    #[error(transparent)]
    Write(#[from] SinkError),
}

/// Topic of the laser scans (`sensor_msgs/msg/LaserScan`).
pub const TOPIC_SCAN: &str = "/scan";
/// Topic of the wheel odometry (`nav_msgs/msg/Odometry`).
pub const TOPIC_ODOM: &str = "/odom";
/// Topic of the true base pose at each scan stamp (`geometry_msgs/msg/PoseStamped`).
pub const TOPIC_GROUND_TRUTH: &str = "/ground_truth";
/// Topic of the true start pose (`geometry_msgs/msg/PoseWithCovarianceStamped`, latched).
pub const TOPIC_INITIALPOSE: &str = "/initialpose";
/// Topic of the laser's mount, once at the start (`tf2_msgs/msg/TFMessage`, latched).
pub const TOPIC_TF_STATIC: &str = "/tf_static";
/// Name of the landmark map attachment.
pub const LANDMARKS_ATTACHMENT: &str = "landmarks.json";

/// Frame of the map (ground truth, initial pose, landmarks).
pub const FRAME_MAP: &str = "map";
/// Frame of the odometry.
pub const FRAME_ODOM: &str = "odom";
/// The odometry's child frame, the robot base.
pub const FRAME_BASE: &str = "base_link";
/// Frame of the scans; mounted at `base_link` with the identity (on `/tf_static`).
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

/// The channels of a simulated log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SimChannel {
    Scan,
    Odom,
    GroundTruth,
    InitialPose,
    /// The laser's mount (`base_link` → `laser`, the identity), once at the start.
    TfStatic,
}

impl SimChannel {
    /// Every channel, in the order [`write_simulation`] adds them.
    pub const ALL: [SimChannel; 5] = [
        SimChannel::Scan,
        SimChannel::Odom,
        SimChannel::GroundTruth,
        SimChannel::InitialPose,
        SimChannel::TfStatic,
    ];

    pub fn topic(self) -> &'static str {
        match self {
            SimChannel::Scan => TOPIC_SCAN,
            SimChannel::Odom => TOPIC_ODOM,
            SimChannel::GroundTruth => TOPIC_GROUND_TRUTH,
            SimChannel::InitialPose => TOPIC_INITIALPOSE,
            SimChannel::TfStatic => TOPIC_TF_STATIC,
        }
    }

    /// What the channel carries, for the family's encoder.
    pub fn input(self) -> Input {
        match self {
            SimChannel::Scan => Input::LaserScan,
            SimChannel::Odom => Input::Odometry,
            SimChannel::GroundTruth => Input::Truth,
            SimChannel::InitialPose => Input::InitialPose,
            SimChannel::TfStatic => Input::StaticTransform,
        }
    }

    /// Whether the topic is latched (QoS durability transient_local).
    pub fn transient_local(self) -> bool {
        matches!(self, SimChannel::InitialPose | SimChannel::TfStatic)
    }

    pub(super) fn index(self) -> usize {
        self as usize
    }
}

/// One generated message: its values and times.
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
    pub value: SimValue,
}

/// A planar pose with its heading as the generator has it (not wrapped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimPose {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

/// What a generated message says, before it is encoded in a family.
#[derive(Debug, Clone, PartialEq)]
pub enum SimValue {
    /// A scan of the laser (frame `laser`).
    Scan(ScanValues),
    /// The odometry's pose of `base_link` in `odom`, and the velocity (forward m/s, turn
    /// rad/s) measured over the period that ends at the stamp.
    Odometry { pose: SimPose, velocity: (f64, f64) },
    /// The true pose of `base_link` in `map`.
    Truth(SimPose),
    /// The true start pose in `map`.
    InitialPose(SimPose),
    /// The laser's pose in `base_link`.
    LaserMount(SimPose),
}

/// Diagonal 6x6 covariance (x, y, z, roll, pitch, yaw).
const fn diagonal(d: [f64; 6]) -> [f64; 36] {
    let mut c = [0.0; 36];
    let mut i = 0;
    while i < 6 {
        c[i * 7] = d[i];
        i += 1;
    }
    c
}

/// The odometry's covariance, of the pose and the twist: the diagonals ros2_control's
/// diff_drive_controller publishes by default.
const ODOMETRY_COVARIANCE: [f64; 36] = diagonal([0.001, 0.001, 0.001, 0.001, 0.001, 0.01]);
/// The initial pose is the true pose: a tiny covariance (1 mm, 1 mrad).
const INITIAL_POSE_COVARIANCE: [f64; 36] = diagonal([1e-6, 1e-6, 0.0, 0.0, 0.0, 1e-6]);

impl SimMessage {
    /// The message in the family of `encoder`.
    pub fn encode(&self, encoder: Encoder) -> Vec<u8> {
        let at = |frame_id, p: &SimPose| PlanarPose {
            stamp: self.stamp,
            frame_id,
            x: p.x,
            y: p.y,
            yaw: p.yaw,
        };
        match &self.value {
            SimValue::Scan(s) => encoder.laser_scan(self.stamp, FRAME_LASER, s),
            SimValue::Odometry { pose, velocity } => encoder.odometry(&OdometryValues {
                pose: at(FRAME_ODOM, pose),
                child_frame_id: FRAME_BASE,
                velocity: *velocity,
                covariance: ODOMETRY_COVARIANCE,
            }),
            SimValue::Truth(p) => encoder.truth(&at(FRAME_MAP, p)),
            SimValue::InitialPose(p) => {
                encoder.initial_pose(&at(FRAME_MAP, p), INITIAL_POSE_COVARIANCE)
            }
            SimValue::LaserMount(p) => encoder.transform(&at(FRAME_BASE, p), FRAME_LASER),
        }
    }
}

/// A whole simulated log, in memory (for small logs and tests).
#[derive(Debug, Clone, PartialEq)]
pub struct SimLog {
    pub landmarks: LandmarkMap,
    /// The static cylinders that are not in the map (`clutter`).
    pub clutter: Vec<Landmark>,
    /// In log-time order.
    pub messages: Vec<SimMessage>,
    pub stats: SimStats,
    /// The heading jumps, slips and the kidnap, in time order.
    pub events: Vec<SimEvent>,
}

/// Something a hard case did to the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimEvent {
    /// Nanoseconds, on the header stamps' clock: for a heading jump or slip the stamp of the
    /// first odometry message that shows it; for the kidnap the moment it happens, 13 ms
    /// before the stamp of the first scan after it.
    pub stamp: u64,
    pub kind: SimEventKind,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimEventKind {
    /// The odometry's heading jumped by this many radians (the truth did not turn).
    HeadingJump(f64),
    /// The odometry counted this many metres more travel along its heading than the truth did.
    Slip(f64),
    /// The true robot was carried from one pose to the other (the odometry did not notice).
    Kidnap { from: SimPose, to: SimPose },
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
    /// Walking people in the arena.
    pub people: usize,
    /// Static cylinders that are not in the map.
    pub clutter: usize,
    /// Heading jumps of the odometry.
    pub heading_jumps: u64,
    /// Distance slips of the odometry.
    pub slips: u64,
    /// When the robot was kidnapped (see [`SimEvent::stamp`]), if it was.
    pub kidnap_ns: Option<u64>,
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
    let clutter = sim.clutter().to_vec();
    let messages: Vec<SimMessage> = sim.by_ref().collect();
    SimLog {
        landmarks,
        clutter,
        messages,
        stats: sim.stats(),
        events: sim.events().to_vec(),
    }
}

/// Only the landmark map the options give (cheap: no motion is simulated).
pub fn landmark_map(options: &SimulateOptions) -> Result<LandmarkMap, SimulateError> {
    options.validate()?;
    let route = world::Route::new(options.arena_width, options.arena_height);
    world::place_landmarks(options, &route)
}
