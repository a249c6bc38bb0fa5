//! A spatial index over the landmark map: a uniform grid, so that a query near a point costs
//! about the same on a map of 10,000 landmarks as on one of 12.
//!
//! The grid covers the bounding box of the map's finite landmarks. Its cell side is the
//! typical nearest-neighbour spacing, `sqrt(area / n)` (about one landmark per cell on a
//! uniform map), but never less than `max(width, height) / n`, so a map along a line does not
//! get a huge grid: there are at most `3n + 1` cells. The landmarks are stored cell by cell in
//! one array (compressed rows), in increasing index within a cell.
//!
//! A hand-written grid rather than a k-d tree crate (`kiddo`): the maps are uniform-ish
//! (landmarks spread over a site), the queries are short-range, and the grid gives exact,
//! deterministic answers equal to brute force with no dependency; a k-d tree pays off on
//! strongly clustered maps, which the cell-size rule here handles correctly (a cluster in one
//! cell is still exact, only slower).
//!
//! Both queries give the brute-force answer exactly, computed with the same floating-point
//! expression (`(l - p).norm_squared()` against `radius²`): [`LandmarkIndex::within`] is strict
//! (`distance < radius`), as [`crate::core::pair::pair`] is, and [`LandmarkIndex::nearest`]
//! breaks ties by the lowest index. Landmarks with a NaN or infinite coordinate are never
//! returned (they are in no cell).

use crate::core::geometry::Point;
use smallvec::SmallVec;

/// Maps of at most this many landmarks are searched whole by [`LandmarkIndex::for_each_within`]:
/// a pass over 16 points costs less than finding the cells around a point.
const SMALL_MAP: usize = 16;

/// The indices a [`LandmarkIndex::within`] query found: on the stack up to 16.
pub type Neighbours = SmallVec<[usize; 16]>;

/// A uniform grid over a landmark map (metres). Built once per map; queries take `&self`.
#[derive(Debug, Clone)]
pub struct LandmarkIndex {
    /// The map as given (all of it, so indices are the caller's).
    points: Vec<Point>,
    /// Its x and y coordinates apart, for a map of at most [`SMALL_MAP`] (its search takes
    /// them a vector at a time; empty for a larger map).
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// How many of them are finite (in a cell).
    finite: usize,
    /// The bounding box of the finite landmarks (`min_x, min_y, max_x, max_y`).
    min_x: f64,
    min_y: f64,
    max_x: f64,
    max_y: f64,
    /// Cell side, metres, and its inverse.
    cell: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    /// The last column and row, `nx - 1` and `ny - 1`, as floats (the clamp of a cell index
    /// is done in floats).
    last_col: f64,
    last_row: f64,
    /// `entries[starts[c]..starts[c + 1]]` are the landmarks of cell `c = cy * nx + cx`.
    starts: Vec<usize>,
    entries: Vec<usize>,
}

impl LandmarkIndex {
    /// Builds the grid over `landmarks` (map frame, metres). O(n) time and memory.
    pub fn new(landmarks: &[Point]) -> LandmarkIndex {
        let finite_points = || landmarks.iter().enumerate().filter(|(_, p)| is_finite(p));
        let finite = finite_points().count();
        let (mut min_x, mut min_y) = (f64::INFINITY, f64::INFINITY);
        let (mut max_x, mut max_y) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (_, p) in finite_points() {
            min_x = min_x.min(p.x);
            min_y = min_y.min(p.y);
            max_x = max_x.max(p.x);
            max_y = max_y.max(p.y);
        }
        if finite == 0 {
            (min_x, min_y, max_x, max_y) = (0.0, 0.0, 0.0, 0.0);
        }
        let (cell, nx, ny) = grid_shape(max_x - min_x, max_y - min_y, finite);
        let small = landmarks.len() <= SMALL_MAP;
        let mut index = LandmarkIndex {
            points: landmarks.to_vec(),
            xs: if small {
                landmarks.iter().map(|l| l.x).collect()
            } else {
                Vec::new()
            },
            ys: if small {
                landmarks.iter().map(|l| l.y).collect()
            } else {
                Vec::new()
            },
            finite,
            min_x,
            min_y,
            max_x,
            max_y,
            cell,
            inv_cell: 1.0 / cell,
            nx,
            ny,
            last_col: (nx - 1) as f64,
            last_row: (ny - 1) as f64,
            starts: vec![0; nx * ny + 1],
            entries: vec![0; finite],
        };
        // counting sort by cell: indices ascending within a cell
        for (_, p) in finite_points() {
            let c = index.cell_of(p);
            index.starts[c + 1] += 1;
        }
        for c in 0..nx * ny {
            index.starts[c + 1] += index.starts[c];
        }
        let mut fill = index.starts.clone();
        for (i, p) in finite_points() {
            let c = index.cell_of(p);
            index.entries[fill[c]] = i;
            fill[c] += 1;
        }
        index
    }

