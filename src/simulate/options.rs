//! The options of a simulation ([`SimulateOptions`], with the drift and dropout models) and the
//! checks that they describe a world that can be simulated.

use super::SimulateError;
use super::{DEFAULT_EPOCH_NS, SCAN_PERIOD_NS};
use crate::codec::ros2::Time;
use crate::family::Family;

/// Returns an [`SimulateError::InvalidOption`] with a formatted message.
macro_rules! invalid {
    ($($arg:tt)*) => {
        return Err(SimulateError::InvalidOption(format!($($arg)*)))
    };
}
use std::f64::consts::{PI, TAU};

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
    /// Number of landmarks (the cylinders of the map). Default 8.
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
    /// The family [`super::write_simulation`] encodes the messages in (the
    /// [`super::Simulation`] itself makes values). Default ROS 2.
    pub family: Family,
    /// Number of people walking through the arena (cylinders of 0.35–0.45 m, not in the map,
    /// occluding). Default 0.
    pub people: usize,
    /// Number of static cylinders that are not landmarks (diameters 0.06–0.12 m or 0.30–0.50
    /// m, not in the map). Default 0.
    pub clutter: usize,
    /// Heading jumps of the odometry, events per second (Poisson). Default 0 (none).
    pub heading_jump_rate: f64,
    /// Largest heading jump, radians: each is uniform in ±this. Default 0.25.
    pub heading_jump_max: f64,
    /// Distance slips of the odometry, events per second (Poisson). Default 0 (none).
    pub slip_rate: f64,
    /// Largest slip, metres: each adds uniform ±this to one control period's travel. Default
    /// 0.3.
    pub slip_max: f64,
    /// Kidnap the robot just before this scan (0-based; at least 1, below `scans`). Default
    /// none.
    pub kidnap_at: Option<usize>,
    /// How far along its route the kidnapped robot is carried, as a fraction of the route's
    /// length, in (0, 1). Default 1/3.
    pub kidnap_fraction: f64,
}

/// The most people, clutter cylinders and events per second the options accept.
const MAX_PEOPLE: usize = 50;
const MAX_CLUTTER: usize = 200;
const MAX_EVENT_RATE: f64 = 50.0;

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
            people: 0,
            clutter: 0,
            heading_jump_rate: 0.0,
            heading_jump_max: 0.25,
            slip_rate: 0.0,
            slip_max: 0.3,
            kidnap_at: None,
            kidnap_fraction: 1.0 / 3.0,
        }
    }
}

impl SimulateOptions {
    /// Checks that the options describe a world that can be simulated.
    pub fn validate(&self) -> Result<(), SimulateError> {
        let finite = |v: f64, what: &str| -> Result<(), SimulateError> {
            if !v.is_finite() {
                invalid!("{what} must be finite, found {v}");
            }
            Ok(())
        };
        if self.scans == 0 {
            invalid!("expected at least 1 scan, found 0");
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
            (self.heading_jump_rate, "heading jump rate"),
            (self.heading_jump_max, "heading jump max"),
            (self.slip_rate, "slip rate"),
            (self.slip_max, "slip max"),
            (self.kidnap_fraction, "kidnap fraction"),
        ] {
            finite(v, what)?;
        }
        if self.arena_width < 4.0 || self.arena_height < 4.0 {
            invalid!(
                "expected an arena of at least 4 m x 4 m, found {} m x {} m",
                self.arena_width,
                self.arena_height
            );
        }
        if self.landmarks == 0 {
            invalid!("expected at least 1 landmark, found 0");
        }
        if !(self.diameter_min > 0.0
            && self.diameter_min <= self.diameter_max
            && self.diameter_max <= 1.0)
        {
            invalid!(
                "expected 0 < diameter_min <= diameter_max <= 1 m, found {} and {}",
                self.diameter_min,
                self.diameter_max
            );
        }
        if self.beams < 2 {
            invalid!("expected at least 2 beams, found {}", self.beams);
        }
        if !(self.fov > 0.0 && self.fov <= TAU + 1e-9) {
            invalid!("expected a field of view in (0, 2π], found {}", self.fov);
        }
        if !(self.range_min >= 0.0 && self.range_min < self.range_max) {
            invalid!(
                "expected 0 <= range_min < range_max, found {} and {}",
                self.range_min,
                self.range_max
            );
        }
        if self.range_noise < 0.0 || self.drift.wheel_noise < 0.0 || self.drift.bias_sigma < 0.0 {
            invalid!("noise levels must be >= 0");
        }
        if self.drift.bias_tau <= 0.0 {
            invalid!(
                "expected a heading bias correlation time > 0, found {}",
                self.drift.bias_tau
            );
        }
        if !(0.0..=1.0).contains(&self.dropout) {
            invalid!(
                "expected a dropout probability in [0, 1], found {}",
                self.dropout
            );
        }
        if !(self.speed > 0.0 && self.speed <= 2.0) {
            invalid!("expected a speed in (0, 2] m/s, found {}", self.speed);
        }
        if self.wheel_base <= 0.0 {
            invalid!("expected a wheel base > 0, found {}", self.wheel_base);
        }
        if self.people > MAX_PEOPLE {
            invalid!(
                "expected at most {MAX_PEOPLE} people, found {}",
                self.people
            );
        }
        if self.clutter > MAX_CLUTTER {
            invalid!(
                "expected at most {MAX_CLUTTER} clutter cylinders, found {}",
                self.clutter
            );
        }
        for (rate, what) in [
            (self.heading_jump_rate, "heading jump"),
            (self.slip_rate, "slip"),
        ] {
            if !(0.0..=MAX_EVENT_RATE).contains(&rate) {
                invalid!(
                    "expected a {what} rate in [0, {MAX_EVENT_RATE}] per second, found {rate}"
                );
            }
        }
        if !(0.0..=PI).contains(&self.heading_jump_max) {
            invalid!(
                "expected a largest heading jump in [0, π] rad, found {}",
                self.heading_jump_max
            );
        }
        if !(0.0..=5.0).contains(&self.slip_max) {
            invalid!(
                "expected a largest slip in [0, 5] m, found {}",
                self.slip_max
            );
        }
        if let Some(k) = self.kidnap_at {
            if k == 0 || k >= self.scans {
                invalid!(
                    "expected the kidnap at a scan in [1, {}) (scans are counted from 0), found {k}",
                    self.scans
                );
            }
        }
        if !(self.kidnap_fraction > 0.0 && self.kidnap_fraction < 1.0) {
            invalid!(
                "expected a kidnap fraction in (0, 1), found {}",
                self.kidnap_fraction
            );
        }
        let duration = (self.scans as u64).checked_mul(SCAN_PERIOD_NS);
        let last = duration
            .and_then(|d| d.checked_add(self.epoch_ns))
            .and_then(|t| t.checked_add(SCAN_PERIOD_NS));
        if last.and_then(Time::from_nanos).is_none() {
            invalid!("the log would end after 2038-01-19, where ROS 2 stamps (int32 seconds) end: lower epoch_ns or scans");
        }
        Ok(())
    }
}
