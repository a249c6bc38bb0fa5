//! The streaming generator: [`Simulation`] drives the robot one scan period (100 ms) at a time,
//! makes the period's messages as values and hands them out in log-time order, holding back
//! only those a later message may still overtake.

use super::drive::{arc, compose, wrap, Driver, State};
use super::people::Crowd;
use super::random::{
    Rng, STREAM_HEADING_JUMPS, STREAM_LASER, STREAM_LATENCY, STREAM_ODOMETRY, STREAM_ROUTE,
    STREAM_SLIPS,
};
use super::world::{arena_walls, cast_ray, place_clutter, place_landmarks, Circle, Route, Segment};
use super::SimulateError;
use super::{
    Dropout, SimChannel, SimEvent, SimEventKind, SimMessage, SimPose, SimStats, SimValue,
    SimulateOptions, ODOM_PERIOD_NS, ODOM_PER_SCAN, SCAN_OFFSET_NS, SCAN_PERIOD_NS,
};
use crate::family::encode::ScanValues;
use crate::landmarks::{Landmark, LandmarkMap};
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
    clutter: Vec<Landmark>,
    walls: Vec<Segment>,
    /// The static cylinders: the landmarks, then the clutter.
    circles: Vec<Circle>,
    /// The walking people, when there are any.
    pub(super) crowd: Option<Crowd>,
    pub(super) driver: Driver,
    /// Beam directions in the laser frame.
    beam_dirs: Vec<[f64; 2]>,
    angle_min: f32,
    angle_max: f32,
    angle_increment: f32,
    rng_odom: Rng,
    rng_laser: Rng,
    rng_latency: Rng,
    rng_jumps: Rng,
    rng_slips: Rng,
    /// Times of the next heading jump and slip, seconds after `t0` (+inf: none).
    next_jump: f64,
    next_slip: f64,
    events: Vec<SimEvent>,
    /// Next scan period to generate.
    period: u64,
    start: State,
    pub(super) truth: State,
    v: f64,
    w: f64,
    odom: State,
    /// Measured velocities over the last control period.
    odom_v: f64,
    odom_w: f64,
    bias: f64,
    sequence: [u32; 5],
    order: u64,
    pending: BinaryHeap<Reverse<Pending>>,
    ready: VecDeque<SimMessage>,
    stats: SimStats,
}

impl Simulation {
    /// Validates the options, places the landmarks and puts the robot at its start.
    pub fn new(options: &SimulateOptions) -> Result<Simulation, SimulateError> {
        options.validate()?;
        let route = Route::new(options.arena_width, options.arena_height);
        let landmarks = place_landmarks(options, &route)?;
        let clutter = place_clutter(options, &route, &landmarks.landmarks)?;
        let circles: Vec<Circle> = landmarks
            .landmarks
            .iter()
            .chain(&clutter)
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

        let crowd = if options.people > 0 {
            Some(Crowd::new(options, &circles, [start.x, start.y])?)
        } else {
            None
        };
        let mut rng_jumps = Rng::new(options.seed, STREAM_HEADING_JUMPS);
        let mut rng_slips = Rng::new(options.seed, STREAM_SLIPS);
        let next_jump = rng_jumps.exponential(options.heading_jump_rate);
        let next_slip = rng_slips.exponential(options.slip_rate);
        let stats = SimStats {
            people: options.people,
            clutter: clutter.len(),
            ..SimStats::default()
        };

        Ok(Simulation {
            opts: options.clone(),
            landmarks,
            clutter,
            walls: arena_walls(options.arena_width, options.arena_height),
            circles,
            crowd,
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
            rng_jumps,
            rng_slips,
            next_jump,
            next_slip,
            events: Vec::new(),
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
            sequence: [0; 5],
            order: 0,
            pending: BinaryHeap::new(),
            ready: VecDeque::new(),
            stats,
        })
    }

    /// The landmark map of this world (also attached to the log).
    pub fn landmarks(&self) -> &LandmarkMap {
        &self.landmarks
    }

    /// The static cylinders that are not in the map.
    pub fn clutter(&self) -> &[Landmark] {
        &self.clutter
    }

