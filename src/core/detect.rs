//! Cylinder detection in one laser scan: the lecture's scan derivative, in SI units.
//!
//! A falling edge of the derivative (the range drops by more than `depth_jump` over two beams)
//! opens a cylinder, a rising edge closes it, and the valid readings in between are averaged in
//! beam index and depth. The cylinder's centre lies `cylinder_offset` behind its front surface
//! along the mean beam.
//!
//! With [`DetectParams::edge_beams`] (the robust method) the beams at the two edges count as
//! well when they lie on the near side of their edge: the lecture's rule averages only the
//! beams strictly between the edges, so a cylinder two beams wide (0.16 m at 5 m for a scanner
//! of 1° a beam) is never found, and one of three beams rests on its middle beam alone.
//!
//! A scan that closes the circle (its beams cover 2π: the beam after the last is the first,
//! [`closes_circle`]) is circular with [`DetectParams::wrap`]: the derivative wraps around, so
//! a cylinder across the last and the first beam is found (its mean beam index taken modulo
//! the beam count). Any other scan, and every scan without `wrap` (the lecture's method, bit
//! for bit), has ends, which are never edges, as in the lecture.

use crate::core::geometry::Point;

/// Tunable parameters of the detector (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectParams {
    /// Minimum derivative magnitude, in metres per beam, that counts as an edge.
    pub depth_jump: f64,
    /// Distance from a cylinder's front surface to its centre.
    pub cylinder_offset: f64,
    /// Readings below this are invalid, in addition to the scan's own `range_min`.
    pub min_range: f64,
    /// A scan that closes the circle is circular (the robust method); off, every scan has two
    /// ends that are never edges, as in the lecture.
    pub wrap: bool,
    /// The beams at a cylinder's two edges count when they lie on its near side (the robust
    /// method); off, only the beams strictly between the edges count, as in the lecture.
    pub edge_beams: bool,
    /// The bearing's sine and cosine from [`crate::core::geometry::sin_cos`] (the robust
    /// method: about 75 instructions where the library's call takes 120, within two ulps of
    /// it); off, from the library, as the lecture's bytes were made.
    pub series_sin_cos: bool,
}

impl Default for DetectParams {
    fn default() -> Self {
        DetectParams {
            depth_jump: 0.1,
            cylinder_offset: 0.09,
            min_range: 0.0,
            wrap: false,
            edge_beams: false,
            series_sin_cos: false,
        }
    }
}

/// The beam geometry of a scan (sensor_msgs/LaserScan, REP-117).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamGeometry {
    pub angle_min: f64,
    pub angle_increment: f64,
    pub range_min: f64,
    pub range_max: f64,
}

/// A detected cylinder in the laser frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    /// Mean beam index of the readings on the cylinder (fractional).
    pub beam: f64,
    /// Bearing of the mean beam, radians, in the laser frame.
    pub bearing: f64,
    /// Mean measured range to the cylinder's surface.
    pub depth: f64,
    /// The estimated centre, laser frame: `(depth + cylinder_offset)` along `bearing`.
    pub cyl_laser: Point,
}

/// Whether `n` beams `angle_increment` apart close the circle: `n` increments make 2π, to
/// half an increment (a sensor_msgs/LaserScan stores the increment as float32).
pub fn closes_circle(n: usize, angle_increment: f64) -> bool {
    let inc = angle_increment.abs();
    n >= 3 && inc > 0.0 && (n as f64 * inc - std::f64::consts::TAU).abs() <= 0.5 * inc
}

/// How one reading enters the derivative, as a number: a range inside `[min, range_max]` as
/// it is; +inf (no return: far away for edge detection, never a depth) as +inf; anything else
/// (NaN, -inf, below the minimum, beyond `range_max`) as NaN.
///
/// Then the derivative `(next - prev) / 2` is plain arithmetic: between two ranges their
/// slope, from a range to no return +inf, from no return to a range -inf, and NaN (no edge,
/// as 0 would be) wherever an invalid reading or two no-returns are involved.
fn classify(r: f32, min: f64, max: f64) -> f64 {
    let r = f64::from(r);
    // `|` and `&`, not `||` and `&&`: no branch, so a tile is classified with vector instructions
    if (r == f64::INFINITY) | ((r >= min) & (r <= max)) {
        r
    } else {
        f64::NAN
    }
}

