//! The simulated world: the arena's walls, the figure-eight route, the cylinders placed beside
//! it, and ray casting against walls and cylinders.

use super::random::{Rng, STREAM_CLUTTER, STREAM_LANDMARKS};
use super::SimulateError;
use super::{SimulateOptions, FRAME_MAP};
use crate::landmarks::{Landmark, LandmarkMap};
use std::f64::consts::TAU;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Segment {
    pub(super) a: [f64; 2],
    pub(super) b: [f64; 2],
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Circle {
    pub(super) c: [f64; 2],
    pub(super) r: f64,
}

pub(super) fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Distance along the unit direction `u` from `p` to the segment, if the ray hits it.
pub(super) fn ray_segment(p: [f64; 2], u: [f64; 2], s: &Segment) -> Option<f64> {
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
pub(super) fn ray_circle(p: [f64; 2], u: [f64; 2], c: &Circle) -> Option<f64> {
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
pub(super) fn cast_ray(p: [f64; 2], u: [f64; 2], walls: &[Segment], circles: &[Circle]) -> f64 {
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

pub(super) fn arena_walls(w: f64, h: f64) -> Vec<Segment> {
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
pub(super) struct Route {
    pub(super) points: Vec<[f64; 2]>,
}

impl Route {
    pub(super) fn new(w: f64, h: f64) -> Route {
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

    pub(super) fn len(&self) -> usize {
        self.points.len()
    }

    pub(super) fn at(&self, i: usize) -> [f64; 2] {
        self.points[i % self.points.len()]
    }

    /// Length of the closed route, metres.
    pub(super) fn length(&self) -> f64 {
        (0..self.len())
            .map(|i| {
                let (p, q) = (self.at(i), self.at(i + 1));
                (q[0] - p[0]).hypot(q[1] - p[1])
            })
            .sum()
    }

    /// The index of the point `distance` metres ahead of point `from` along the route.
    pub(super) fn ahead(&self, from: usize, distance: f64) -> usize {
        let mut i = from % self.len();
        let mut travelled = 0.0;
        while travelled < distance {
            let (p, q) = (self.at(i), self.at(i + 1));
            travelled += (q[0] - p[0]).hypot(q[1] - p[1]);
            i = (i + 1) % self.len();
        }
        i
    }

    /// Heading of the route at point `i` (towards the next point).
    pub(super) fn heading(&self, i: usize) -> f64 {
        let (p, q) = (self.at(i), self.at(i + 1));
        (q[1] - p[1]).atan2(q[0] - p[0])
    }

    /// Whether some route point lies closer than `min` to `p`.
    pub(super) fn within(&self, p: [f64; 2], min: f64) -> bool {
        let min_sq = min * min;
        self.points
            .iter()
            .any(|q| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) < min_sq)
    }
}

pub(super) fn place_landmarks(
    options: &SimulateOptions,
    route: &Route,
) -> Result<LandmarkMap, SimulateError> {
    let mut rng = Rng::new(options.seed, STREAM_LANDMARKS);
    let (lo, hi) = (options.diameter_min, options.diameter_max);
    let placed = place_cylinders(options, route, &mut rng, options.landmarks, &[], |rng| {
        rng.range(lo, hi)
    });
    if placed.len() < options.landmarks {
        return Err(SimulateError::Crowded {
            what: "landmarks",
            wanted: options.landmarks,
            placed: placed.len(),
            width: options.arena_width,
            height: options.arena_height,
        });
    }
    Ok(LandmarkMap {
        frame_id: FRAME_MAP.to_string(),
        landmarks: placed,
    })
}

/// Diameters of the clutter: thin poles or thick columns, never a landmark's.
pub(super) const CLUTTER_THIN: (f64, f64) = (0.06, 0.12);
pub(super) const CLUTTER_THICK: (f64, f64) = (0.30, 0.50);

/// The static cylinders that are not in the map (`options.clutter`, from their own stream):
/// by a fair coin thin (0.06–0.12 m) or thick (0.30–0.50 m), placed by the landmarks' rules
/// and clear of the landmarks.
pub(super) fn place_clutter(
    options: &SimulateOptions,
    route: &Route,
    landmarks: &[Landmark],
) -> Result<Vec<Landmark>, SimulateError> {
    if options.clutter == 0 {
        return Ok(Vec::new());
    }
    let mut rng = Rng::new(options.seed, STREAM_CLUTTER);
    let placed = place_cylinders(
        options,
        route,
        &mut rng,
        options.clutter,
        landmarks,
        |rng| {
            let (lo, hi) = if rng.uniform() < 0.5 {
                CLUTTER_THIN
            } else {
                CLUTTER_THICK
            };
            rng.range(lo, hi)
        },
    );
    if placed.len() < options.clutter {
        return Err(SimulateError::Crowded {
            what: "clutter cylinders",
            wanted: options.clutter,
            placed: placed.len(),
            width: options.arena_width,
            height: options.arena_height,
        });
    }
    Ok(placed)
}

/// Up to `count` cylinders by rejection sampling (diameter, then x, then y from `rng` at each
/// attempt), each clear of the walls, the route, `existing` and one another; rounded to the
/// millimetre, numbered from 0.
fn place_cylinders(
    options: &SimulateOptions,
    route: &Route,
    rng: &mut Rng,
    count: usize,
    existing: &[Landmark],
    mut diameter: impl FnMut(&mut Rng) -> f64,
) -> Vec<Landmark> {
    let (w, h) = (options.arena_width, options.arena_height);
    let mm = |v: f64| (v * 1000.0).round() / 1000.0;
    let mut placed: Vec<Landmark> = Vec::with_capacity(count);
    let attempts = (2000 * count).min(100_000);
    for _ in 0..attempts {
        if placed.len() == count {
            break;
        }
        let d = mm(diameter(rng));
        let r = d / 2.0;
        let x = mm(rng.range(0.0, w));
        let y = mm(rng.range(0.0, h));
        let wall = x.min(y).min(w - x).min(h - y);
        if wall < r + WALL_CLEARANCE {
            continue;
        }
        if existing
            .iter()
            .chain(&placed)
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
    placed
}
