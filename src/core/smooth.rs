//! Offline smoothing of the robust method's filter: a fixed-lag Rauch–Tung–Striebel smoother.
//!
//! A log is corrected after the fact, so a pose may use the scans after it as well as those
//! before. [`FixedLag`] holds up to `2 lag + 1` filtered beliefs; when it is full, a backward
//! (RTS) pass over the whole window smooths them and the oldest `lag + 1` leave, so each pose
//! is smoothed with at least `lag` scans after it (and at most `2 lag`). Memory is bounded by
//! the lag, never the log's length; the cost is about two small 3×3 steps per scan (a pass
//! per leaving pose would cost `lag`).
//!
//! The chain of the backward pass breaks where a belief does not follow from the one before by
//! the motion model: where the filter restarted (a relocalization) and across lost stretches.
//! Entries without a belief (scans without odometry) ride along in order and are not part of
//! the chain.

use crate::core::filter::{inverse_symmetric, Belief};
use crate::core::geometry::wrap;
use nalgebra::{Matrix3, Vector3};
use smallvec::{smallvec, SmallVec};
use std::collections::VecDeque;

/// One filter step as the smoother needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterStep {
    /// The belief after the prediction, before the scan's observations.
    pub prior: Belief,
    /// The belief after the scan.
    pub filtered: Belief,
    /// The motion's Jacobian from the previous step's filtered mean to this prior: the
    /// identity but for its last column (a, b, 1), as [`Belief::predict`] gives it.
    pub jacobian: Matrix3<f64>,
    /// Whether `prior` follows from the previous step's `filtered` by the motion model.
    pub linked: bool,
}

/// A fixed-lag smoother over items `T` that each carry a [`FilterStep`] or none.
#[derive(Debug, Clone)]
pub struct FixedLag<T> {
    lag: usize,
    window: VecDeque<(Option<Kept>, T)>,
    /// Entries of the window with a step.
    stepped: usize,
}

/// A step as the backward pass uses it, in vector form, with the RTS gain towards the next
/// step with a belief (computed once, when that step comes).
#[derive(Debug, Clone, Copy)]
struct Kept {
    filtered: Belief,
    /// x(k|k) and x(k|k-1) as vectors (x, y, θ).
    xf: Vector3<f64>,
    xp: Vector3<f64>,
    prior_cov: Matrix3<f64>,
    /// C = P(k|k) Fᵀ P⁻¹(k+1|k) towards the next step, none while there is no next step or
    /// the chain breaks there.
    gain: Option<Matrix3<f64>>,
}

impl<T> FixedLag<T> {
    /// A smoother that smooths each belief with at least the `lag` steps after it (0: none,
    /// the filter's beliefs as they are).
    pub fn new(lag: usize) -> FixedLag<T> {
        FixedLag {
            lag,
            window: VecDeque::new(),
            stepped: 0,
        }
    }

    /// Whether the window is empty.
    pub fn is_empty(&self) -> bool {
        self.window.is_empty()
    }

    /// Adds an item; gives the items that leave the window to `emit`, in order, each with its
    /// smoothed belief (none for an item without a step).
    #[inline(always)]
    pub fn push(
        &mut self,
        step: Option<FilterStep>,
        item: T,
        mut emit: impl FnMut(Option<Belief>, T),
    ) {
        if let Some(step) = step {
            self.stepped += 1;
            if step.linked {
                if let Some(previous) = self.window.iter_mut().rev().find_map(|e| e.0.as_mut()) {
                    previous.gain = inverse_symmetric(&step.prior.cov).map(|prior_inv| {
                        times_motion_transposed(&previous.filtered.cov, &step.jacobian) * prior_inv
                    });
                }
            }
        }
        let kept = step.map(|s| Kept {
            filtered: s.filtered,
            xf: s.filtered.vector(),
            xp: s.prior.vector(),
            prior_cov: s.prior.cov,
            gain: None,
        });
        self.window.push_back((kept, item));
        // one backward pass per `lag + 1` steps: once the window holds `2 lag + 1` of them,
        // the oldest `lag + 1` leave smoothed, each with at least `lag` steps after it
        if self.stepped > 2 * self.lag {
            let mut leaving = 0;
            let mut left = self.stepped;
            for (kept, _) in &self.window {
                if left == self.lag {
                    break;
                }
                leaving += 1;
                left -= usize::from(kept.is_some());
            }
            let mut smoothed: SmallVec<[Option<Belief>; 32]> = smallvec![None; leaving];
            self.backward(|k| k < leaving, |k, b| smoothed[k] = Some(b));
            for b in smoothed {
                let (_, item) = self.window.pop_front().expect("front");
                emit(b, item);
            }
            self.stepped = left;
        }
        // entries without a step at the front leave at once
        while matches!(self.window.front(), Some((None, _))) {
            let (_, item) = self.window.pop_front().expect("front");
            emit(None, item);
        }
    }

