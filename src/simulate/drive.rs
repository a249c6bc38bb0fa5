//! How the simulated robot moves: planar poses, exact circular arcs, and pure pursuit along the
//! route with speed and acceleration limits.

use super::world::Route;
use std::f64::consts::PI;

/// A planar pose with unwrapped heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct State {
    pub(super) x: f64,
    pub(super) y: f64,
    pub(super) th: f64,
}

/// `sin(a) / a`.
pub(super) fn sinc(a: f64) -> f64 {
    if a.abs() < 1e-4 {
        1.0 - a * a / 6.0
    } else {
        a.sin() / a
    }
}

/// Moves along a circular arc of length `d` turning by `dth` (a straight line when `dth` = 0).
pub(super) fn arc(s: State, d: f64, dth: f64) -> State {
    let chord = d * sinc(dth / 2.0);
    let dir = s.th + dth / 2.0;
    State {
        x: s.x + chord * dir.cos(),
        y: s.y + chord * dir.sin(),
        th: s.th + dth,
    }
}

pub(super) fn wrap(a: f64) -> f64 {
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
pub(super) struct Driver {
    pub(super) route: Route,
    pub(super) index: usize,
    pub(super) cruise: f64,
}

impl Driver {
    /// Next command (v, ω) for one control period `dt`, from the true state and the current one.
    pub(super) fn command(&mut self, s: State, v: f64, w: f64, dt: f64) -> (f64, f64) {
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

/// `a ∘ b`: the pose `b`, given relative to `a`.
pub(super) fn compose(a: State, b: State) -> State {
    let (sn, cs) = a.th.sin_cos();
    State {
        x: a.x + cs * b.x - sn * b.y,
        y: a.y + sn * b.x + cs * b.y,
        th: a.th + b.th,
    }
}
