//! Independent reference implementation of the SLAM lecture (Claus Brenner), units A and B,
//! scripts `slam_04_c` (estimate transform, not fed back) and `slam_04_d` (track: correction
//! fed back into the next motion step).
//!
//! Works in the lecture's own units (millimetres, integer ranges, milliseconds) on the raw text
//! files in `../shared/lego`. Deliberately uses nothing but `std`: it must not share code with
//! the `posefix` library it is compared against.

use std::f64::consts::PI;
use std::fs;
use std::path::Path;

// ---------------------------------------------------------------- constants (lecture units)

pub const TICKS_TO_MM: f64 = 0.349;
pub const ROBOT_WIDTH: f64 = 150.0;
pub const SCANNER_DISPLACEMENT: f64 = 30.0;
pub const START_POSE: (f64, f64, f64) = (1850.0, 1897.0, 3.717551306747922);
pub const MOUNTING_ANGLE: f64 = -0.06981317007977318;
pub const ANGLE_PER_BEAM: f64 = 0.006135923151543;
pub const CENTER_BEAM: f64 = 330.0;
pub const MIN_VALID_DISTANCE: i32 = 20;
pub const DEPTH_JUMP: f64 = 100.0;
pub const CYLINDER_OFFSET: f64 = 90.0;
pub const MAX_CYLINDER_DISTANCE: f64 = 400.0;

pub type Pose = (f64, f64, f64);
/// (scale la, cos c, sin s, tx, ty)
pub type Trafo = (f64, f64, f64, f64, f64);

// ---------------------------------------------------------------- data

/// The raw logs, record i of motors / scans / reference belonging together.
#[derive(Debug, Clone, Default)]
pub struct LegoLog {
    /// (t_ms, left absolute ticks, right absolute ticks)
    pub motors: Vec<(i64, i64, i64)>,
    /// (t_ms, ranges in mm)
    pub scans: Vec<(i64, Vec<i32>)>,
    /// (t_ms, x_mm, y_mm)
    pub reference: Vec<(i64, f64, f64)>,
    /// landmark centres (x_mm, y_mm)
    pub landmarks: Vec<(f64, f64)>,
}

impl LegoLog {
    /// Tick increments per record: (0, 0) for the first, else the difference to the previous.
    pub fn ticks(&self) -> Vec<(i64, i64)> {
        (0..self.motors.len())
            .map(|i| {
                if i == 0 {
                    (0, 0)
                } else {
                    (
                        self.motors[i].1 - self.motors[i - 1].1,
                        self.motors[i].2 - self.motors[i - 1].2,
                    )
                }
            })
            .collect()
    }
}

/// Per-scan result of [`run`].
#[derive(Debug, Clone)]
pub struct LectureScan {
    /// Track: the pose after the step and the correction (if any) -- the one fed into the next
    /// step. Estimate: `correct(odometry_pose, transform)`, or `odometry_pose` if no transform.
    pub pose: Pose,
    /// Pure dead reckoning from the start pose (never corrected), in both modes.
    pub odometry_pose: Pose,
    /// The pose used for pairing: the motion-model prediction before correction. In Track mode
    /// it starts from the previous corrected pose; in Estimate mode it equals `odometry_pose`.
    pub predicted_pose: Pose,
    pub detections: usize,
    pub pairs: usize,
    pub transform: Option<Trafo>,
    pub scan_ms: i64,
    pub reference_mm: (f64, f64),
    /// Debugging: the detected cylinders (mean beam index, mean depth without offset).
    pub cylinders_index_depth: Vec<(f64, f64)>,
    /// Debugging: the detected cylinders in world coordinates at `predicted_pose`.
    pub world_cylinders: Vec<(f64, f64)>,
    /// Debugging: (index into `world_cylinders`, index into the landmark list).
    pub pair_indices: Vec<(usize, usize)>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// slam_04_d: correction fed back.
    Track,
    /// slam_04_c: odometry alone, transform estimated per scan but not fed back.
    Estimate,
}

// ---------------------------------------------------------------- file reading

fn read_lines(path: &Path) -> Vec<Vec<String>> {
    let text =
        fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    text.lines()
        .map(|l| l.split_whitespace().map(str::to_owned).collect::<Vec<_>>())
        .filter(|f| !f.is_empty())
        .collect()
}

