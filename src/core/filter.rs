//! An extended Kalman filter over the planar pose (x, y, heading) of the odometry's child frame
//! in the map: the odometry increments are the motion, with noise that grows with the distance
//! driven and the angle turned; landmark observations (a detection's position in the child
//! frame, paired with a landmark of the map) are the measurements.
//!
//! The update is the iterated form (Gauss–Newton on the posterior, as in Bell & Cathey's
//! iterated EKF): the measurement model is re-linearised at each iterate, so a prediction that
//! is off by a few centimetres and a degree is corrected in one step without the bias of a
//! single linearisation. Everything is 3×3: the information form sums one 3×3 term per
//! landmark instead of inverting a 2n×2n innovation matrix.

use crate::core::geometry::{angle_of, rotation, wrap, yaw, Point, Pose2};
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Vector2, Vector3};

/// The state: the mean pose and its covariance (x, y, heading; m², m·rad, rad²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Belief {
    /// Read freely; changed only through the methods, which keep the heading with it.
    pub mean: Pose2,
    pub cov: Matrix3<f64>,
    /// The mean's heading, wrapped into (−π, π]: kept beside the rotation, so that the vector
    /// form (x, y, heading) the update and the smoother work in costs no `atan2`.
    heading: f64,
}

/// How the odometry errs, per increment between two scans.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionNoise {
    /// Standard deviation of the travelled distance, along the motion, as a fraction of the
    /// distance (0.02 = 2 %). Across the motion the error follows from the heading's: the
    /// heading's error half way through the step, carried over the distance.
    pub distance: f64,
    /// Standard deviation of the heading change as a fraction of the angle turned, rad/rad.
    pub turn: f64,
    /// Standard deviation of the heading change per metre driven, rad/m (the drift of a
    /// differential drive whose wheels are not quite equal).
    pub heading_per_metre: f64,
}

impl Default for MotionNoise {
    fn default() -> Self {
        MotionNoise {
            distance: 0.02,
            turn: 0.1,
            heading_per_metre: 0.1,
        }
    }
}

/// How a detection's position (in the child frame) errs: `base + per_metre · range`, metres,
/// the same in every direction; the range is the detection's from the scanner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementNoise {
    pub base: f64,
    pub per_metre: f64,
}

impl Default for MeasurementNoise {
    fn default() -> Self {
        MeasurementNoise {
            base: 0.02,
            per_metre: 0.01,
        }
    }
}

impl MeasurementNoise {
    /// The variance of a detection at `range` metres from the scanner.
    pub fn variance(&self, range: f64) -> f64 {
        let s = self.base + self.per_metre * range;
        s * s
    }
}

/// A landmark observation: the detection in the child frame and its landmark in the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub detection_child: Point,
    pub landmark_map: Point,
    /// Variance of the detection per axis, m².
    pub variance: f64,
    /// 1 / `variance`: the weight in the normal equations, divided once, not at each of the
    /// iterated update's steps.
    weight: f64,
}

impl Observation {
    pub fn new(detection_child: Point, landmark_map: Point, variance: f64) -> Observation {
        Observation {
            detection_child,
            landmark_map,
            variance,
            weight: 1.0 / variance,
        }
    }
}

/// (x, y, heading) of a pose.
pub fn vector_of(p: &Pose2) -> Vector3<f64> {
    Vector3::new(p.translation.x, p.translation.y, yaw(p))
}

/// `a − b` with the heading difference wrapped.
pub fn difference(a: &Pose2, b: &Pose2) -> Vector3<f64> {
    let d = vector_of(a) - vector_of(b);
    Vector3::new(d.x, d.y, wrap(d.z))
}

impl Belief {
    /// The belief of mean `mean` and covariance `cov`.
    pub fn new(mean: Pose2, cov: Matrix3<f64>) -> Belief {
        Belief {
            mean,
            cov,
            heading: yaw(&mean),
        }
    }

