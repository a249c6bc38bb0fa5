//! The random numbers of a simulation: ChaCha8 streams of the one seed, one per concern, turned
//! into uniforms and Gaussians here so that the output does not depend on a distribution crate.

use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

/// Streams of the one seed, one per concern, so that e.g. changing the laser noise does not
/// change the route. The hard cases have streams of their own, read only when they are on, so
/// that with them off the output is what it was before they existed.
pub(super) const STREAM_LANDMARKS: u64 = 1;
pub(super) const STREAM_ROUTE: u64 = 2;
pub(super) const STREAM_ODOMETRY: u64 = 3;
pub(super) const STREAM_LASER: u64 = 4;
pub(super) const STREAM_LATENCY: u64 = 5;
pub(super) const STREAM_PEOPLE: u64 = 6;
pub(super) const STREAM_CLUTTER: u64 = 7;
pub(super) const STREAM_HEADING_JUMPS: u64 = 8;
pub(super) const STREAM_SLIPS: u64 = 9;

pub(super) struct Rng(ChaCha8Rng);

impl Rng {
    pub(super) fn new(seed: u64, stream: u64) -> Rng {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(stream);
        Rng(r)
    }

    /// Uniform in [0, 1), 53 bits.
    pub(super) fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    pub(super) fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box–Muller, one value per pair of uniforms).
    pub(super) fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }

    /// Uniform integer in [lo, hi].
    pub(super) fn int(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.0.next_u64() % (hi - lo + 1)
    }

    /// Exponential with the given rate (the gap between two events of a Poisson process);
    /// +inf for rate 0.
    pub(super) fn exponential(&mut self, rate: f64) -> f64 {
        if rate > 0.0 {
            -(1.0 - self.uniform()).ln() / rate
        } else {
            f64::INFINITY
        }
    }
}
