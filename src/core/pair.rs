//! Pairing detections with the landmark map: each detection goes with its closest landmark when
//! that is nearer than a maximum distance.

use crate::core::geometry::Point;

/// A detection paired with a landmark, by index into the two lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pair {
    pub detection: usize,
    pub landmark: usize,
}

/// The pairs of one scan: on the stack up to 16.
pub type Pairs = smallvec::SmallVec<[Pair; 16]>;

/// Pairs each detection (map frame) with the closest landmark strictly within `max_distance`.
/// Ties go to the landmark listed first. Several detections may pair with one landmark, as in
/// the lecture.
pub fn pair(cyl_map: &[Point], landmarks_map: &[Point], max_distance: f64) -> Pairs {
    let max_sq = max_distance * max_distance;
    let mut pairs = Pairs::new();
    for (detection, c) in cyl_map.iter().enumerate() {
        let mut best: Option<(usize, f64)> = None;
        for (landmark, l) in landmarks_map.iter().enumerate() {
            let d_sq = (c - l).norm_squared();
            if d_sq < max_sq && best.is_none_or(|(_, b)| d_sq < b) {
                best = Some((landmark, d_sq));
            }
        }
        if let Some((landmark, _)) = best {
            pairs.push(Pair {
                detection,
                landmark,
            });
        }
    }
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_within_radius() {
        let landmarks = [
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(5.0, 5.0),
        ];
        let detections = [
            Point::new(0.9, 0.1),
            Point::new(3.0, 3.0),
            Point::new(0.1, 0.0),
        ];
        let pairs = pair(&detections, &landmarks, 0.4);
        assert_eq!(
            pairs.as_slice(),
            [
                Pair {
                    detection: 0,
                    landmark: 1
                },
                Pair {
                    detection: 2,
                    landmark: 0
                }
            ]
        );
    }

    #[test]
    fn radius_is_strict() {
        let landmarks = [Point::new(0.0, 0.0)];
        assert!(pair(&[Point::new(0.5, 0.0)], &landmarks, 0.5).is_empty());
        assert_eq!(pair(&[Point::new(0.4999, 0.0)], &landmarks, 0.5).len(), 1);
    }
}