    /// The belief of mean (x, y, heading) `v`, near this one's, and covariance `cov`: its
    /// rotation is this one's turned by the difference of the headings (see [`rotation`]).
    pub fn moved_to(&self, v: &Vector3<f64>, cov: Matrix3<f64>) -> Belief {
        let turn = rotation(wrap(v.z - self.heading));
        Belief {
            mean: Pose2::from_parts(Vector2::new(v.x, v.y).into(), self.mean.rotation * turn),
            cov,
            heading: wrap(v.z),
        }
    }

    /// The mean as (x, y, heading), the heading in (−π, π].
    pub fn vector(&self) -> Vector3<f64> {
        Vector3::new(
            self.mean.translation.x,
            self.mean.translation.y,
            self.heading,
        )
    }

    /// Moves the belief by the odometry increment `step` (the pose of the new child frame in
    /// the old one): mean ⊕ step, covariance F P Fᵀ + G Q Gᵀ. Returns F, the motion's
    /// Jacobian (for the smoother).
    #[inline(always)]
    pub fn predict(&mut self, step: &Pose2, noise: &MotionNoise) -> Matrix3<f64> {
        let (s, c) = sin_cos(&self.mean);
        let (dx, dy) = (step.translation.x, step.translation.y);
        let f = Matrix3::new(
            1.0,
            0.0,
            -s * dx - c * dy,
            0.0,
            1.0,
            c * dx - s * dy,
            0.0,
            0.0,
            1.0,
        );
        // not hypot: an odometry step neither overflows nor underflows
        let d = (dx * dx + dy * dy).sqrt();
        let step_yaw = angle_of(&step.rotation);
        let turn = step_yaw.abs();
        let sd = noise.distance * d;
        let sth = noise.turn * turn + noise.heading_per_metre * d;
        // the lateral error is the heading's error half way through the step carried over the
        // distance: a wheeled robot does not slide sideways, it drives on a wrong heading
        let half = d / 2.0;
        let vth = sth * sth;
        // Q in the frame of the step: along (q00), across (q11) and the heading (q22), the
        // across error correlated with the heading's (q12)
        let (q00, q11, q12, q22) = (sd * sd, half * half * vth, half * vth, vth);
        self.mean *= step;
        self.heading = wrap(self.heading + step_yaw);
        // F P Fᵀ + G Q Gᵀ written out: F is the identity but for its last column (a, b, 1),
        // G the rotation by the heading, P symmetric; so the result is symmetric to the bit
        let (a, b) = (f[(0, 2)], f[(1, 2)]);
        let p = &self.cov;
        let (p02, p12, p22) = (p[(0, 2)], p[(1, 2)], p[(2, 2)]);
        let (r02, r12) = (p02 + a * p22, p12 + b * p22);
        let (cc, ss, cs) = (c * c, s * s, c * s);
        let m00 = p[(0, 0)] + a * p02 + a * r02 + (cc * q00 + ss * q11);
        let m11 = p[(1, 1)] + b * p12 + b * r12 + (ss * q00 + cc * q11);
        let m01 = p[(0, 1)] + a * p12 + b * r02 + cs * (q00 - q11);
        let m02 = r02 - s * q12;
        let m12 = r12 + c * q12;
        let m22 = p22 + q22;
        self.cov = Matrix3::new(m00, m01, m02, m01, m11, m12, m02, m12, m22);
        f
    }

    /// Where `detection_child` lands in the map, and the covariance of that position (the
    /// pose's uncertainty carried through, plus the detection's own).
    #[inline(always)]
    pub fn place(&self, detection_child: &Point, variance: f64) -> (Point, Matrix2<f64>) {
        let q = self.mean * detection_child;
        let (s, c) = sin_cos(&self.mean);
        let (px, py) = (detection_child.x, detection_child.y);
        // ∂q/∂(x, y, θ) is [[1, 0, a], [0, 1, b]]: J P Jᵀ in a few products (P is symmetric)
        let (a, b) = (-s * px - c * py, c * px - s * py);
        let p = &self.cov;
        let (p02, p12, p22) = (p[(0, 2)], p[(1, 2)], p[(2, 2)]);
        let s00 = p[(0, 0)] + a * (2.0 * p02 + a * p22) + variance;
        let s11 = p[(1, 1)] + b * (2.0 * p12 + b * p22) + variance;
        let s01 = p[(0, 1)] + a * p12 + b * (p02 + a * p22);
        (q, Matrix2::new(s00, s01, s01, s11))
    }