fn num<T: std::str::FromStr>(s: &str, what: &str) -> T
where
    T::Err: std::fmt::Debug,
{
    s.parse::<T>()
        .unwrap_or_else(|e| panic!("bad {what} field {s:?}: {e:?}"))
}

pub fn load(dir: &Path) -> LegoLog {
    let mut log = LegoLog::default();
    for f in read_lines(&dir.join("robot4_motors.txt")) {
        assert_eq!(f[0], "M");
        log.motors
            .push((num(&f[1], "t"), num(&f[2], "left"), num(&f[6], "right")));
    }
    for f in read_lines(&dir.join("robot4_scan.txt")) {
        assert_eq!(f[0], "S");
        let n: usize = num(&f[2], "count");
        let ranges: Vec<i32> = f[3..].iter().map(|s| num(s, "range")).collect();
        assert_eq!(ranges.len(), n, "scan range count");
        log.scans.push((num(&f[1], "t"), ranges));
    }
    for f in read_lines(&dir.join("robot4_reference.txt")) {
        assert_eq!(f[0], "P");
        log.reference
            .push((num(&f[1], "t"), num(&f[2], "x"), num(&f[3], "y")));
    }
    for f in read_lines(&dir.join("robot_arena_landmarks.txt")) {
        assert_eq!(f[0], "L");
        if f[1] == "C" {
            log.landmarks.push((num(&f[2], "x"), num(&f[3], "y")));
        }
    }
    log
}

// ---------------------------------------------------------------- motion model

/// The lecture's `filter_step`: pose is the scanner's; ticks are (left, right) increments.
pub fn filter_step(pose: Pose, ticks: (i64, i64)) -> Pose {
    let (mut x, mut y, mut theta) = pose;
    if ticks.0 == ticks.1 {
        let d = ticks.0 as f64 * TICKS_TO_MM;
        x += d * theta.cos();
        y += d * theta.sin();
        (x, y, theta)
    } else {
        x -= SCANNER_DISPLACEMENT * theta.cos();
        y -= SCANNER_DISPLACEMENT * theta.sin();
        let l = ticks.0 as f64 * TICKS_TO_MM;
        let r = ticks.1 as f64 * TICKS_TO_MM;
        let alpha = (r - l) / ROBOT_WIDTH;
        let big_r = l / alpha;
        let rw = big_r + ROBOT_WIDTH / 2.0;
        let cx = x - rw * theta.sin();
        let cy = y + rw * theta.cos();
        theta = (theta + alpha).rem_euclid(2.0 * PI);
        x = cx + rw * theta.sin();
        y = cy - rw * theta.cos();
        x += SCANNER_DISPLACEMENT * theta.cos();
        y += SCANNER_DISPLACEMENT * theta.sin();
        (x, y, theta)
    }
}

/// Dead reckoning over all records from the start pose.
pub fn odometry(log: &LegoLog) -> Vec<Pose> {
    let mut pose = START_POSE;
    log.ticks()
        .into_iter()
        .map(|t| {
            pose = filter_step(pose, t);
            pose
        })
        .collect()
}

// ---------------------------------------------------------------- detection

pub fn beam_angle(i: f64) -> f64 {
    (i - CENTER_BEAM) * ANGLE_PER_BEAM + MOUNTING_ANGLE
}

/// The bearing of (mean) beam index `i` from a LaserScan's `angle_min + i * angle_increment`
/// with both stored as f32, as `posefix import lego` writes them (sensor_msgs/msg/LaserScan
/// has f32 angles).
pub fn beam_angle_f32(i: f64) -> f64 {
    let angle_min = (-CENTER_BEAM * ANGLE_PER_BEAM + MOUNTING_ANGLE) as f32;
    let increment = ANGLE_PER_BEAM as f32;
    f64::from(angle_min) + i * f64::from(increment)
}

pub fn derivative(d: &[i32]) -> Vec<f64> {
    let n = d.len();
    let mut der = vec![0.0; n];
    for i in 1..n.saturating_sub(1) {
        if d[i - 1] > MIN_VALID_DISTANCE && d[i + 1] > MIN_VALID_DISTANCE {
            der[i] = (d[i + 1] - d[i - 1]) as f64 / 2.0;
        }
    }
    der
}

/// Edge marks of a scan: -1 where a cylinder starts (derivative below -100 mm), +1 where it
/// ends (above +100 mm), 0 elsewhere.
pub type EdgeFn = fn(&[i32]) -> Vec<i8>;