    /// What the hard cases did so far: heading jumps, slips and the kidnap, in time order.
    pub fn events(&self) -> &[SimEvent] {
        &self.events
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

    pub(super) fn generate_period(&mut self) {
        let k = self.period;
        let t0 = self.opts.epoch_ns;
        let dt = ODOM_PERIOD_NS as f64 * 1e-9;
        if k == 0 {
            let start = SimValue::InitialPose(sim_pose(self.start));
            self.push(SimChannel::InitialPose, t0, t0, start);
            // where the laser sits, as a robot's log says it (the scans are in `laser`)
            let mount = SimValue::LaserMount(SimPose {
                x: 0.0,
                y: 0.0,
                yaw: 0.0,
            });
            self.push(SimChannel::TfStatic, t0, t0, mount);
        }
        if self.opts.kidnap_at == Some(k as usize) {
            self.kidnap(t0 + k * SCAN_PERIOD_NS);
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
            let (d, dth) = (v * dt, w * dt);
            let end = arc(self.truth, d, dth);
            if let Some(crowd) = &mut self.crowd {
                crowd.step(dt, [end.x, end.y], &self.circles);
            }

            if i == 0 {
                let ts = t + SCAN_OFFSET_NS;
                let tau = SCAN_OFFSET_NS as f64 * 1e-9;
                let at_scan = arc(self.truth, v * tau, w * tau);
                let frac = SCAN_OFFSET_NS as f64 / ODOM_PERIOD_NS as f64;
                let scene = self.crowd.as_mut().map(|crowd| {
                    crowd.seen = crowd.circles_at(frac).collect();
                    let people = crowd.seen.iter().copied();
                    self.circles
                        .iter()
                        .copied()
                        .chain(people)
                        .collect::<Vec<_>>()
                });
                let scan = self.scan(at_scan, scene.as_deref());
                let latency = self.rng_latency.int(2_000_000, 8_000_000);
                self.push(SimChannel::Scan, ts, ts + latency, SimValue::Scan(scan));
                let truth = SimValue::Truth(sim_pose(at_scan));
                let latency = self.rng_latency.int(500_000, 1_500_000);
                self.push(SimChannel::GroundTruth, ts, ts + latency, truth);
                self.stats.scans += 1;
                self.stats.ground_truth += 1;
            }

            // true motion over the period, and what the wheels make of it
            self.truth = end;
            self.stats.distance_m += d.abs();
            self.measure(d, dth, dt, j);
        }
        self.stats.duration_s = ((k + 1) * ODOM_PER_SCAN - 1) as f64 * dt;
        self.period += 1;
    }

    /// Carries the true robot `kidnap_fraction` of the route's length ahead along its route
    /// (onto the route, heading along it, the speed kept), at time `t`; the odometry is not told.
    fn kidnap(&mut self, t: u64) {
        let route = &self.driver.route;
        let to = route.ahead(
            self.driver.index,
            self.opts.kidnap_fraction * route.length(),
        );
        let from = self.truth;
        let p = route.at(to);
        self.truth = State {
            x: p[0],
            y: p[1],
            th: from.th + wrap(route.heading(to) - from.th),
        };
        self.driver.index = to;
        self.stats.kidnap_ns = Some(t);
        self.events.push(SimEvent {
            stamp: t,
            kind: SimEventKind::Kidnap {
                from: sim_pose(from),
                to: sim_pose(self.truth),
            },
        });
    }

    /// Integrates one control period (number `j`) of wheel odometry with the drift model, and
    /// the heading jumps and slips that fall into it.
    fn measure(&mut self, d: f64, dth: f64, dt: f64, j: u64) {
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
        // the events of [j dt, (j + 1) dt), shown first by the odometry at the period's end
        let end_s = (j + 1) as f64 * dt;
        let end_ns = self.opts.epoch_ns + (j + 1) * ODOM_PERIOD_NS;
        let mut travel = d_m;
        while self.next_slip < end_s {
            let max = self.opts.slip_max;
            let slip = self.rng_slips.range(-max, max);
            travel += slip;
            self.next_slip += self.rng_slips.exponential(self.opts.slip_rate);
            self.stats.slips += 1;
            self.events.push(SimEvent {
                stamp: end_ns,
                kind: SimEventKind::Slip(slip),
            });
        }
        self.odom = arc(self.odom, travel, dth_m);
        while self.next_jump < end_s {
            let max = self.opts.heading_jump_max;
            let jump = self.rng_jumps.range(-max, max);
            self.odom.th += jump;
            self.next_jump += self.rng_jumps.exponential(self.opts.heading_jump_rate);
            self.stats.heading_jumps += 1;
            self.events.push(SimEvent {
                stamp: end_ns,
                kind: SimEventKind::HeadingJump(jump),
            });
        }
        // the twist is the wheels' measure: it does not show the jumps and slips
        (self.odom_v, self.odom_w) = (d_m / dt, dth_m / dt);
        if drift.bias_sigma > 0.0 {
            let decay = (-dt / drift.bias_tau).exp();
            self.bias = self.bias * decay
                + drift.bias_sigma * (1.0 - decay * decay).sqrt() * self.rng_odom.normal();
        }
    }

    /// One scan from the base pose `s` (the laser sits at the base), against the static
    /// cylinders or, when given, `scene`.
    fn scan(&mut self, s: State, scene: Option<&[Circle]>) -> ScanValues {
        let circles = scene.unwrap_or(&self.circles);
        let (sn, cs) = s.th.sin_cos();
        let p = [s.x, s.y];
        let o = &self.opts;
        let mut ranges = Vec::with_capacity(self.beam_dirs.len());
        for d in &self.beam_dirs {
            let u = [cs * d[0] - sn * d[1], sn * d[0] + cs * d[1]];
            let mut r = cast_ray(p, u, &self.walls, circles);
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