    /// The squared Mahalanobis distance of `pose` from the mean, in (x, y, heading); infinite
    /// when the covariance has no inverse.
    pub fn pose_distance_sq(&self, pose: &Pose2) -> f64 {
        let d = difference(pose, &self.mean);
        inverse_symmetric(&self.cov).map_or(f64::INFINITY, |i| (d.transpose() * i * d)[(0, 0)])
    }

    /// The squared Mahalanobis distance of `landmark_map` from where the detection lands.
    pub fn mahalanobis_sq(&self, o: &Observation) -> f64 {
        let (q, s) = self.place(&o.detection_child, o.variance);
        Gate::of(q, &s).map_or(f64::INFINITY, |g| g.distance_sq(&o.landmark_map))
    }

    /// Fuses the observations (iterated EKF, from the prior's mean). Returns the normalised
    /// innovation squared of the result (the posterior's Σ residualᵀ R⁻¹ residual + its
    /// distance from the prior), whose expectation is about 2n for n consistent observations.
    pub fn update(&mut self, observations: &[Observation]) -> f64 {
        self.update_with_residuals(observations, &mut Vec::new())
    }

    /// [`Self::update`], which also gives each observation's residual at the posterior,
    /// normalised by its variance (`residuals`, cleared first; at the prior's mean when the
    /// update failed, which leaves the belief as it was and returns infinity).
    #[inline(always)]
    pub fn update_with_residuals(
        &mut self,
        observations: &[Observation],
        residuals: &mut Vec<f64>,
    ) -> f64 {
        residuals.clear();
        let residuals_at = |x: &Pose2, residuals: &mut Vec<f64>| {
            residuals.extend(observations.iter().map(|o| {
                let (h, _) = predict_detection(x, &o.landmark_map);
                (o.detection_child.coords - h).norm_squared() / o.variance
            }));
        };
        if observations.is_empty() {
            return 0.0;
        }
        let Some(prior_info) = inverse_symmetric(&self.cov) else {
            residuals_at(&self.mean, residuals);
            return f64::INFINITY;
        };
        // the iterate as a vector and as a pose, the prior as a vector: one sin_cos per
        // iteration and no atan2
        let prior = self.vector();
        let mut x = self.mean;
        let mut xv = prior;
        // the covariance is the inverse of the last iteration's information matrix
        let mut cov = self.cov;
        for _ in 0..ITERATIONS {
            let (a, b) = normal_equations(&x, &from_prior(&prior, &xv), &prior_info, observations);
            let Some(a_inv) = inverse_symmetric(&a) else {
                residuals_at(&self.mean, residuals);
                return f64::INFINITY;
            };
            let dx = a_inv * b;
            xv += dx;
            // the rotation turned by the (small) correction, no sin_cos of the whole heading
            x = Pose2::from_parts(Vector2::new(xv.x, xv.y).into(), x.rotation * rotation(dx.z));
            cov = a_inv;
            if dx.norm_squared() < CONVERGED {
                break;
            }
        }
        let to_prior = from_prior(&prior, &xv);
        let mut cost = (to_prior.transpose() * prior_info * to_prior)[(0, 0)];
        residuals_at(&x, residuals);
        cost += residuals.iter().sum::<f64>();
        x.rotation.renormalize_fast();
        self.mean = x;
        self.heading = wrap(xv.z);
        self.cov = cov;
        cost
    }
}

