//! The streaming generator: [`Simulation`] drives the robot one scan period (100 ms) at a time,
//! makes the period's messages as values and hands them out in log-time order, holding back
//! only those a later message may still overtake.

use super::drive::{arc, compose, wrap, Driver, State};
use super::random::{Rng, STREAM_LASER, STREAM_LATENCY, STREAM_ODOMETRY, STREAM_ROUTE};
use super::world::{arena_walls, cast_ray, place_landmarks, Circle, Route, Segment};
use super::{
    Dropout, SimChannel, SimMessage, SimPose, SimStats, SimValue, SimulateOptions, ODOM_PERIOD_NS,
    ODOM_PER_SCAN, SCAN_OFFSET_NS, SCAN_PERIOD_NS,
};
use crate::family::encode::ScanValues;
use crate::landmarks::LandmarkMap;
use anyhow::Result;
use std::cmp::{Ordering, Reverse};
use std::collections::{BinaryHeap, VecDeque};
use std::f64::consts::TAU;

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

    fn push(&mut self, channel: SimChannel, stamp: u64, log_time: u64, value: SimValue) {
        let seq = &mut self.sequence[channel.index()];
        *seq += 1;
        let message = SimMessage {
            channel,
            topic: channel.topic(),
            sequence: *seq,
            stamp,
            log_time,
            publish_time: log_time,
            value,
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
            let start = SimValue::InitialPose(sim_pose(self.start));
            self.push(SimChannel::InitialPose, t0, t0, start);
        }
        for i in 0..ODOM_PER_SCAN {
            let j = k * ODOM_PER_SCAN + i;
            let t = t0 + j * ODOM_PERIOD_NS;
            // odometry at the start of control period j
            let odometry = SimValue::Odometry {
                pose: sim_pose(self.odom),
                velocity: (self.odom_v, self.odom_w),
            };
            let latency = self.rng_latency.int(1_000_000, 3_000_000);
            self.push(SimChannel::Odom, t, t + latency, odometry);
            self.stats.odometry += 1;

            let (v, w) = self.driver.command(self.truth, self.v, self.w, dt);
            (self.v, self.w) = (v, w);

            if i == 0 {
                let ts = t + SCAN_OFFSET_NS;
                let tau = SCAN_OFFSET_NS as f64 * 1e-9;
                let at_scan = arc(self.truth, v * tau, w * tau);
                let scan = self.scan(at_scan);
                let latency = self.rng_latency.int(2_000_000, 8_000_000);
                self.push(SimChannel::Scan, ts, ts + latency, SimValue::Scan(scan));
                let truth = SimValue::Truth(sim_pose(at_scan));
                let latency = self.rng_latency.int(500_000, 1_500_000);
                self.push(SimChannel::GroundTruth, ts, ts + latency, truth);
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
    fn scan(&mut self, s: State) -> ScanValues {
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
        ScanValues {
            angle_min: self.angle_min,
            angle_max: self.angle_max,
            angle_increment: self.angle_increment,
            time_increment: 0.0,
            scan_time: (SCAN_PERIOD_NS as f64 * 1e-9) as f32,
            range_min: o.range_min as f32,
            range_max: o.range_max as f32,
            ranges,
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

fn sim_pose(s: State) -> SimPose {
    SimPose {
        x: s.x,
        y: s.y,
        yaw: s.th,
    }
}