/// Detects the cylinders in one scan, in two steps: find the edges, then average the readings
/// between each falling edge and a rising edge right after it. No allocation but the result.
///
/// The edges are found a tile of `TILE` beams at a time: classify the tile's readings, take
/// their derivative and set a bit per edge, all without a branch, so the compiler can use
/// vector instructions; then visit only the set bits. The readings on a cylinder are summed in
/// beam order, so the means are exactly those of a single pass over the scan. Compiled for
/// AVX2 as well, used where the processor has it.
pub fn detect(ranges: &[f32], beams: &BeamGeometry, params: &DetectParams) -> Vec<Cylinder> {
    // one copy each: a branch per cylinder in the edge search's loop costs it registers
    if params.series_sin_cos {
        detect_with::<true>(ranges, beams, params)
    } else {
        detect_with::<false>(ranges, beams, params)
    }
}

/// [`detect`], the centres placed with the series' sine and cosine or the library's.
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn detect_with<const SERIES: bool>(
    ranges: &[f32],
    beams: &BeamGeometry,
    params: &DetectParams,
) -> Vec<Cylinder> {
    let (min, max, jump) = (
        beams.range_min.max(params.min_range),
        beams.range_max,
        params.depth_jump,
    );
    let class = |r: f32| classify(r, min, max);
    let n = ranges.len();
    let wrap = params.wrap && closes_circle(n, beams.angle_increment);
    let edge_beams = params.edge_beams;
    // room for the cylinders of most scans: no reallocation while they are found
    let mut cylinders = Vec::with_capacity(16);
    // an edge beam's depth `r` where it counts: a range nearer than the beam `beyond` its edge
    // by more than the depth jump (`beyond` may be no return, +inf; a NaN is never beyond)
    let near_side = |r: f64, beyond: f64| (r.is_finite() && r + jump < beyond).then_some(r);
    // the last falling edge with no edge after it yet
    let mut open: Option<usize> = None;
    // a falling edge's own beam with its depth where it counts (as `edge_beam` below, from the
    // ranges: the edge may lie in an earlier tile); the beam before the first is the last on a
    // circle, none otherwise
    let falling_edge_beam = |from: usize| {
        if !edge_beams {
            return None;
        }
        let before = match from {
            0 if wrap => n - 1,
            0 => return None,
            _ => from - 1,
        };
        near_side(class(ranges[from]), class(ranges[before]))
    };
    // the first edge of the scan (beam, rising, its edge beam's depth where that counts), for
    // a cylinder across the end of a circle
    let mut first_edge: Option<(usize, bool, Option<f64>)> = None;
    // classes of the beams t - 1 ..= t + TILE; NaN before the first and after the last beam,
    // so that the end beams are never edges
    let mut c = [f64::NAN; TILE + 2];
    for t in (0..n).step_by(TILE) {
        let (lo, hi) = (t.saturating_sub(1), (t + TILE + 1).min(n));
        let first = lo + 1 - t;
        c.fill(f64::NAN);
        for (c, &r) in c[first..first + (hi - lo)].iter_mut().zip(&ranges[lo..hi]) {
            *c = class(r);
        }
        if wrap {
            // around the circle: the beam before the first is the last, after the last the first
            if t == 0 {
                c[0] = class(ranges[n - 1]);
            }
            if t + TILE >= n {
                c[n - t + 1] = class(ranges[0]);
            }
        }
        let derivative = |k: usize| (c[k + 2] - c[k]) * 0.5;
        let mut edges = 0u64;
        for k in 0..TILE {
            let d = derivative(k);
            edges |= u64::from((d < -jump) | (d > jump)) << k;
        }
        while edges != 0 {
            let k = edges.trailing_zeros() as usize;
            edges &= edges - 1;
            let rising = derivative(k) > jump;
            // the edge's own beam (t + k) with its depth where it counts: where it lies on the
            // near side of the edge, nearer than the beam beyond it (before a falling edge,
            // after a rising one) by the depth jump. Only for the edges a cylinder may use
            // (most edges are none of a cylinder's)
            let edge_beam = |rising: bool| {
                if !edge_beams {
                    return None;
                }
                near_side(c[k + 1], if rising { c[k + 2] } else { c[k] })
            };
            if wrap && first_edge.is_none() {
                first_edge = Some((t + k, rising, edge_beam(rising)));
            }
            if !rising {
                // its edge beam's depth once a cylinder closes on it (most falling edges are
                // followed by another before a rising one)
                open = Some(t + k);
            } else if let Some(from) = open.take() {
                // the edge beams' depths once the beams between them are summed: not held
                // in registers across that loop
                let edges = || [falling_edge_beam(from), edge_beam(true)];
                let found = cylinder::<SERIES>(ranges, (from, t + k), edges, beams, params, &class);
                cylinders.extend(found);
            }
        }
    }
    // a circle: the cylinder opened last closes at the scan's first edge, if that one rises
    if let (true, Some(from), Some((to, true, edge_beam))) = (wrap, open, first_edge) {
        cylinders.extend(cylinder::<SERIES>(
            ranges,
            (from, to + n),
            || [falling_edge_beam(from), edge_beam],
            beams,
            params,
            &class,
        ));
    }
    cylinders
}