/// The inverse of a symmetric 3×3 matrix (of its upper triangle), by its cofactors: symmetric to
/// the bit, in fewer products than a general inverse. `None` when it is singular.
pub fn inverse_symmetric(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let (a, b, c) = (m[(0, 0)], m[(0, 1)], m[(0, 2)]);
    let (d, e, f) = (m[(1, 1)], m[(1, 2)], m[(2, 2)]);
    let (c00, c01, c02) = (d * f - e * e, c * e - b * f, b * e - c * d);
    let det = a * c00 + b * c01 + c * c02;
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let (c11, c12, c22) = (a * f - c * c, b * c - a * e, a * d - b * b);
    let (i00, i01, i02) = (c00 * inv, c01 * inv, c02 * inv);
    let (i11, i12, i22) = (c11 * inv, c12 * inv, c22 * inv);
    Some(Matrix3::new(i00, i01, i02, i01, i11, i12, i02, i12, i22))
}

/// Where a detection lands in the map and the inverse of that position's covariance: the
/// squared Mahalanobis distances of landmarks from it, without a general matrix inverse.
#[derive(Debug, Clone, Copy)]
pub struct Gate {
    /// Where the detection lands.
    pub at: Point,
    /// The covariance S (symmetric: s00, s01, s11) and 1 / det S.
    s: (f64, f64, f64),
    inv_det: f64,
}

impl Gate {
    /// The gate of a position `at` with covariance `s`; `None` when `s` is not positive
    /// definite or not finite (a covariance's diagonal is positive, so a determinant that is
    /// not tells it).
    pub fn of(at: Point, s: &Matrix2<f64>) -> Option<Gate> {
        let (s00, s01, s11) = (s[(0, 0)], s[(0, 1)], s[(1, 1)]);
        let det = s00 * s11 - s01 * s01;
        // false for NaN too; two comparisons, no test of the bits
        ((det > 0.0) & (det < f64::INFINITY)).then(|| Gate {
            at,
            s: (s00, s01, s11),
            inv_det: 1.0 / det,
        })
    }

    /// The squared Mahalanobis distance of `p`: νᵀ S⁻¹ ν with ν = p − at.
    pub fn distance_sq(&self, p: &Point) -> f64 {
        let (s00, s01, s11) = self.s;
        let nu = p - self.at;
        (s11 * nu.x * nu.x - 2.0 * s01 * nu.x * nu.y + s00 * nu.y * nu.y) * self.inv_det
    }

    /// The trace of S: the sum of its two eigenvalues (both positive), so at least the
    /// variance along the gate ellipse's long axis.
    pub fn trace(&self) -> f64 {
        self.s.0 + self.s.2
    }
}

/// The sine and cosine of the pose's heading, read from its rotation (no `atan2` and `sin_cos`
/// in the inner loops).
fn sin_cos(x: &Pose2) -> (f64, f64) {
    (x.rotation.im, x.rotation.re)
}

/// Iterations of the iterated update, at most.
const ITERATIONS: usize = 4;

/// The iterated update stops after a step whose square is below this: Gauss–Newton on this
/// model converges quadratically (the residuals are small next to the landmarks' distances),
/// the step after a step dx being about |dx|² (0.2–0.4 |dx|² on the `robust_step` bench's
/// drive), so the next one would be shorter than 40 µm and 40 µrad together, far below any
/// detection's noise (the clean simulated log's error moves by under a micrometre RMS against
/// a tenth of this bound). A correction of up to a centimetre takes one linearisation; one of
/// several centimetres or a degree is linearised again.
const CONVERGED: f64 = 1e-4;

/// Detection predicted in the child frame by pose `x` for `landmark`, and its Jacobian with
/// respect to (x, y, θ).
fn predict_detection(x: &Pose2, landmark: &Point) -> (Vector2<f64>, Matrix2x3<f64>) {
    let (s, c) = sin_cos(x);
    let d = landmark - Point::from(x.translation.vector);
    // Rᵀ d
    let h = Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y);
    let j = Matrix2x3::new(-c, -s, -s * d.x + c * d.y, s, -c, -c * d.x - s * d.y);
    (h, j)
}