/// The lecture's edges: strict comparisons of the integer-mm derivative with ±100.
pub fn lecture_edges(d: &[i32]) -> Vec<i8> {
    derivative(d)
        .into_iter()
        .map(|x| {
            if x < -DEPTH_JUMP {
                -1
            } else if x > DEPTH_JUMP {
                1
            } else {
                0
            }
        })
        .collect()
}

/// The lecture's `find_cylinders`: (mean beam index, mean depth) per cylinder, depth without
/// the cylinder offset.
pub fn find_cylinders(d: &[i32]) -> Vec<(f64, f64)> {
    find_cylinders_with(d, lecture_edges)
}

/// A reading as the lecture uses it: integer mm as f64.
pub fn lecture_depth(d: i32) -> f64 {
    d as f64
}

/// [`find_cylinders`] with another edge classification.
pub fn find_cylinders_with(d: &[i32], edges: EdgeFn) -> Vec<(f64, f64)> {
    find_cylinders_depth(d, edges, lecture_depth)
}

/// [`find_cylinders_with`] with another value (mm) of each reading in the mean depth.
pub fn find_cylinders_depth(d: &[i32], edges: EdgeFn, depth: fn(i32) -> f64) -> Vec<(f64, f64)> {
    let edge = edges(d);
    let mut out = Vec::new();
    let mut on = false;
    let (mut sum_i, mut sum_depth, mut rays) = (0.0f64, 0.0f64, 0usize);
    for i in 0..d.len() {
        if edge[i] < 0 {
            on = true;
            sum_i = 0.0;
            sum_depth = 0.0;
            rays = 0;
        } else if edge[i] > 0 {
            if on && rays > 0 {
                out.push((sum_i / rays as f64, sum_depth / rays as f64));
            }
            on = false;
        } else if d[i] > MIN_VALID_DISTANCE {
            sum_i += i as f64;
            sum_depth += depth(d[i]);
            rays += 1;
        }
    }
    out
}

/// Cylinders in scanner coordinates (mm): bearing of the mean index, mean depth + 90 mm.
pub fn cylinders_mm(ranges: &[i32]) -> Vec<(f64, f64)> {
    cylinders_mm_with(ranges, beam_angle)
}

/// [`cylinders_mm`] with another beam-angle function (e.g. the angles as a LaserScan stores
/// them, in f32).
pub fn cylinders_mm_with(ranges: &[i32], beam_angle: fn(f64) -> f64) -> Vec<(f64, f64)> {
    cylinders_mm_variant(
        ranges,
        Variant {
            beam_angle,
            edges: lecture_edges,
            depth: lecture_depth,
        },
    )
}

/// A variant of the lecture's arithmetic (bearings, edge decisions), for comparisons with an
/// implementation that works on other number representations.
#[derive(Debug, Clone, Copy)]
pub struct Variant {
    pub beam_angle: fn(f64) -> f64,
    pub edges: EdgeFn,
    pub depth: fn(i32) -> f64,
}

pub const LECTURE: Variant = Variant {
    beam_angle,
    edges: lecture_edges,
    depth: lecture_depth,
};

pub fn cylinders_mm_variant(ranges: &[i32], v: Variant) -> Vec<(f64, f64)> {
    let beam_angle = v.beam_angle;
    find_cylinders_depth(ranges, v.edges, v.depth)
        .into_iter()
        .map(|(i, depth)| {
            let b = beam_angle(i);
            let dist = depth + CYLINDER_OFFSET;
            (dist * b.cos(), dist * b.sin())
        })
        .collect()
}

pub fn scanner_to_world(pose: Pose, p: (f64, f64)) -> (f64, f64) {
    let (c, s) = (pose.2.cos(), pose.2.sin());
    (p.0 * c - p.1 * s + pose.0, p.0 * s + p.1 * c + pose.1)
}

/// Cylinders of a scan in world coordinates at `pose`.
pub fn world_cylinders_mm(pose: Pose, ranges: &[i32]) -> Vec<(f64, f64)> {
    world_cylinders_mm_with(pose, ranges, beam_angle)
}

