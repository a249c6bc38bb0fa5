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
#[inline(always)]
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

    fn p(detection: usize, landmark: usize) -> Pair {
        Pair {
            detection,
            landmark,
        }
    }

    /// The boundary off the axes, at a distance whose square is exact in binary (0.625² =
    /// 0.390625 = 0.375² + 0.5²): exactly at the radius is out, the next float below it in.
    #[test]
    fn exactly_at_the_radius_is_out_just_inside_is_in() {
        let landmarks = [Point::new(1.0, 1.0)];
        let at = [Point::new(1.375, 1.5)];
        assert!(pair(&at, &landmarks, 0.625).is_empty(), "at the radius");
        // a radius just above the distance pairs it, one just below does not
        assert_eq!(pair(&at, &landmarks, 0.625 + 1e-9).as_slice(), [p(0, 0)]);
        assert!(pair(&at, &landmarks, 0.625 - 1e-9).is_empty());
        // a detection moved a hair inwards pairs at the same radius
        let inside = [Point::new(1.375 - 1e-9, 1.5 - 1e-9)];
        assert_eq!(pair(&inside, &landmarks, 0.625).as_slice(), [p(0, 0)]);
        // and a hair outwards does not
        let outside = [Point::new(1.375 + 1e-9, 1.5 + 1e-9)];
        assert!(pair(&outside, &landmarks, 0.625).is_empty());
    }

    /// A radius of 0 pairs nothing, not even a detection on a landmark.
    #[test]
    fn zero_radius_pairs_nothing() {
        let landmarks = [Point::new(2.0, 3.0)];
        assert!(pair(&[Point::new(2.0, 3.0)], &landmarks, 0.0).is_empty());
    }

    /// The closest landmark wins wherever it is listed, not the first or last one within the
    /// radius.
    #[test]
    fn the_closest_landmark_within_the_radius_wins_wherever_it_is_listed() {
        let detection = [Point::new(0.0, 0.0)];
        let near = Point::new(0.1, 0.0);
        let far = Point::new(0.0, -0.3);
        let farther = Point::new(-0.35, 0.0);
        // closest listed last, in the middle, first
        assert_eq!(
            pair(&detection, &[far, farther, near], 0.4).as_slice(),
            [p(0, 2)]
        );
        assert_eq!(
            pair(&detection, &[farther, near, far], 0.4).as_slice(),
            [p(0, 1)]
        );
        assert_eq!(
            pair(&detection, &[near, far, farther], 0.4).as_slice(),
            [p(0, 0)]
        );
        // a landmark outside the radius never wins, wherever it is listed
        let out = Point::new(0.5, 0.0);
        assert_eq!(pair(&detection, &[out, far], 0.4).as_slice(), [p(0, 1)]);
        assert_eq!(pair(&detection, &[far, out], 0.4).as_slice(), [p(0, 0)]);
    }

    /// Two landmarks at exactly the same distance: the one listed first wins, in either order
    /// of the list (the distances are exact: 0.25 on each side).
    #[test]
    fn a_tie_goes_to_the_landmark_listed_first() {
        let detection = [Point::new(1.0, 1.0)];
        let left = Point::new(0.75, 1.0);
        let right = Point::new(1.25, 1.0);
        assert_eq!(pair(&detection, &[left, right], 0.4).as_slice(), [p(0, 0)]);
        assert_eq!(pair(&detection, &[right, left], 0.4).as_slice(), [p(0, 0)]);
        // a third, farther one listed first does not change it
        let far = Point::new(1.0, 1.375);
        assert_eq!(
            pair(&detection, &[far, right, left], 0.4).as_slice(),
            [p(0, 1)]
        );
    }

    /// Several detections near one landmark all pair with it (as in the lecture), each
    /// independently, in the order of the detections; one that is out of range is left out
    /// without shifting the indices of the others.
    #[test]
    fn several_detections_pair_with_one_landmark_in_detection_order() {
        let landmarks = [Point::new(0.0, 0.0), Point::new(3.0, 0.0)];
        let detections = [
            Point::new(0.2, 0.0),
            Point::new(-0.1, 0.1),
            Point::new(1.5, 0.0), // between: out of range of both
            Point::new(0.0, -0.3),
            Point::new(2.9, 0.0),
        ];
        assert_eq!(
            pair(&detections, &landmarks, 0.4).as_slice(),
            [p(0, 0), p(1, 0), p(3, 0), p(4, 1)]
        );
        assert!(pair(&detections, &[], 0.4).is_empty());
        assert!(pair(&[], &landmarks, 0.4).is_empty());
    }
}