/// prior − x as vectors, the heading wrapped.
fn from_prior(prior: &Vector3<f64>, x: &Vector3<f64>) -> Vector3<f64> {
    let d = prior - x;
    Vector3::new(d.x, d.y, wrap(d.z))
}

/// The Gauss–Newton system at `x` (`to_prior`: prior − x): A = P⁻¹ + Σ Hᵀ R⁻¹ H,
/// b = P⁻¹ (prior − x) + Σ Hᵀ R⁻¹ ν.
#[inline(always)]
fn normal_equations(
    x: &Pose2,
    to_prior: &Vector3<f64>,
    prior_info: &Matrix3<f64>,
    observations: &[Observation],
) -> (Matrix3<f64>, Vector3<f64>) {
    // H = [[-c, -s, p], [s, -c, q]] (`predict_detection`, d = landmark − position), whose
    // HᵀH is [[1, 0, −d.y], [0, 1, d.x], [−d.y, d.x, |d|²]]: a few products per observation
    // instead of a general 3×2 by 2×3 one
    let (s, c) = sin_cos(x);
    let (mut sw, mut sx, mut sy, mut sdd) = (0.0, 0.0, 0.0, 0.0);
    let mut b = prior_info * to_prior;
    for o in observations {
        let d = o.landmark_map - Point::from(x.translation.vector);
        let h = Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y);
        let w = o.weight;
        let nu = (o.detection_child.coords - h) * w;
        sw += w;
        sx -= d.y * w;
        sy += d.x * w;
        sdd += d.norm_squared() * w;
        // Hᵀ ν w, with p = h.y and q = −h.x
        b.x += -c * nu.x + s * nu.y;
        b.y += -s * nu.x - c * nu.y;
        b.z += h.y * nu.x - h.x * nu.y;
    }
    let a = prior_info + Matrix3::new(sw, 0.0, sx, 0.0, sw, sy, sx, sy, sdd);
    (a, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::geometry::pose;

    fn landmarks() -> Vec<Point> {
        vec![
            Point::new(1.0, 1.0),
            Point::new(3.0, 0.5),
            Point::new(2.0, 3.0),
            Point::new(0.0, 2.5),
        ]
    }

    fn observe(truth: &Pose2) -> Vec<Observation> {
        landmarks()
            .iter()
            .map(|l| Observation::new(truth.inverse() * l, *l, 0.02 * 0.02))
            .collect()
    }

    #[test]
    fn the_jacobian_of_a_detection_matches_finite_differences() {
        let x = pose(1.0, 2.0, 0.7);
        let l = Point::new(3.0, -1.0);
        let (h, j) = predict_detection(&x, &l);
        let e = 1e-6;
        for k in 0..3 {
            let mut v = vector_of(&x);
            v[k] += e;
            let (h2, _) = predict_detection(&pose(v.x, v.y, v.z), &l);
            let numeric = (h2 - h) / e;
            for r in 0..2 {
                assert!((numeric[r] - j[(r, k)]).abs() < 1e-5, "∂h{r}/∂x{k}");
            }
        }
    }

    #[test]
    fn the_symmetric_inverse_is_the_general_one_and_symmetric() {
        let m = Matrix3::new(2.0, 0.3, -0.1, 0.3, 1.5, 0.2, -0.1, 0.2, 0.8);
        let i = inverse_symmetric(&m).expect("regular");
        assert!((i - m.try_inverse().unwrap()).abs().max() < 1e-15);
        assert!((m * i - Matrix3::identity()).abs().max() < 1e-15);
        assert_eq!(i, i.transpose(), "symmetric to the bit");
        let singular = Matrix3::new(1.0, 2.0, 0.0, 2.0, 4.0, 0.0, 0.0, 0.0, 1.0);
        assert!(inverse_symmetric(&singular).is_none());
    }

    #[test]
    fn the_predicted_covariance_is_the_general_product() {
        // F P Fᵀ + G Q Gᵀ by nalgebra's general products, against predict's written-out form
        let cov = Matrix3::new(4e-4, 1e-5, 2e-5, 1e-5, 3e-4, -3e-5, 2e-5, -3e-5, 9e-4);
        let noise = MotionNoise::default();
        for (yaw, step) in [
            (0.7, pose(0.03, 0.002, 0.004)),
            (-2.9, pose(-0.02, 0.01, -0.2)),
            (3.1, pose(0.5, -0.3, 1.0)),
        ] {
            let mut b = Belief::new(pose(1.0, 2.0, yaw), cov);
            let f = b.predict(&step, &noise);
            let (s, c) = yaw.sin_cos();
            let g = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
            let d = step.translation.vector.norm();
            let sth = noise.turn * step.rotation.angle().abs() + noise.heading_per_metre * d;
            let (sd, half, vth) = (noise.distance * d, d / 2.0, sth * sth);
            let q = Matrix3::new(
                sd * sd,
                0.0,
                0.0,
                0.0,
                half * half * vth,
                half * vth,
                0.0,
                half * vth,
                vth,
            );
            let general = f * cov * f.transpose() + g * q * g.transpose();
            for k in 0..9 {
                let (got, want) = (b.cov[k], general[k]);
                assert!(
                    (got - want).abs() <= 1e-15 * want.abs().max(1e-6),
                    "{k}: {got} {want}"
                );
            }
            assert_eq!(b.cov, b.cov.transpose());
        }
    }

    #[test]
    fn a_placed_detections_covariance_is_the_jacobians_product() {
        let cov = Matrix3::new(4e-4, 1e-5, 2e-5, 1e-5, 3e-4, -3e-5, 2e-5, -3e-5, 9e-4);
        let b = Belief::new(pose(1.0, 2.0, 0.7), cov);
        let d = Point::new(3.0, -1.5);
        let (q, s) = b.place(&d, 0.02 * 0.02);
        assert_eq!(q, b.mean * d);
        let (sn, cs) = (0.7f64.sin(), 0.7f64.cos());
        let j = Matrix2x3::new(
            1.0,
            0.0,
            -sn * d.x - cs * d.y,
            0.0,
            1.0,
            cs * d.x - sn * d.y,
        );
        let expected = j * cov * j.transpose() + Matrix2::identity() * (0.02 * 0.02);
        assert!((s - expected).norm() < 1e-15, "{s} against {expected}");
        assert_eq!(s[(0, 1)], s[(1, 0)]);
    }

    #[test]
    fn the_normal_equations_summed_by_hand_equal_the_jacobians_product() {
        let x = pose(1.0, 2.0, 0.7);
        let to_prior = Vector3::new(0.01, -0.02, 0.003);
        let prior_info = Matrix3::new(400.0, 10.0, 1.0, 10.0, 300.0, 2.0, 1.0, 2.0, 900.0);
        let obs: Vec<Observation> = [(3.0, -1.0), (-2.0, 4.0), (0.5, 0.2)]
            .iter()
            .enumerate()
            .map(|(k, &(lx, ly))| {
                Observation::new(
                    Point::new(0.3 * k as f64, 1.0 - 0.2 * k as f64),
                    Point::new(lx, ly),
                    0.02 + 0.01 * k as f64,
                )
            })
            .collect();
        let (a, b) = normal_equations(&x, &to_prior, &prior_info, &obs);
        let (mut a_ref, mut b_ref) = (prior_info, prior_info * to_prior);
        for o in &obs {
            let (h, j) = predict_detection(&x, &o.landmark_map);
            a_ref += j.transpose() * j / o.variance;
            b_ref += j.transpose() * (o.detection_child.coords - h) / o.variance;
        }
        assert!((a - a_ref).norm() < 1e-9 * a_ref.norm(), "{a} {a_ref}");
        assert!((b - b_ref).norm() < 1e-9 * b_ref.norm(), "{b} {b_ref}");
    }

    #[test]
    fn the_prediction_grows_the_covariance_with_distance_and_turn() {
        let mut b = Belief::new(pose(0.0, 0.0, 0.0), Matrix3::zeros());
        let noise = MotionNoise::default();
        b.predict(&pose(0.0, 0.0, 0.0), &noise);
        assert_eq!(b.cov, Matrix3::zeros(), "standing still adds nothing");
        b.predict(&pose(1.0, 0.0, 0.0), &noise);
        assert!((b.cov[(0, 0)] - noise.distance.powi(2)).abs() < 1e-12);
        let heading = noise.heading_per_metre.powi(2);
        assert!((b.cov[(2, 2)] - heading).abs() < 1e-12);
        // across the motion: the heading's error half way, over the metre, and correlated
        assert!((b.cov[(1, 1)] - 0.25 * heading).abs() < 1e-12);
        assert!((b.cov[(1, 2)] - 0.5 * heading).abs() < 1e-12);
        let before = b.cov;
        // driving on: the heading's uncertainty spreads across the motion (y)
        b.predict(&pose(1.0, 0.0, 0.0), &noise);
        assert!(b.cov[(1, 1)] > before[(1, 1)] + before[(2, 2)] * 0.99);
        assert!(b.cov[(1, 2)] > 0.0);
        assert!((b.mean.translation.x - 2.0).abs() < 1e-12);
    }

    #[test]
    fn an_update_pulls_a_wrong_prediction_onto_the_truth_and_shrinks_the_covariance() {
        let truth = pose(1.5, 1.2, 0.4);
        let mut b = Belief::new(
            pose(1.6, 1.1, 0.45),
            Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.01)),
        );
        let before = b.cov;
        let nis = b.update(&observe(&truth));
        let e = difference(&b.mean, &truth);
        // the prior (σ 0.1 m) still pulls a little against four 2 cm observations
        assert!(e.norm() < 3e-3, "{e:?}");
        assert!(b.cov[(0, 0)] < before[(0, 0)] / 10.0);
        // exact observations: the cost is about the prior's Mahalanobis distance from the
        // truth, (0.1² + 0.1²) / 0.01 + 0.05² / 0.01 = 2.25
        assert!(nis > 1.5 && nis < 3.0, "{nis}");
    }

    #[test]
    fn one_landmark_fixes_the_position_along_its_line_of_sight_only() {
        let truth = pose(0.0, 0.0, 0.0);
        let mut b = Belief::new(
            truth,
            Matrix3::from_diagonal(&Vector3::new(0.04, 0.04, 0.0001)),
        );
        let o = Observation::new(Point::new(2.0, 0.0), Point::new(2.0, 0.0), 1e-4);
        b.update(&[o]);
        assert!(
            b.cov[(0, 0)] < 2e-4,
            "along the line of sight: {}",
            b.cov[(0, 0)]
        );
        // across it, the heading's small uncertainty × 2 m lever still constrains a little
        assert!(b.cov[(1, 1)] > 4e-4, "across: {}", b.cov[(1, 1)]);
    }

    #[test]
    fn a_gate_needs_a_positive_definite_finite_covariance() {
        let at = Point::new(1.0, 2.0);
        let s = |s00: f64, s01: f64, s11: f64| Matrix2::new(s00, s01, s01, s11);
        assert!(Gate::of(at, &s(0.04, 0.01, 0.09)).is_some());
        // singular, indefinite, not finite
        for bad in [
            s(1.0, 2.0, 4.0),
            s(1.0, 3.0, 4.0),
            s(f64::NAN, 0.0, 0.09),
            s(f64::INFINITY, 0.0, 0.09),
        ] {
            assert!(Gate::of(at, &bad).is_none(), "{bad}");
        }
    }

    #[test]
    fn the_mahalanobis_distance_follows_the_uncertainty() {
        let b = Belief::new(
            pose(0.0, 0.0, 0.0),
            Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.0)),
        );
        let o = Observation::new(Point::new(2.0, 0.0), Point::new(2.3, 0.0), 0.0);
        // 0.3 m off with σ 0.1 m: 9
        assert!((b.mahalanobis_sq(&o) - 9.0).abs() < 1e-9);
    }
}