    /// Gives the rest of the window to `emit`, smoothed with what follows each (the end of the
    /// log).
    pub fn finish(&mut self, mut emit: impl FnMut(Option<Belief>, T)) {
        let mut smoothed = vec![None; self.window.len()];
        self.backward(|_| true, |k, b| smoothed[k] = Some(b));
        self.stepped = 0;
        for ((_, item), b) in self.window.drain(..).zip(smoothed) {
            emit(b, item);
        }
    }

    /// The backward pass over the window, newest first: `found(k, smoothed)` for every entry
    /// with a step. One RTS step is x(k|N) = x(k|k) + C (x(k+1|N) − x(k+1|k)),
    /// P(k|N) = P(k|k) + C (P(k+1|N) − P(k+1|k)) Cᵀ. The smoothed belief is made (a pose of
    /// the vector) only for the entries `wanted`.
    #[inline(always)]
    fn backward(&self, wanted: impl Fn(usize) -> bool, mut found: impl FnMut(usize, Belief)) {
        // the next step's smoothed mean and covariance and its prior
        let mut next: Option<(Vector3<f64>, Matrix3<f64>, &Kept)> = None;
        for (k, (kept, _)) in self.window.iter().enumerate().rev() {
            let Some(e) = kept else { continue };
            let (x, p) = match (next, e.gain) {
                (Some((xs, ps, n)), Some(c)) => {
                    let mut d = xs - n.xp;
                    d.z = wrap(d.z);
                    (
                        e.xf + c * d,
                        e.filtered.cov + sandwich(&c, &(ps - n.prior_cov)),
                    )
                }
                _ => (e.xf, e.filtered.cov),
            };
            if wanted(k) {
                let belief = if e.gain.is_some() && next.is_some() {
                    e.filtered.moved_to(&x, p)
                } else {
                    e.filtered
                };
                found(k, belief);
            }
            next = Some((x, p, e));
        }
    }
}

/// P Fᵀ for a motion's Jacobian F, the identity but for its last column (a, b, 1): P's first
/// two columns gain a and b times its last (the general product's value: its other terms are
/// exact products by 0 and 1).
fn times_motion_transposed(p: &Matrix3<f64>, f: &Matrix3<f64>) -> Matrix3<f64> {
    debug_assert!(
        f.fixed_view::<3, 2>(0, 0) == Matrix3::identity().fixed_view::<3, 2>(0, 0)
            && f[(2, 2)] == 1.0,
        "not a motion's Jacobian: {f}"
    );
    let (a, b) = (f[(0, 2)], f[(1, 2)]);
    let mut m = *p;
    for i in 0..3 {
        m[(i, 0)] += a * p[(i, 2)];
        m[(i, 1)] += b * p[(i, 2)];
    }
    m
}

