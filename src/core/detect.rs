//! Cylinder detection in one laser scan: the lecture's scan derivative, in SI units.
//!
//! A falling edge of the derivative (the range drops by more than `depth_jump` over two beams)
//! opens a cylinder, a rising edge closes it, and the valid readings in between are averaged in
//! beam index and depth. The cylinder's centre lies `cylinder_offset` behind its front surface
//! along the mean beam.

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
}

impl Default for DetectParams {
    fn default() -> Self {
        DetectParams {
            depth_jump: 0.1,
            cylinder_offset: 0.09,
            min_range: 0.0,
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
#[multiversion::multiversion(targets("x86_64+avx2"))]
pub fn detect(ranges: &[f32], beams: &BeamGeometry, params: &DetectParams) -> Vec<Cylinder> {
    let (min, max, jump) = (
        beams.range_min.max(params.min_range),
        beams.range_max,
        params.depth_jump,
    );
    let class = |r: f32| classify(r, min, max);
    let n = ranges.len();
    let mut cylinders = Vec::new();
    // the last falling edge with no edge after it yet
    let mut open: Option<usize> = None;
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
        let derivative = |k: usize| (c[k + 2] - c[k]) * 0.5;
        let mut edges = 0u64;
        for k in 0..TILE {
            let d = derivative(k);
            edges |= u64::from((d < -jump) | (d > jump)) << k;
        }
        while edges != 0 {
            let k = edges.trailing_zeros() as usize;
            edges &= edges - 1;
            if derivative(k) < -jump {
                open = Some(t + k);
            } else if let Some(from) = open.take() {
                cylinders.extend(cylinder(ranges, from, t + k, beams, params, &class));
            }
        }
    }
    cylinders
}

/// Beams per step of the edge search: one bit each in a `u64`.
const TILE: usize = 64;

/// The cylinder between a falling edge at beam `from` and a rising one at `to`: the mean beam
/// index and depth of the valid readings strictly between them (none: no cylinder).
fn cylinder(
    ranges: &[f32],
    from: usize,
    to: usize,
    beams: &BeamGeometry,
    params: &DetectParams,
    class: &impl Fn(f32) -> f64,
) -> Option<Cylinder> {
    let (mut sum_beam, mut sum_depth, mut count) = (0.0, 0.0, 0u32);
    for (i, &r) in ranges.iter().enumerate().take(to).skip(from + 1) {
        let r = class(r);
        if r.is_finite() {
            sum_beam += i as f64;
            sum_depth += r;
            count += 1;
        }
    }
    if count == 0 {
        return None;
    }
    let beam = sum_beam / f64::from(count);
    let depth = sum_depth / f64::from(count);
    let bearing = beams.angle_min + beam * beams.angle_increment;
    let dist = depth + params.cylinder_offset;
    Some(Cylinder {
        beam,
        bearing,
        depth,
        cyl_laser: Point::new(dist * bearing.cos(), dist * bearing.sin()),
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

    #[test]
    fn short_and_empty_scans() {
        assert!(detect(&[], &BEAMS, &DetectParams::default()).is_empty());
        assert!(detect(&[1.0], &BEAMS, &DetectParams::default()).is_empty());
        assert!(detect(&[1.0, 3.0], &BEAMS, &DetectParams::default()).is_empty());
    }
}