pub fn world_cylinders_mm_with(
    pose: Pose,
    ranges: &[i32],
    beam_angle: fn(f64) -> f64,
) -> Vec<(f64, f64)> {
    world_cylinders_mm_variant(
        pose,
        ranges,
        Variant {
            beam_angle,
            edges: lecture_edges,
            depth: lecture_depth,
        },
    )
}

pub fn world_cylinders_mm_variant(pose: Pose, ranges: &[i32], v: Variant) -> Vec<(f64, f64)> {
    cylinders_mm_variant(ranges, v)
        .into_iter()
        .map(|p| scanner_to_world(pose, p))
        .collect()
}

// ---------------------------------------------------------------- pairing and estimation

/// For each detected point, the closest landmark, kept if nearer than 400 mm.
/// Returns (index into `detected`, index into `landmarks`).
pub fn find_pairs(detected: &[(f64, f64)], landmarks: &[(f64, f64)]) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for (i, p) in detected.iter().enumerate() {
        let mut best: Option<(usize, f64)> = None;
        for (j, q) in landmarks.iter().enumerate() {
            let dist = ((p.0 - q.0).powi(2) + (p.1 - q.1).powi(2)).sqrt();
            if !matches!(best, Some((_, bd)) if bd <= dist) {
                best = Some((j, dist));
            }
        }
        if let Some((j, dist)) = best {
            if dist < MAX_CYLINDER_DISTANCE {
                pairs.push((i, j));
            }
        }
    }
    pairs
}

fn centroid(pts: &[(f64, f64)]) -> (f64, f64) {
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    (sx / n, sy / n)
}

/// Closed-form similarity (or rigid, `fix_scale`) transform mapping `left` onto `right`.
pub fn estimate_transform(
    left: &[(f64, f64)],
    right: &[(f64, f64)],
    fix_scale: bool,
) -> Option<Trafo> {
    assert_eq!(left.len(), right.len());
    if left.len() < 2 {
        return None;
    }
    let lc = centroid(left);
    let rc = centroid(right);
    let (mut cs, mut ss, mut rr, mut ll) = (0.0, 0.0, 0.0, 0.0);
    for (l, r) in left.iter().zip(right) {
        let l = (l.0 - lc.0, l.1 - lc.1);
        let r = (r.0 - rc.0, r.1 - rc.1);
        cs += r.0 * l.0 + r.1 * l.1;
        ss += -r.0 * l.1 + r.1 * l.0;
        rr += r.0 * r.0 + r.1 * r.1;
        ll += l.0 * l.0 + l.1 * l.1;
    }
    if ll == 0.0 || rr == 0.0 {
        return None;
    }
    let la = if fix_scale { 1.0 } else { (rr / ll).sqrt() };
    let norm = (cs * cs + ss * ss).sqrt();
    if norm == 0.0 {
        return None;
    }
    let c = cs / norm;
    let s = ss / norm;
    let tx = rc.0 - la * (c * lc.0 - s * lc.1);
    let ty = rc.1 - la * (s * lc.0 + c * lc.1);
    Some((la, c, s, tx, ty))
}

pub fn apply_transform(t: Trafo, p: (f64, f64)) -> (f64, f64) {
    let (la, c, s, tx, ty) = t;
    (la * (c * p.0 - s * p.1) + tx, la * (s * p.0 + c * p.1) + ty)
}

pub fn correct_pose(pose: Pose, t: Trafo) -> Pose {
    let (x, y) = apply_transform(t, (pose.0, pose.1));
    (x, y, pose.2 + t.2.atan2(t.1))
}

// ---------------------------------------------------------------- the two scripts

/// (cylinders as index/depth, world cylinders, pair indices, transform).
type Observation = (
    Vec<(f64, f64)>,
    Vec<(f64, f64)>,
    Vec<(usize, usize)>,
    Option<Trafo>,
);

/// Detection, pairing and estimation of one scan at `pose`.
fn observe(
    pose: Pose,
    ranges: &[i32],
    landmarks: &[(f64, f64)],
    fix_scale: bool,
    v: Variant,
) -> Observation {
    let cyl = find_cylinders_depth(ranges, v.edges, v.depth);
    let world = world_cylinders_mm_variant(pose, ranges, v);
    let pairs = find_pairs(&world, landmarks);
    let left: Vec<_> = pairs.iter().map(|&(i, _)| world[i]).collect();
    let right: Vec<_> = pairs.iter().map(|&(_, j)| landmarks[j]).collect();
    let trafo = estimate_transform(&left, &right, fix_scale);
    (cyl, world, pairs, trafo)
}