/// C Δ Cᵀ for a symmetric Δ, symmetric to the bit: the upper triangle of (C Δ) Cᵀ, mirrored
/// (fewer products than the general two, and no averaging of the two triangles after).
fn sandwich(c: &Matrix3<f64>, delta: &Matrix3<f64>) -> Matrix3<f64> {
    let cd = c * delta;
    let at = |i: usize, j: usize| {
        cd[(i, 0)] * c[(j, 0)] + cd[(i, 1)] * c[(j, 1)] + cd[(i, 2)] * c[(j, 2)]
    };
    let (m00, m01, m02) = (at(0, 0), at(0, 1), at(0, 2));
    let (m11, m12, m22) = (at(1, 1), at(1, 2), at(2, 2));
    Matrix3::new(m00, m01, m02, m01, m11, m12, m02, m12, m22)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::filter::{MotionNoise, Observation};
    use crate::core::geometry::{pose, Point, Pose2};
    use nalgebra::Vector3;

    #[test]
    fn the_gain_through_the_motions_structure_is_the_general_product() {
        let p = Matrix3::new(4e-4, 1e-5, 2e-5, 1e-5, 3e-4, -3e-5, 2e-5, -3e-5, 9e-4);
        for (a, b) in [(0.0, 0.0), (-0.031, 0.0127), (1.7, -2.3)] {
            let f = Matrix3::new(1.0, 0.0, a, 0.0, 1.0, b, 0.0, 0.0, 1.0);
            assert_eq!(times_motion_transposed(&p, &f), p * f.transpose());
        }
    }

    fn belief(x: f64, var: f64) -> Belief {
        Belief::new(
            pose(x, 0.0, 0.0),
            Matrix3::from_diagonal(&Vector3::new(var, var, var)),
        )
    }

    /// A 1-D-like drive along x, a landmark observation every `every` steps, and the filter's
    /// steps for it.
    fn drive(n: usize, every: usize) -> (Vec<FilterStep>, Vec<f64>) {
        // the model knows how far the odometry errs (5 %)
        let noise = MotionNoise {
            distance: 0.05,
            ..MotionNoise::default()
        };
        let landmark = Point::new(20.0, 3.0);
        let mut b = belief(0.0, 1e-4);
        let mut steps = Vec::new();
        let mut truth = Vec::new();
        for k in 0..n {
            let true_x = 0.1 * k as f64;
            let mut jacobian = Matrix3::identity();
            if k > 0 {
                // odometry 5 % long
                jacobian = b.predict(&pose(0.105, 0.0, 0.0), &noise);
            }
            let prior = b;
            if k % every == 0 {
                let seen = Pose2::from_parts(
                    nalgebra::Translation2::new(true_x, 0.0),
                    nalgebra::UnitComplex::new(0.0),
                )
                .inverse()
                    * landmark;
                let obs = Observation::new(seen, landmark, 0.05f64.powi(2));
                b.update(&[obs]);
            }
            steps.push(FilterStep {
                prior,
                filtered: b,
                jacobian,
                linked: k > 0,
            });
            truth.push(true_x);
        }
        (steps, truth)
    }

    /// [`FixedLag::push`], the items that leave collected.
    fn push(
        s: &mut FixedLag<usize>,
        step: Option<FilterStep>,
        k: usize,
    ) -> Vec<(Option<Belief>, usize)> {
        let mut out = Vec::new();
        s.push(step, k, |b, i| out.push((b, i)));
        out
    }

    /// [`FixedLag::finish`], the items collected.
    fn finish(s: &mut FixedLag<usize>) -> Vec<(Option<Belief>, usize)> {
        let mut out = Vec::new();
        s.finish(|b, i| out.push((b, i)));
        out
    }

    fn errors(beliefs: &[Belief], truth: &[f64]) -> f64 {
        beliefs
            .iter()
            .zip(truth)
            .map(|(b, t)| (b.mean.translation.x - t).powi(2))
            .sum::<f64>()
    }

    #[test]
    fn lag_zero_passes_the_filter_through() {
        let (steps, _) = drive(50, 5);
        let mut s = FixedLag::new(0);
        for (k, st) in steps.iter().enumerate() {
            let out = push(&mut s, Some(*st), k);
            assert_eq!(out, vec![(Some(st.filtered), k)]);
        }
        assert!(finish(&mut s).is_empty());
    }

    #[test]
    fn smoothing_brings_the_poses_between_observations_closer_to_the_truth() {
        let (steps, truth) = drive(200, 10);
        let filtered: Vec<Belief> = steps.iter().map(|s| s.filtered).collect();
        // a lag shorter than the gap between observations gains less
        for (lag, gain) in [(5, 0.9), (20, 0.6)] {
            let mut s = FixedLag::new(lag);
            let mut smoothed = Vec::new();
            for (k, st) in steps.iter().enumerate() {
                for (b, item) in push(&mut s, Some(*st), k) {
                    assert_eq!(item, smoothed.len(), "in order");
                    smoothed.push(b.unwrap());
                }
                assert!(s.window.len() <= 2 * lag + 1, "bounded by the lag");
            }
            smoothed.extend(finish(&mut s).into_iter().map(|(b, _)| b.unwrap()));
            assert_eq!(smoothed.len(), steps.len());
            let (f, sm) = (errors(&filtered, &truth), errors(&smoothed, &truth));
            assert!(sm < gain * f, "lag {lag}: smoothed {sm} filtered {f}");
            // the covariance shrinks (or stays)
            for (a, b) in smoothed.iter().zip(&filtered) {
                assert!(a.cov[(0, 0)] <= b.cov[(0, 0)] + 1e-12);
            }
        }
    }

    #[test]
    fn a_break_in_the_chain_keeps_the_filtered_belief_before_it() {
        let smooth_all = |steps: &[FilterStep]| {
            let mut s = FixedLag::new(100);
            for (k, st) in steps.iter().enumerate() {
                assert!(push(&mut s, Some(*st), k).is_empty());
            }
            finish(&mut s)
        };
        let (mut steps, _) = drive(40, 10);
        // the observation at 20 reaches back to 19 ...
        assert_ne!(smooth_all(&steps)[19].0, Some(steps[19].filtered));
        // ... unless the chain breaks there
        steps[20].linked = false;
        let out = smooth_all(&steps);
        assert_eq!(out[19].0, Some(steps[19].filtered));
        assert_ne!(out[9].0, Some(steps[9].filtered));
    }

    #[test]
    fn items_without_a_step_keep_their_place() {
        let (steps, _) = drive(10, 2);
        let mut s = FixedLag::new(3);
        let mut order = Vec::new();
        for (k, st) in steps.iter().enumerate() {
            let step = (k % 3 != 1).then_some(*st);
            order.extend(
                push(&mut s, step, k)
                    .into_iter()
                    .map(|(b, i)| (i, b.is_some())),
            );
        }
        order.extend(finish(&mut s).into_iter().map(|(b, i)| (i, b.is_some())));
        let want: Vec<(usize, bool)> = (0..10).map(|k| (k, k % 3 != 1)).collect();
        assert_eq!(order, want);
    }
}
