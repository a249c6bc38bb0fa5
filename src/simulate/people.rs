//! People walking through the arena: cylinders that are not in the map, walking from one random
//! waypoint to the next, pausing now and then, and stepping aside for the robot.

use super::random::{Rng, STREAM_PEOPLE};
use super::world::Circle;
use super::SimulateError;
use super::SimulateOptions;

/// A person's radius (torso and legs at the laser's height): 0.35–0.45 m across.
const RADIUS: (f64, f64) = (0.175, 0.225);
/// Walking speed of one leg between two waypoints, m/s.
const SPEED: (f64, f64) = (0.5, 1.2);
/// Chance of a pause at a waypoint, and its length, seconds.
const PAUSE_CHANCE: f64 = 0.5;
const PAUSE: (f64, f64) = (0.5, 3.0);
/// A person's surface to a wall (waypoints and start).
const WALL_GAP: f64 = 0.2;
/// A person's surface to a cylinder or another person before they turn away.
const GAP: f64 = 0.1;
/// The person's surface never comes closer than this to the robot's centre.
pub(super) const ROBOT_CLEARANCE: f64 = 0.5;
/// Walking towards the robot stops this much farther out (the person waits).
const ROBOT_COMFORT: f64 = 0.3;
/// At the start, this much farther out still.
const START_CLEARANCE: f64 = 1.0;

/// One walking person.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Person {
    pub(super) c: [f64; 2],
    pub(super) r: f64,
    /// Where the person was at the start of the last control period.
    pub(super) prev: [f64; 2],
    target: [f64; 2],
    speed: f64,
    /// Seconds of pause left.
    pause: f64,
}

/// The people of a simulation and their stream.
pub(super) struct Crowd {
    pub(super) people: Vec<Person>,
    /// The people as the last scan saw them.
    pub(super) seen: Vec<Circle>,
    rng: Rng,
    w: f64,
    h: f64,
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl Crowd {
    /// `options.people` people at random places clear of the walls, the cylinders, each other
    /// and the robot's start `robot`.
    pub(super) fn new(
        options: &SimulateOptions,
        obstacles: &[Circle],
        robot: [f64; 2],
    ) -> Result<Crowd, SimulateError> {
        let mut crowd = Crowd {
            people: Vec::with_capacity(options.people),
            seen: Vec::new(),
            rng: Rng::new(options.seed, STREAM_PEOPLE),
            w: options.arena_width,
            h: options.arena_height,
        };
        let mut attempts = 0;
        while crowd.people.len() < options.people {
            attempts += 1;
            if attempts > 10_000 {
                return Err(SimulateError::Crowded {
                    what: "people",
                    wanted: options.people,
                    placed: crowd.people.len(),
                    width: crowd.w,
                    height: crowd.h,
                });
            }
            let r = crowd.rng.range(RADIUS.0, RADIUS.1);
            let c = crowd.waypoint(r);
            let clear = obstacles.iter().all(|o| dist(c, o.c) >= r + o.r + GAP)
                && crowd.people.iter().all(|p| dist(c, p.c) >= r + p.r + GAP)
                && dist(c, robot) >= r + ROBOT_CLEARANCE + START_CLEARANCE;
            if !clear {
                continue;
            }
            let target = crowd.waypoint(r);
            let speed = crowd.rng.range(SPEED.0, SPEED.1);
            crowd.people.push(Person {
                c,
                r,
                prev: c,
                target,
                speed,
                pause: 0.0,
            });
        }
        Ok(crowd)
    }

    /// A random point `WALL_GAP` clear of the walls for a person of radius `r`.
    fn waypoint(&mut self, r: f64) -> [f64; 2] {
        let m = r + WALL_GAP;
        let x = self.rng.range(m, self.w - m);
        let y = self.rng.range(m, self.h - m);
        [x, y]
    }

    fn new_leg(&mut self, i: usize) {
        let r = self.people[i].r;
        self.people[i].target = self.waypoint(r);
        self.people[i].speed = self.rng.range(SPEED.0, SPEED.1);
    }

    /// One control period of `dt` seconds; `robot` is the robot's true position at its end.
    /// A person walks straight to the waypoint; one about to walk into a cylinder or another
    /// person turns to a new waypoint; one about to come within the comfort distance of the
    /// robot waits. A person the robot itself comes too close to is pushed aside, to
    /// `ROBOT_CLEARANCE` from the robot (sliding along a wall if need be).
    pub(super) fn step(&mut self, dt: f64, robot: [f64; 2], obstacles: &[Circle]) {
        for i in 0..self.people.len() {
            let p = self.people[i].clone();
            self.people[i].prev = p.c;
            if p.pause > 0.0 {
                self.people[i].pause -= dt;
                if self.people[i].pause <= 0.0 {
                    self.people[i].pause = 0.0;
                    self.new_leg(i);
                }
            } else {
                let to = [p.target[0] - p.c[0], p.target[1] - p.c[1]];
                let left = to[0].hypot(to[1]);
                let walk = (p.speed * dt).min(left);
                let next = if left > 0.0 {
                    [p.c[0] + to[0] / left * walk, p.c[1] + to[1] / left * walk]
                } else {
                    p.c
                };
                // blocked: closer than allowed and getting closer
                let blocks =
                    |o: [f64; 2], min: f64| dist(next, o) < min && dist(next, o) < dist(p.c, o);
                let others = self
                    .people
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != i)
                    .any(|(_, q)| blocks(q.c, p.r + q.r + GAP));
                if others || obstacles.iter().any(|o| blocks(o.c, p.r + o.r + GAP)) {
                    self.new_leg(i);
                } else if blocks(robot, p.r + ROBOT_CLEARANCE + ROBOT_COMFORT) {
                    // wait for the robot to pass
                } else {
                    self.people[i].c = next;
                    if walk >= left {
                        if self.rng.uniform() < PAUSE_CHANCE {
                            self.people[i].pause = self.rng.range(PAUSE.0, PAUSE.1);
                        } else {
                            self.new_leg(i);
                        }
                    }
                }
            }
            let c = self.people[i].c;
            self.people[i].c = self.clear_of(c, self.people[i].r, robot);
        }
    }