/// Beams per step of the edge search: one bit each in a `u64`.
const TILE: usize = 64;

/// The cylinder between a falling edge at beam `from` and a rising one at `to`: the mean beam
/// index and depth of the valid readings strictly between them, and of the edge beams
/// themselves where `edges` gives their depth (with [`DetectParams::edge_beams`], where they
/// lie on the near side of their edge; none: no cylinder). On a circle `to` may pass the last
/// beam (`to - n` is then the beam), and the mean beam index is taken modulo `n`.
#[inline(always)]
fn cylinder<const SERIES: bool>(
    ranges: &[f32],
    (from, to): (usize, usize),
    edges: impl FnOnce() -> [Option<f64>; 2],
    beams: &BeamGeometry,
    params: &DetectParams,
    class: &impl Fn(f32) -> f64,
) -> Option<Cylinder> {
    let (mut sum_beam, mut sum_depth, mut count) = (0.0, 0.0, 0u32);
    let n = ranges.len();
    // beams from + 1 .. to, those past the last one (on a circle) from the first again: two
    // runs, no division per beam
    let wrapped = to.saturating_sub(n);
    let runs = [(from + 1, to.min(n), 0), (n, n + wrapped, n)];
    for (start, end, back) in runs {
        for i in start..end {
            let r = class(ranges[i - back]);
            if r.is_finite() {
                sum_beam += i as f64;
                sum_depth += r;
                count += 1;
            }
        }
    }
    // the edge beams after the beams between them (a cylinder of two beams has no beam
    // strictly between its edges)
    for (i, depth) in [from, to].into_iter().zip(edges()) {
        if let Some(r) = depth {
            sum_beam += i as f64;
            sum_depth += r;
            count += 1;
        }
    }
    if count == 0 {
        return None;
    }
    let mut beam = sum_beam / f64::from(count);
    if beam >= n as f64 {
        beam -= n as f64;
    }
    let depth = sum_depth / f64::from(count);
    let bearing = beams.angle_min + beam * beams.angle_increment;
    let dist = depth + params.cylinder_offset;
    let (sin, cos) = if SERIES {
        crate::core::geometry::sin_cos(bearing)
    } else {
        (bearing.sin(), bearing.cos())
    };
    Some(Cylinder {
        beam,
        bearing,
        depth,
        cyl_laser: Point::new(dist * cos, dist * sin),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const BEAMS: BeamGeometry = BeamGeometry {
        angle_min: -0.5,
        angle_increment: 0.01,
        range_min: 0.02,
        range_max: 10.0,
    };

    #[test]
    fn one_cylinder_in_front_of_a_wall() {
        // wall at 2 m, cylinder at 1 m over beams 10..=14
        let mut ranges = vec![2.0f32; 30];
        for r in &mut ranges[10..15] {
            *r = 1.0;
        }
        let found = detect(&ranges, &BEAMS, &DetectParams::default());
        assert_eq!(found.len(), 1);
        let c = found[0];
        // derivative opens at beam 9 and closes at 15; beams 10..=14 are averaged
        assert!((c.beam - 12.0).abs() < 1e-12, "{c:?}");
        assert!((c.depth - 1.0).abs() < 1e-9);
        let bearing = -0.5 + 12.0 * 0.01;
        assert!((c.cyl_laser.x - 1.09 * f64::cos(bearing)).abs() < 1e-9);
        assert!((c.cyl_laser.y - 1.09 * f64::sin(bearing)).abs() < 1e-9);
    }

    #[test]
    fn invalid_readings_are_neither_edges_nor_depths() {
        let mut ranges = vec![2.0f32; 30];
        for r in &mut ranges[10..15] {
            *r = 1.0;
        }
        ranges[12] = 0.01; // below range_min
        ranges[20] = f32::NAN;
        ranges[25] = 50.0; // beyond range_max
        let found = detect(&ranges, &BEAMS, &DetectParams::default());
        assert_eq!(found.len(), 1);
        // beam 12 is skipped: beams 10, 11, 13, 14 remain
        assert!((found[0].beam - 12.0).abs() < 1e-12);
        assert!((found[0].depth - 1.0).abs() < 1e-9);
    }

    #[test]
    fn no_return_is_far_for_edges_but_never_a_depth() {
        // inf | cylinder at 1 m | inf
        let mut ranges = vec![f32::INFINITY; 20];
        for r in &mut ranges[5..9] {
            *r = 1.0;
        }
        let found = detect(&ranges, &BEAMS, &DetectParams::default());
        assert_eq!(found.len(), 1);
        assert!((found[0].depth - 1.0).abs() < 1e-9);
        assert!((found[0].beam - 6.5).abs() < 1e-12);
    }

    #[test]
    fn no_return_is_far_also_when_range_max_is_infinite() {
        // Foxglove scans have no range_max: +inf is then inside [min, max] as well as no return
        let beams = BeamGeometry {
            range_max: f64::INFINITY,
            ..BEAMS
        };
        let mut ranges = vec![f32::INFINITY; 20];
        for r in &mut ranges[5..9] {
            *r = 1.0;
        }
        let found = detect(&ranges, &beams, &DetectParams::default());
        assert_eq!(found.len(), 1, "{found:?}");
        assert!((found[0].beam - 6.5).abs() < 1e-12);
    }

    #[test]
    fn min_range_parameter_raises_the_scan_minimum() {
        let mut ranges = vec![2.0f32; 30];
        for r in &mut ranges[10..15] {
            *r = 0.5;
        }
        let params = DetectParams {
            min_range: 1.0,
            ..DetectParams::default()
        };
        // the cylinder readings are now invalid: no edges at all
        assert!(detect(&ranges, &BEAMS, &params).is_empty());
    }

    /// The lecture's detector as one plain pass, the reference for the tiled one.
    fn reference(ranges: &[f32], beams: &BeamGeometry, params: &DetectParams) -> Vec<Cylinder> {
        let min = beams.range_min.max(params.min_range);
        let class = |i: usize| match ranges.get(i) {
            Some(&r) => classify(r, min, beams.range_max),
            None => f64::NAN,
        };
        let mut found = Vec::new();
        let (mut on, mut sum_beam, mut sum_depth, mut count) = (false, 0.0, 0.0, 0u32);
        for i in 0..ranges.len() {
            let prev = if i == 0 { f64::NAN } else { class(i - 1) };
            let d = (class(i + 1) - prev) * 0.5;
            if d < -params.depth_jump {
                (on, sum_beam, sum_depth, count) = (true, 0.0, 0.0, 0);
            } else if d > params.depth_jump {
                if on && count > 0 {
                    let (beam, depth) = (sum_beam / f64::from(count), sum_depth / f64::from(count));
                    let bearing = beams.angle_min + beam * beams.angle_increment;
                    let dist = depth + params.cylinder_offset;
                    let cyl_laser = Point::new(dist * bearing.cos(), dist * bearing.sin());
                    found.push(Cylinder {
                        beam,
                        bearing,
                        depth,
                        cyl_laser,
                    });
                }
                on = false;
            } else if class(i).is_finite() {
                sum_beam += i as f64;
                sum_depth += class(i);
                count += 1;
            }
        }
        found
    }

    proptest::proptest! {
        /// Same cylinders, to the bit, as the plain pass: on scans up to three tiles long with
        /// walls, cylinders, no-returns, NaN and out-of-range readings anywhere, tile borders
        /// included.
        #[test]
        fn tiled_detector_equals_the_plain_pass(
            readings in proptest::collection::vec(0u8..16, 0..200),
            jump in 0.05f64..0.5,
        ) {
            let ranges: Vec<f32> = readings
                .iter()
                .map(|&k| match k {
                    0 => f32::INFINITY,
                    1 => f32::NAN,
                    2 => 0.01,
                    3 => 50.0,
                    k => 0.5 + 0.3 * f32::from(k),
                })
                .collect();
            let params = DetectParams { depth_jump: jump, ..DetectParams::default() };
            proptest::prop_assert_eq!(
                detect(&ranges, &BEAMS, &params),
                reference(&ranges, &BEAMS, &params)
            );
        }
    }

    /// A full circle of `n` beams: a wall at 3 m and a cylinder at 1 m on `on`.
    fn circle(n: usize, on: &[usize]) -> (Vec<f32>, BeamGeometry) {
        let mut ranges = vec![3.0f32; n];
        for &i in on {
            ranges[i] = 1.0;
        }
        let beams = BeamGeometry {
            angle_min: -std::f64::consts::PI,
            angle_increment: f64::from((std::f64::consts::TAU / n as f64) as f32),
            range_min: 0.02,
            range_max: 10.0,
        };
        (ranges, beams)
    }

    #[test]
    fn a_cylinder_across_the_end_of_a_full_circle_is_found() {
        let wrap = DetectParams {
            wrap: true,
            ..DetectParams::default()
        };
        let (ranges, beams) = circle(360, &[357, 358, 359, 0, 1]);
        assert!(closes_circle(360, beams.angle_increment));
        let found = detect(&ranges, &beams, &wrap);
        assert_eq!(found.len(), 1, "{found:?}");
        // beams 357..=361 unwrapped: the mean is 359
        assert!((found[0].beam - 359.0).abs() < 1e-9, "{found:?}");
        assert!((found[0].depth - 1.0).abs() < 1e-9);
        let bearing = -std::f64::consts::PI + 359.0 * beams.angle_increment;
        assert!((found[0].bearing - bearing).abs() < 1e-12);
        // the lecture's detector has ends: not found
        assert!(detect(&ranges, &beams, &DetectParams::default()).is_empty());
        // nor on a scan that does not close the circle, wrap or not
        let (open_ranges, mut open) = circle(360, &[357, 358, 359, 0, 1]);
        open.angle_increment *= 0.9;
        assert!(!closes_circle(360, open.angle_increment));
        assert!(detect(&open_ranges, &open, &wrap).is_empty());
        // the mean beam wraps too: 358, 359, 0, 1, 2 give 0
        let (ranges, beams) = circle(360, &[358, 359, 0, 1, 2]);
        let found = detect(&ranges, &beams, &wrap);
        assert_eq!(found.len(), 1);
        assert!(found[0].beam.abs() < 1e-9, "{found:?}");
    }

    proptest::proptest! {
        /// On a full circle the cylinders do not depend on where the scan starts: the scan
        /// turned by `shift` beams (its angle_min with it) gives the same cylinders, as bearings
        /// and depths.
        #[test]
        fn a_circle_gives_the_same_cylinders_wherever_it_starts(
            readings in proptest::collection::vec(0u8..16, 3..150),
            shift in 0usize..150,
        ) {
            let n = readings.len();
            let shift = shift % n;
            let ranges: Vec<f32> = readings
                .iter()
                .map(|&k| match k {
                    0 => f32::INFINITY,
                    1 => f32::NAN,
                    k => 0.5 + 0.3 * f32::from(k),
                })
                .collect();
            let inc = std::f64::consts::TAU / n as f64;
            let beams = BeamGeometry { angle_min: 0.0, angle_increment: inc, range_min: 0.02, range_max: 10.0 };
            let turned: Vec<f32> = (0..n).map(|i| ranges[(i + shift) % n]).collect();
            let turned_beams = BeamGeometry { angle_min: shift as f64 * inc, ..beams };
            let params = DetectParams { wrap: true, ..DetectParams::default() };
            let key = |c: &Cylinder| {
                let b = c.bearing.rem_euclid(std::f64::consts::TAU);
                ((b * 1e6).round() as i64 % (std::f64::consts::TAU * 1e6).round() as i64, (c.depth * 1e6).round() as i64)
            };
            let mut a: Vec<_> = detect(&ranges, &beams, &params).iter().map(key).collect();
            let mut b: Vec<_> = detect(&turned, &turned_beams, &params).iter().map(key).collect();
            a.sort_unstable();
            b.sort_unstable();
            proptest::prop_assert_eq!(a, b);
        }
    }

    #[test]
    fn short_and_empty_scans() {
        assert!(detect(&[], &BEAMS, &DetectParams::default()).is_empty());
        assert!(detect(&[1.0], &BEAMS, &DetectParams::default()).is_empty());
        assert!(detect(&[1.0, 3.0], &BEAMS, &DetectParams::default()).is_empty());
    }

    #[test]
    fn edge_beams_find_a_cylinder_two_beams_wide() {
        // wall at 3 m, a cylinder at 1 m on beams 10 and 11 only
        let mut ranges = vec![3.0f32; 30];
        ranges[10] = 1.0;
        ranges[11] = 1.02;
        let lecture = DetectParams::default();
        assert!(detect(&ranges, &BEAMS, &lecture).is_empty());
        let edges = DetectParams {
            edge_beams: true,
            ..lecture
        };
        let found = detect(&ranges, &BEAMS, &edges);
        assert_eq!(found.len(), 1, "{found:?}");
        assert!((found[0].beam - 10.5).abs() < 1e-12, "{found:?}");
        assert!((found[0].depth - 1.01).abs() < 1e-6, "{found:?}");
        // wider cylinders: every beam on them, the far side of either edge never
        for width in [1, 3, 6] {
            let mut ranges = vec![3.0f32; 30];
            for r in &mut ranges[10..10 + width] {
                *r = 1.0;
            }
            let found = detect(&ranges, &BEAMS, &edges);
            assert_eq!(found.len(), 1, "width {width}: {found:?}");
            let mid = 10.0 + (width as f64 - 1.0) / 2.0;
            assert!(
                (found[0].beam - mid).abs() < 1e-12,
                "width {width}: {found:?}"
            );
            assert!(
                (found[0].depth - 1.0).abs() < 1e-6,
                "width {width}: {found:?}"
            );
        }
    }

    #[test]
    fn edge_beams_around_the_circle() {
        // a full circle with a cylinder on its last and first beam: both count
        let n = 360;
        let inc = std::f64::consts::TAU / n as f64;
        let beams = BeamGeometry {
            angle_min: 0.0,
            angle_increment: inc,
            range_min: 0.02,
            range_max: 10.0,
        };
        let mut ranges = vec![3.0f32; n];
        ranges[n - 1] = 1.0;
        ranges[0] = 1.0;
        let params = DetectParams {
            wrap: true,
            edge_beams: true,
            ..DetectParams::default()
        };
        let found = detect(&ranges, &beams, &params);
        assert_eq!(found.len(), 1, "{found:?}");
        // the mean of beams 359 and 360 (the first again), modulo the count
        assert!((found[0].beam - 359.5).abs() < 1e-9, "{found:?}");
    }
}
