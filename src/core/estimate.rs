//! The closed-form 2-D similarity (or rigid) transform between paired points.
//!
//! Centroids first; then, on the centred points, the scale from the ratio of the squared
//! lengths, the rotation from the normalised cos/sin sums, and the translation from the
//! centroids. With the scale fixed to 1 it is the least-squares rigid motion.

use crate::core::geometry::{Point, Pose2};
use nalgebra::Vector2;

/// `p ↦ scale · R(cos, sin) · p + (tx, ty)`: maps detections (as placed by the predicted pose)
/// onto the landmarks they were paired with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    pub scale: f64,
    pub cos: f64,
    pub sin: f64,
    pub tx: f64,
    pub ty: f64,
}

/// Why no transform came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoTransform {
    /// Fewer than two pairs.
    TooFewPairs,
    /// All points (on either side) coincide, or the rotation is undetermined.
    Degenerate,
}

/// Squared spread below which a point set counts as a single point (1 µm² in m²).
const MIN_SPREAD_SQ: f64 = 1e-12;

impl Similarity {
    pub const IDENTITY: Similarity = Similarity {
        scale: 1.0,
        cos: 1.0,
        sin: 0.0,
        tx: 0.0,
        ty: 0.0,
    };

    /// The rotation angle, radians.
    pub fn angle(&self) -> f64 {
        self.sin.atan2(self.cos)
    }

    pub fn apply(&self, p: &Point) -> Point {
        Point::new(
            self.scale * (self.cos * p.x - self.sin * p.y) + self.tx,
            self.scale * (self.sin * p.x + self.cos * p.y) + self.ty,
        )
    }

    /// Corrects a pose the lecture's way: the position is transformed, the rotation angle is
    /// added to the heading. The result is rigid whatever the scale.
    pub fn correct(&self, map_from_sensor: &Pose2) -> Pose2 {
        let p = self.apply(&Point::from(map_from_sensor.translation.vector));
        let heading = map_from_sensor.rotation.angle() + self.angle();
        crate::core::geometry::pose(p.x, p.y, heading)
    }

    /// Root mean square of `|T(left_i) - right_i|`.
    pub fn residual_rms(&self, left: &[Point], right: &[Point]) -> f64 {
        if left.is_empty() {
            return 0.0;
        }
        let ssq: f64 = left
            .iter()
            .zip(right)
            .map(|(l, r)| (self.apply(l) - r).norm_squared())
            .sum();
        (ssq / left.len() as f64).sqrt()
    }
}

fn centroid(points: &[Point]) -> Vector2<f64> {
    let sum: Vector2<f64> = points.iter().map(|p| p.coords).sum();
    sum / points.len() as f64
}

/// Estimates the transform taking `left[i]` onto `right[i]`; `fix_scale` gives the rigid case.
#[inline(always)]
pub fn estimate(
    left: &[Point],
    right: &[Point],
    fix_scale: bool,
) -> Result<Similarity, NoTransform> {
    assert_eq!(left.len(), right.len(), "estimate needs paired points");
    if left.len() < 2 {
        return Err(NoTransform::TooFewPairs);
    }
    let lc = centroid(left);
    let rc = centroid(right);
    let (mut cs, mut ss, mut rr, mut ll) = (0.0, 0.0, 0.0, 0.0);
    for (l, r) in left.iter().zip(right) {
        let l = l.coords - lc;
        let r = r.coords - rc;
        cs += r.x * l.x + r.y * l.y;
        ss += -r.x * l.y + r.y * l.x;
        rr += r.norm_squared();
        ll += l.norm_squared();
    }
    if ll < MIN_SPREAD_SQ || rr < MIN_SPREAD_SQ {
        return Err(NoTransform::Degenerate);
    }
    let scale = if fix_scale { 1.0 } else { (rr / ll).sqrt() };
    let norm = (cs * cs + ss * ss).sqrt();
    if norm == 0.0 {
        return Err(NoTransform::Degenerate);
    }
    let (cos, sin) = (cs / norm, ss / norm);
    let tx = rc.x - scale * (cos * lc.x - sin * lc.y);
    let ty = rc.y - scale * (sin * lc.x + cos * lc.y);
    Ok(Similarity {
        scale,
        cos,
        sin,
        tx,
        ty,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points() -> Vec<Point> {
        vec![
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.2),
            Point::new(-0.3, 2.0),
            Point::new(0.5, -1.0),
        ]
    }

    #[test]
    fn recovers_a_similarity() {
        let truth = Similarity {
            scale: 1.3,
            cos: 0.6f64.cos(),
            sin: 0.6f64.sin(),
            tx: 2.0,
            ty: -1.0,
        };
        let left = points();
        let right: Vec<Point> = left.iter().map(|p| truth.apply(p)).collect();
        let est = estimate(&left, &right, false).unwrap();
        for (a, b) in [
            (est.scale, 1.3),
            (est.angle(), 0.6),
            (est.tx, 2.0),
            (est.ty, -1.0),
        ] {
            assert!((a - b).abs() < 1e-12, "{est:?}");
        }
        assert!(est.residual_rms(&left, &right) < 1e-12);
    }

    #[test]
    fn rigid_keeps_scale_one() {
        let truth = Similarity {
            scale: 1.0,
            cos: (-0.5f64).cos(),
            sin: (-0.5f64).sin(),
            tx: 0.1,
            ty: 0.2,
        };
        let left = points();
        let right: Vec<Point> = left.iter().map(|p| truth.apply(p)).collect();
        let est = estimate(&left, &right, true).unwrap();
        assert_eq!(est.scale, 1.0);
        assert!((est.angle() + 0.5).abs() < 1e-12);
        assert!((est.tx - 0.1).abs() < 1e-12 && (est.ty - 0.2).abs() < 1e-12);
    }

    #[test]
    fn too_few_and_degenerate() {
        let p = Point::new(1.0, 1.0);
        assert_eq!(estimate(&[p], &[p], true), Err(NoTransform::TooFewPairs));
        assert_eq!(
            estimate(&[p, p], &[p, Point::new(2.0, 2.0)], true),
            Err(NoTransform::Degenerate)
        );
    }

    #[test]
    fn correction_moves_position_and_turns_heading() {
        let t = Similarity {
            scale: 1.0,
            cos: 0.0,
            sin: 1.0,
            tx: 1.0,
            ty: 0.0,
        };
        let corrected = t.correct(&crate::core::geometry::pose(1.0, 0.0, 0.25));
        assert!((corrected.translation.x - 1.0).abs() < 1e-12);
        assert!((corrected.translation.y - 1.0).abs() < 1e-12);
        assert!((corrected.rotation.angle() - (0.25 + std::f64::consts::FRAC_PI_2)).abs() < 1e-12);
    }
}
