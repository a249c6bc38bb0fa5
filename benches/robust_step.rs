//! The robust method's fold on its own: [`RobustTracker::step`] and the fixed-lag smoother over
//! a simulated drive, no I/O, one thread. What the throughput benchmark cannot show on a shared
//! host: the per-scan cost of the tracking itself, to a few nanoseconds.
//!
//! ```sh
//! cargo bench --bench robust_step                    # 100,000 scans, best of 15 passes
//! cargo bench --bench robust_step -- --scans 20000 --passes 5
//! ```
//!
//! The drive (seeded, the same every run): a circle of 3 m radius in an arena of 12 landmarks
//! (10 × 10 m), 3 cm a scan, the odometry 1 % long with heading noise, each landmark within
//! 6 m and 115° of the heading detected with 1 cm of noise, the cylinder offset learnt. The
//! scans are made once; each pass runs a new tracker over all of them. Prints nanoseconds per
//! scan: the step alone, and the step with the smoother.

use posefix::core::geometry::{pose, Point, Pose2};
use posefix::core::robust::{OffsetEstimate, RobustMap, RobustParams, RobustScan, RobustTracker};
use posefix::core::smooth::FixedLag;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Deterministic noise: uniform in [0, 1), and roughly normal (the sum of four uniforms).
struct Noise(ChaCha8Rng);

impl Noise {
    fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn normal(&mut self, sigma: f64) -> f64 {
        let sum = self.uniform() + self.uniform() + self.uniform() + self.uniform();
        (sum - 2.0) * sigma * 3.0f64.sqrt()
    }
}

const CIRCLE: f64 = 3.0;
const STEP: f64 = 0.03 / CIRCLE;

fn truth_at(k: usize) -> Pose2 {
    let a = k as f64 * STEP;
    pose(
        CIRCLE * a.cos(),
        CIRCLE * a.sin(),
        a + std::f64::consts::FRAC_PI_2,
    )
}

fn landmarks(rng: &mut Noise) -> Vec<Point> {
    let mut out: Vec<Point> = Vec::new();
    while out.len() < 12 {
        let p = Point::new(rng.uniform() * 10.0 - 5.0, rng.uniform() * 10.0 - 5.0);
        let clear =
            (p.coords.norm() - CIRCLE).abs() > 0.6 && out.iter().all(|q| (p - q).norm() > 1.0);
        if clear {
            out.push(p);
        }
    }
    out
}

/// The scans of the drive: the odometry pose and the detections in the laser frame.
fn drive(scans: usize) -> (Vec<Point>, Vec<(Pose2, Vec<Point>)>) {
    let mut rng = Noise(ChaCha8Rng::seed_from_u64(7));
    let map = landmarks(&mut rng);
    let mut odom = truth_at(0);
    let mut out = Vec::with_capacity(scans);
    for k in 0..scans {
        let truth = truth_at(k);
        if k > 0 {
            let step = truth_at(k - 1).inverse() * truth_at(k);
            let (x, y) = (step.translation.x * 1.01, step.translation.y * 1.01);
            odom *= pose(x, y, step.rotation.angle() + rng.normal(0.002));
        }
        let detections = map
            .iter()
            .filter_map(|l| {
                let c = truth.inverse() * l;
                let range = c.coords.norm();
                (range < 6.0 && c.y.atan2(c.x).abs() < 2.0).then(|| {
                    let dir = c.coords / range;
                    let along = range + rng.normal(0.01);
                    let across = rng.normal(0.01);
                    Point::new(
                        dir.x * along - dir.y * across,
                        dir.y * along + dir.x * across,
                    )
                })
            })
            .collect();
        out.push((odom, detections));
    }
    (map, out)
}

/// One pass over the scans; nanoseconds per scan. Returns a checksum so the work is kept.
fn pass(map: &[Point], scans: &[(Pose2, Vec<Point>)], smooth: bool) -> (f64, f64) {
    let robust_map = RobustMap::new(map, &vec![0.0; map.len()]);
    // learnt from the residuals, as `--cylinder-offset auto` does (the detections are the
    // centres, so it stays at the detector's)
    let offset = OffsetEstimate::new(vec![0.1; robust_map.class_diameter.len()], 0.1, true);
    let mut tracker = RobustTracker::new(truth_at(0), offset, RobustParams::default());
    let mut smoother = FixedLag::new(10);
    let mut sum = 0.0;
    let started = Instant::now();
    for (odom, cyl) in scans {
        let scan = RobustScan {
            odom_from_child: *odom,
            child_from_laser: Pose2::identity(),
            cyl_laser: cyl,
        };
        let (step, filter) = tracker.step(&scan, &robust_map);
        sum += step.belief.mean.translation.x;
        if smooth {
            smoother.push(Some(filter), step, |b, s| {
                sum += b.map_or(s.residual_rms, |b| b.mean.translation.y);
            });
        }
    }
    let ns = started.elapsed().as_secs_f64() * 1e9 / scans.len() as f64;
    (ns, sum)
}

fn main() {
    let mut scans = 100_000;
    let mut passes = 15;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().and_then(|v| v.parse().ok()).expect("a number");
        match a.as_str() {
            "--scans" => scans = value(),
            "--passes" => passes = value(),
            _ => {} // cargo bench passes --bench
        }
    }
    let (map, drive) = drive(scans);
    let detections: usize = drive.iter().map(|(_, d)| d.len()).sum();
    println!(
        "{scans} scans, {:.1} detections a scan, best of {passes} passes",
        detections as f64 / scans as f64
    );
    for (label, smooth) in [("step", false), ("step + smoother", true)] {
        let mut best = f64::INFINITY;
        let mut check = 0.0;
        for _ in 0..passes {
            let (ns, sum) = pass(&map, &drive, smooth);
            best = best.min(ns);
            check = sum;
        }
        println!("| {label} | {best:.0} ns a scan | (checksum {check:.6}) |");
    }
}