pub fn run_log(log: &LegoLog, mode: Mode, fix_scale: bool) -> Vec<LectureScan> {
    run_log_with(log, mode, fix_scale, beam_angle)
}

/// [`run_log`] with another beam-angle function (mean beam index -> bearing, rad).
pub fn run_log_with(
    log: &LegoLog,
    mode: Mode,
    fix_scale: bool,
    beam_angle: fn(f64) -> f64,
) -> Vec<LectureScan> {
    run_log_variant(
        log,
        mode,
        fix_scale,
        Variant {
            beam_angle,
            edges: lecture_edges,
            depth: lecture_depth,
        },
    )
}

/// [`run_log`] with a [`Variant`] of the arithmetic.
pub fn run_log_variant(log: &LegoLog, mode: Mode, fix_scale: bool, v: Variant) -> Vec<LectureScan> {
    let n = log.motors.len();
    assert_eq!(log.scans.len(), n, "scan and motor record counts differ");
    assert_eq!(
        log.reference.len(),
        n,
        "reference and motor record counts differ"
    );
    let ticks = log.ticks();
    let mut odo = START_POSE;
    let mut pose = START_POSE;
    let mut out = Vec::with_capacity(n);
    #[allow(clippy::needless_range_loop)]
    for i in 0..n {
        odo = filter_step(odo, ticks[i]);
        let predicted = match mode {
            Mode::Track => filter_step(pose, ticks[i]),
            Mode::Estimate => odo,
        };
        let (cyl, world, pairs, trafo) =
            observe(predicted, &log.scans[i].1, &log.landmarks, fix_scale, v);
        let corrected = match trafo {
            Some(t) => correct_pose(predicted, t),
            None => predicted,
        };
        if mode == Mode::Track {
            pose = corrected;
        }
        out.push(LectureScan {
            pose: corrected,
            odometry_pose: odo,
            predicted_pose: predicted,
            detections: world.len(),
            pairs: pairs.len(),
            transform: trafo,
            scan_ms: log.scans[i].0,
            reference_mm: (log.reference[i].1, log.reference[i].2),
            cylinders_index_depth: cyl,
            world_cylinders: world,
            pair_indices: pairs,
        });
    }
    out
}

pub fn run(dir: &Path, mode: Mode, fix_scale: bool) -> Vec<LectureScan> {
    run_log(&load(dir), mode, fix_scale)
}

// ---------------------------------------------------------------- errors

fn errors(it: impl Iterator<Item = ((f64, f64), (f64, f64))>) -> (f64, f64) {
    let (mut sum, mut max, mut n) = (0.0f64, 0.0f64, 0usize);
    for (p, r) in it {
        let e = ((p.0 - r.0).powi(2) + (p.1 - r.1).powi(2)).sqrt();
        sum += e;
        max = max.max(e);
        n += 1;
    }
    if n == 0 {
        (0.0, 0.0)
    } else {
        (sum / n as f64, max)
    }
}

/// (mean, max) Euclidean distance in mm of `pose` against the reference, by index.
pub fn position_errors(scans: &[LectureScan]) -> (f64, f64) {
    errors(scans.iter().map(|s| ((s.pose.0, s.pose.1), s.reference_mm)))
}

/// (mean, max) Euclidean distance in mm of `odometry_pose` against the reference, by index.
pub fn odometry_errors(scans: &[LectureScan]) -> (f64, f64) {
    errors(
        scans
            .iter()
            .map(|s| ((s.odometry_pose.0, s.odometry_pose.1), s.reference_mm)),
    )
}

/// (mean, max) Euclidean distance in mm of `predicted_pose` against the reference, by index.
pub fn predicted_errors(scans: &[LectureScan]) -> (f64, f64) {
    errors(
        scans
            .iter()
            .map(|s| ((s.predicted_pose.0, s.predicted_pose.1), s.reference_mm)),
    )
}

/// Histogram of pair counts: `hist[k]` = number of scans with k pairs.
pub fn pairs_histogram(scans: &[LectureScan]) -> Vec<usize> {
    let max = scans.iter().map(|s| s.pairs).max().unwrap_or(0);
    let mut h = vec![0; max + 1];
    for s in scans {
        h[s.pairs] += 1;
    }
    h
}