    /// `c`, or the nearest place to it `ROBOT_CLEARANCE` from `robot` if it is closer, inside
    /// the arena.
    fn clear_of(&self, c: [f64; 2], r: f64, robot: [f64; 2]) -> [f64; 2] {
        let min = r + ROBOT_CLEARANCE;
        let d = dist(c, robot);
        if d >= min {
            return c;
        }
        let u = if d > 0.0 {
            [(c[0] - robot[0]) / d, (c[1] - robot[1]) / d]
        } else {
            [1.0, 0.0]
        };
        let lo = r + 0.05;
        let mut q = [robot[0] + u[0] * min, robot[1] + u[1] * min];
        let (hi_x, hi_y) = (self.w - lo, self.h - lo);
        // along a wall: keep the clamped coordinate, move along the wall to the clearance
        let slide = |fixed: f64, fixed_robot: f64, free: f64, free_robot: f64| {
            let along = (min * min - (fixed - fixed_robot).powi(2)).max(0.0).sqrt();
            let side = if free >= free_robot { 1.0 } else { -1.0 };
            free_robot + side * along
        };
        if q[0] < lo || q[0] > hi_x {
            q[0] = q[0].clamp(lo, hi_x);
            q[1] = slide(q[0], robot[0], q[1], robot[1]);
        }
        if q[1] < lo || q[1] > hi_y {
            q[1] = q[1].clamp(lo, hi_y);
            q[0] = slide(q[1], robot[1], q[0], robot[0]);
        }
        q
    }

    /// The people as circles at `frac` of the last control period (0 its start, 1 its end).
    pub(super) fn circles_at(&self, frac: f64) -> impl Iterator<Item = Circle> + '_ {
        self.people.iter().map(move |p| Circle {
            c: [
                p.prev[0] + (p.c[0] - p.prev[0]) * frac,
                p.prev[1] + (p.c[1] - p.prev[1]) * frac,
            ],
            r: p.r,
        })
    }
}