    /// The number of landmarks given (finite or not).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the map is empty.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The landmarks as given.
    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// The cell side, metres.
    pub fn cell_size(&self) -> f64 {
        self.cell
    }

    /// The grid's columns and rows.
    pub fn grid(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// Calls `f(index, distance²)` for every landmark strictly closer to `p` than `radius`
    /// (metres), in grid order (deterministic, but not by index; [`Self::within`] sorts), or in
    /// index order for a map of at most 16. A NaN or non-positive radius, or a non-finite `p`,
    /// finds nothing.
    pub fn for_each_within(&self, p: &Point, radius: f64, f: impl FnMut(usize, f64)) {
        if radius > 0.0 {
            self.for_each_within_sq(p, radius * radius, f);
        }
    }

    /// [`Self::for_each_within`] for the radius² `r_sq` (m²): no square root where the map is
    /// small (a gate's radius² comes from a variance).
    #[inline(always)]
    pub fn for_each_within_sq(&self, p: &Point, r_sq: f64, mut f: impl FnMut(usize, f64)) {
        if self.points.len() <= SMALL_MAP {
            // a map this small is one bucket: all of it, in index order, costs less than the
            // cells around `p` (a non-finite `p` or landmark is within no radius: its distance
            // is NaN or infinite; a NaN radius finds nothing either)
            if r_sq > 0.0 {
                // the distances and a bit for each within the radius, without a branch (vector
                // instructions), then only the bits set
                let mut d_sq = [0.0; SMALL_MAP];
                let mut within = 0u32;
                let coordinates = self.xs.iter().zip(&self.ys);
                for (k, (d, (x, y))) in d_sq.iter_mut().zip(coordinates).enumerate() {
                    let (dx, dy) = (x - p.x, y - p.y);
                    *d = dx * dx + dy * dy;
                    within |= u32::from(*d < r_sq) << k;
                }
                while within != 0 {
                    let k = within.trailing_zeros() as usize;
                    within &= within - 1;
                    f(k, d_sq[k]);
                }
            }
            return;
        }
        // false for a NaN radius too
        let searchable = r_sq > 0.0 && is_finite(p) && self.finite > 0;
        if !searchable {
            return;
        }
        // at least √r_sq: its rounding may fall short by half an ulp, the product adds two
        let radius = r_sq.sqrt() * (1.0 + 2.0 * f64::EPSILON);
        // Exact: `d² < r²` implies `|fl(l.x - p.x)| < r`, hence `fl(p.x - r) <= l.x <=
        // fl(p.x + r)`, and the cell column is monotone in x, so the candidates' columns lie
        // between these two (the same for rows).
        let (x0, x1) = (self.col(p.x - radius), self.col(p.x + radius));
        let (y0, y1) = (self.row(p.y - radius), self.row(p.y + radius));
        for cy in y0..=y1 {
            // the cells x0..=x1 of a row lie side by side in `entries`: one run of landmarks
            let row = cy * self.nx;
            for &i in &self.entries[self.starts[row + x0]..self.starts[row + x1 + 1]] {
                let d_sq = (self.points[i] - p).norm_squared();
                if d_sq < r_sq {
                    f(i, d_sq);
                }
            }
        }
    }

    /// Fills `out` (cleared first) with the indices of the landmarks strictly closer to `p`
    /// than `radius` (metres), in increasing order: the brute-force answer.
    pub fn within(&self, p: &Point, radius: f64, out: &mut Neighbours) {
        out.clear();
        self.for_each_within(p, radius, |i, _| out.push(i));
        out.sort_unstable();
    }

    /// The landmark closest to `p` and its distance (metres); ties go to the lowest index.
    /// `None` when `p` is not finite or the map has no finite landmark.
    ///
    /// Searches rings of cells outwards from the cell nearest to `p` and stops once every
    /// unsearched cell is farther than the best distance so far (with a margin of 1/100 cell
    /// and a relative 1e-9 against rounding, so the answer is exactly the brute-force one).
    pub fn nearest(&self, p: &Point) -> Option<(usize, f64)> {
        if !is_finite(p) || self.finite == 0 {
            return None;
        }
        // q: p clamped onto the bounding box; for any landmark l in the box,
        // |p - l|² >= |p - q|² + |q - l|² (projection onto a convex set)
        let q = Point::new(
            p.x.clamp(self.min_x, self.max_x),
            p.y.clamp(self.min_y, self.max_y),
        );
        let g_sq = (p - q).norm_squared();
        let (qx, qy) = (self.col(q.x) as i64, self.row(q.y) as i64);
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        let mut best: Option<(usize, f64)> = None;
        let visit = |cx: i64, cy: i64, best: &mut Option<(usize, f64)>| {
            if cx < 0 || cy < 0 || cx >= nx || cy >= ny {
                return;
            }
            let c = (cy * nx + cx) as usize;
            for &i in &self.entries[self.starts[c]..self.starts[c + 1]] {
                let d_sq = (self.points[i] - p).norm_squared();
                let better = match *best {
                    None => true,
                    Some((b, b_sq)) => d_sq < b_sq || (d_sq == b_sq && i < b),
                };
                if better {
                    *best = Some((i, d_sq));
                }
            }
        };
        let mut k: i64 = 0;
        loop {
            // ring k: the cells at Chebyshev distance k from (qx, qy), clipped to the grid
            for cy in (qy - k).max(0)..=(qy + k).min(ny - 1) {
                if cy == qy - k || cy == qy + k {
                    for cx in (qx - k).max(0)..=(qx + k).min(nx - 1) {
                        visit(cx, cy, &mut best);
                    }
                } else {
                    visit(qx - k, cy, &mut best);
                    if k > 0 {
                        visit(qx + k, cy, &mut best);
                    }
                }
            }
            let covered = qx - k <= 0 && qy - k <= 0 && qx + k >= nx - 1 && qy + k >= ny - 1;
            if covered {
                break;
            }
            if let Some((_, b_sq)) = best {
                // every landmark in ring k + 1 or beyond is at least k cells from q, less the
                // rounding of the cell assignments: a few ulps of the grid's width in cells
                // (at most 3n + 1), far below the hundredth of a cell allowed here
                let s = (k as f64 - 0.01).max(0.0) * self.cell;
                if b_sq < (g_sq + s * s) * (1.0 - 1e-9) {
                    break;
                }
            }
            k += 1;
        }
        best.map(|(i, d_sq)| (i, d_sq.sqrt()))
    }

    /// The cell column of x, clamped to the grid; monotone in x (NaN gives 0).
    fn col(&self, x: f64) -> usize {
        clamp_cell((x - self.min_x) * self.inv_cell, self.last_col)
    }

    /// The cell row of y, clamped to the grid; monotone in y.
    fn row(&self, y: f64) -> usize {
        clamp_cell((y - self.min_y) * self.inv_cell, self.last_row)
    }

    fn cell_of(&self, p: &Point) -> usize {
        self.row(p.y) * self.nx + self.col(p.x)
    }
}

fn is_finite(p: &Point) -> bool {
    p.x.is_finite() && p.y.is_finite()
}

/// `floor(u)` clamped to `0..=last` (`last`: the last cell, a whole number >= 0); NaN and
/// -inf give 0, +inf gives `last`.
fn clamp_cell(u: f64, last: f64) -> usize {
    // clamped as a float (`max` takes 0 for NaN), then truncated, which is the floor for
    // u >= 0: no libm `floor` call and no integer compares after the conversion, a signed
    // one (one instruction on x86-64, where an unsigned one takes several)
    u.max(0.0).min(last) as i64 as usize
}

/// The cell side and the grid's columns and rows for a bounding box of `width × height`
/// metres holding `n` finite landmarks: side `max(sqrt(w·h/n), max(w, h)/n)`, so that
/// `(w/side + 1)(h/side + 1) <= 3n + 1`. A single cell when the box is a point, overflows, or
/// the side would be too small to invert.
fn grid_shape(width: f64, height: f64, n: usize) -> (f64, usize, usize) {
    const ONE_CELL: (f64, usize, usize) = (1.0, 1, 1);
    if n == 0 || !width.is_finite() || !height.is_finite() {
        return ONE_CELL;
    }
    let nf = n as f64;
    let side = (width * height / nf).sqrt().max(width.max(height) / nf);
    let usable = side > 0.0 && side.is_finite() && (1.0 / side).is_finite();
    if !usable {
        return ONE_CELL;
    }
    let cols = (width / side).floor() + 1.0;
    let rows = (height / side).floor() + 1.0;
    // the bound holds in exact arithmetic; guard the rounding anyway
    if cols * rows > 3.0 * nf + 4.0 {
        return ONE_CELL;
    }
    (side, cols as usize, rows as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::rand_core::{RngCore, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    struct Rng(ChaCha8Rng);

    impl Rng {
        fn new(seed: u64) -> Rng {
            Rng(ChaCha8Rng::seed_from_u64(seed))
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            let u = (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
            lo + (hi - lo) * u
        }
        fn point(&mut self, lo: f64, hi: f64) -> Point {
            Point::new(self.range(lo, hi), self.range(lo, hi))
        }
    }

    fn brute_within(map: &[Point], p: &Point, radius: f64) -> Vec<usize> {
        let r_sq = radius * radius;
        (0..map.len())
            .filter(|&i| radius > 0.0 && (map[i] - p).norm_squared() < r_sq)
            .collect()
    }

    fn brute_nearest(map: &[Point], p: &Point) -> Option<(usize, f64)> {
        if !is_finite(p) {
            return None;
        }
        let mut best: Option<(usize, f64)> = None;
        for (i, l) in map.iter().enumerate() {
            if !is_finite(l) {
                continue;
            }
            let d_sq = (l - p).norm_squared();
            if best.is_none_or(|(_, b)| d_sq < b) {
                best = Some((i, d_sq));
            }
        }
        best.map(|(i, d_sq)| (i, d_sq.sqrt()))
    }

    /// Checks both queries against brute force at `queries` points and radii.
    fn check(map: &[Point], queries: &[Point], radii: &[f64]) {
        let index = LandmarkIndex::new(map);
        let mut out = Neighbours::new();
        for q in queries {
            assert_eq!(index.nearest(q), brute_nearest(map, q), "nearest to {q:?}");
            for &r in radii {
                index.within(q, r, &mut out);
                assert_eq!(
                    out.as_slice(),
                    brute_within(map, q, r),
                    "within {r} of {q:?}"
                );
            }
        }
    }

    const RADII: [f64; 7] = [0.0, 0.05, 0.3, 1.0, 2.5, 7.0, 1e9];

    #[test]
    fn random_maps_equal_brute_force() {
        let mut rng = Rng::new(1);
        for &(n, extent) in &[(12, 8.0), (100, 20.0), (1000, 100.0), (3, 0.5)] {
            let map: Vec<Point> = (0..n).map(|_| rng.point(0.0, extent)).collect();
            // queries inside, around and far outside the grid
            let mut queries: Vec<Point> = (0..200)
                .map(|_| rng.point(-0.5 * extent, 1.5 * extent))
                .collect();
            queries.extend(map.iter().take(20).copied()); // exactly on landmarks
            queries.push(Point::new(1e6, -3e5));
            queries.push(Point::new(-1e9, 0.5 * extent));
            check(&map, &queries, &RADII);
        }
    }

    #[test]
    fn empty_map_finds_nothing() {
        let index = LandmarkIndex::new(&[]);
        assert!(index.is_empty());
        assert_eq!(index.nearest(&Point::new(0.0, 0.0)), None);
        let mut out = Neighbours::new();
        index.within(&Point::new(0.0, 0.0), 1e9, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn one_landmark() {
        let map = [Point::new(2.0, -1.0)];
        let queries = [
            Point::new(2.0, -1.0),
            Point::new(2.5, -1.0),
            Point::new(-100.0, 50.0),
            Point::new(1e12, 1e12),
        ];
        check(&map, &queries, &RADII);
        let index = LandmarkIndex::new(&map);
        assert_eq!(index.grid(), (1, 1));
        assert_eq!(index.nearest(&Point::new(2.0, 2.0)), Some((0, 3.0)));
    }

    /// Coincident landmarks (one cell, ties everywhere: the lowest index wins) and a tight
    /// cluster with one far landmark (the cluster falls into one cell).
    #[test]
    fn all_landmarks_in_one_cell() {
        let mut rng = Rng::new(2);
        let same = vec![Point::new(3.0, 3.0); 40];
        let queries: Vec<Point> = (0..50).map(|_| rng.point(-5.0, 10.0)).collect();
        check(&same, &queries, &RADII);
        assert_eq!(LandmarkIndex::new(&same).nearest(&same[0]), Some((0, 0.0)));

        let mut cluster: Vec<Point> = (0..500).map(|_| rng.point(0.0, 0.01)).collect();
        cluster.push(Point::new(50.0, 50.0));
        let index = LandmarkIndex::new(&cluster);
        let c = index.cell_of(&cluster[0]);
        assert_eq!(
            index.starts[c + 1] - index.starts[c],
            500,
            "the cluster in one cell"
        );
        let mut queries: Vec<Point> = (0..50).map(|_| rng.point(-0.02, 0.03)).collect();
        queries.extend((0..50).map(|_| rng.point(-10.0, 60.0)));
        check(&cluster, &queries, &[0.001, 0.005, 0.02, 1.0, 80.0]);
    }

    /// Landmarks on a line (a zero-height box) and on an exact lattice (distances tie, points
    /// on cell borders).
    #[test]
    fn lines_and_lattices() {
        let mut rng = Rng::new(3);
        let line: Vec<Point> = (0..300)
            .map(|_| Point::new(rng.range(0.0, 30.0), 1.0))
            .collect();
        let queries: Vec<Point> = (0..100).map(|_| rng.point(-5.0, 35.0)).collect();
        check(&line, &queries, &RADII);
        let (nx, ny) = LandmarkIndex::new(&line).grid();
        assert!(nx * ny <= 3 * line.len() + 1);

        let lattice: Vec<Point> = (0..400)
            .map(|i| Point::new((i % 20) as f64 * 0.5, (i / 20) as f64 * 0.5))
            .collect();
        let mut queries: Vec<Point> = (0..100).map(|_| rng.point(-1.0, 11.0)).collect();
        // midpoints between lattice points: exact ties
        queries.extend((0..40).map(|i| Point::new((i % 19) as f64 * 0.5 + 0.25, 2.0)));
        queries.extend((0..40).map(|i| Point::new(1.25, (i % 19) as f64 * 0.5 + 0.25)));
        check(&lattice, &queries, &[0.25, 0.5, 0.75, 1.0, 3.0]);
    }

    /// Non-finite landmarks are never found; non-finite queries and radii find nothing; huge
    /// coordinates do not break the grid.
    #[test]
    fn non_finite_and_extreme_values() {
        let map = [
            Point::new(f64::NAN, 0.0),
            Point::new(1.0, 1.0),
            Point::new(f64::INFINITY, 2.0),
            Point::new(2.0, f64::NEG_INFINITY),
            Point::new(3.0, 1.0),
        ];
        let queries = [
            Point::new(0.0, 0.0),
            Point::new(2.0, 1.0),
            Point::new(f64::NAN, 1.0),
            Point::new(f64::INFINITY, 1.0),
        ];
        let radii = [0.5, 1.5, f64::INFINITY, f64::NAN, -1.0];
        check(&map, &queries, &radii);
        // and in a map too large to be searched whole: through the grid's cells
        let mut large = map.to_vec();
        large.extend((0..2 * SMALL_MAP).map(|i| Point::new(4.0 + i as f64 * 0.7, 0.5)));
        check(&large, &queries, &radii);
        let index = LandmarkIndex::new(&map);
        assert_eq!(index.nearest(&Point::new(2.0, 1.0)), Some((1, 1.0)));

        let huge = [
            Point::new(-1e300, -1e300),
            Point::new(1e300, 1e300),
            Point::new(0.0, 0.0),
        ];
        check(
            &huge,
            &[Point::new(1.0, 1.0), Point::new(1e300, 0.0)],
            &RADII,
        );
        let nan_only = [Point::new(f64::NAN, f64::NAN)];
        check(&nan_only, &[Point::new(0.0, 0.0)], &RADII);
    }

    /// The grid keeps about one landmark per cell, so a query costs the same on a large map:
    /// timed (printed, not asserted) on 12 and 10,000 landmarks at the same density.
    #[test]
    fn query_cost_does_not_grow_with_the_map() {
        let mut rng = Rng::new(4);
        for &(n, side) in &[(12usize, 8.0f64), (10_000, 231.0)] {
            let map: Vec<Point> = (0..n).map(|_| rng.point(0.0, side)).collect();
            let index = LandmarkIndex::new(&map);
            let (nx, ny) = index.grid();
            assert!(nx * ny <= 3 * n + 1);
            let queries: Vec<Point> = (0..20_000).map(|_| rng.point(0.0, side)).collect();
            let mut out = Neighbours::new();
            let mut found = 0usize;
            let start = std::time::Instant::now();
            for q in &queries {
                index.within(q, 0.3, &mut out);
                found += out.len();
                found += index.nearest(q).map_or(0, |(i, _)| i & 1);
            }
            let per_query = start.elapsed() / queries.len() as u32;
            println!(
                "index: {n} landmarks, {nx}x{ny} cells of {:.2} m: {per_query:?} per \
                 within+nearest query ({found})",
                index.cell_size()
            );
        }
    }
}
