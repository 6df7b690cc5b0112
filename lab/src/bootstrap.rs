//! Bootstrap 95 % intervals of the tables' MAEs: test samples are resampled with replacement within each
//! split (the protocol's unit), the statistic recomputed, and the 2.5th and 97.5th percentiles kept.
//!
//! Every method draws the same indices (one seed, and the test samples of a task and split are in the same
//! order for every method), so the resamples are paired: a difference between two methods has its own
//! interval, tighter than the two marginal ones side by side.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Resamples drawn per interval.
pub const RESAMPLES: usize = 1000;
/// The one seed every interval is drawn with (what makes them paired).
pub const SEED: u64 = 0x5EED_B007;

/// A statistic with its bootstrap 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    pub value: f32,
    pub lo: f32,
    pub hi: f32,
}

impl Interval {
    pub fn nan() -> Self {
        Interval { value: f32::NAN, lo: f32::NAN, hi: f32::NAN }
    }

    /// The two intervals share no point.
    pub fn disjoint(&self, other: &Interval) -> bool {
        self.hi < other.lo || other.hi < self.lo
    }
}

fn percentile(sorted: &[f32], q: f32) -> f32 {
    if sorted.is_empty() {
        return f32::NAN;
    }
    let pos = q * (sorted.len() - 1) as f32;
    let (i, f) = (pos.floor() as usize, pos.fract());
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] * (1.0 - f) + sorted[j] * f
}

/// Bootstrap interval of `stat` over `groups` (each a split's samples, resampled within itself): `stat`
/// receives one resampled copy of every group. NaN when a group is empty.
pub fn interval(groups: &[Vec<f32>], stat: impl Fn(&[Vec<f32>]) -> f32) -> Interval {
    let value = stat(groups);
    if groups.is_empty() || groups.iter().any(Vec::is_empty) {
        return Interval::nan();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut draws: Vec<f32> = (0..RESAMPLES)
        .map(|_| {
            let resampled: Vec<Vec<f32>> =
                groups.iter().map(|g| (0..g.len()).map(|_| g[rng.random_range(0..g.len())]).collect()).collect();
            stat(&resampled)
        })
        .filter(|v| v.is_finite())
        .collect();
    draws.sort_by(f32::total_cmp);
    Interval { value, lo: percentile(&draws, 0.025), hi: percentile(&draws, 0.975) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean_of_means(g: &[Vec<f32>]) -> f32 {
        g.iter().map(|v| v.iter().sum::<f32>() / v.len() as f32).sum::<f32>() / g.len() as f32
    }

    #[test]
    fn the_interval_holds_the_mean_and_shrinks_with_more_samples() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let draw = |n: usize, rng: &mut ChaCha8Rng| (0..n).map(|_| rng.random_range(0.0..40.0f32)).collect::<Vec<_>>();
        let small = interval(&[draw(20, &mut rng)], mean_of_means);
        let big = interval(&[draw(2000, &mut rng)], mean_of_means);
        for i in [small, big] {
            assert!(i.lo < i.value && i.value < i.hi, "{i:?}");
        }
        assert!((big.hi - big.lo) < 0.3 * (small.hi - small.lo), "{small:?} {big:?}");
        // A uniform(0, 40) mean: 20 ± 1.96 · 11.5/√2000 ≈ ± 0.5.
        assert!(big.lo > 19.0 && big.hi < 21.0, "{big:?}");
    }

    #[test]
    fn constant_samples_give_a_point_and_empty_groups_nan() {
        let i = interval(&[vec![5.0; 10], vec![7.0; 4]], mean_of_means);
        assert_eq!((i.value, i.lo, i.hi), (6.0, 6.0, 6.0));
        assert!(interval(&[vec![1.0], vec![]], mean_of_means).lo.is_nan());
        assert!(Interval { value: 1.0, lo: 0.0, hi: 2.0 }.disjoint(&Interval { value: 3.0, lo: 2.5, hi: 4.0 }));
        assert!(!Interval { value: 1.0, lo: 0.0, hi: 2.6 }.disjoint(&Interval { value: 3.0, lo: 2.5, hi: 4.0 }));
    }

    #[test]
    fn equal_draws_are_paired() {
        // Two methods with the same per-sample errors plus a constant get intervals offset by that constant.
        let a = vec![vec![1.0, 9.0, 3.0, 30.0, 2.0]];
        let b: Vec<Vec<f32>> = a.iter().map(|v| v.iter().map(|x| x + 10.0).collect()).collect();
        let (ia, ib) = (interval(&a, mean_of_means), interval(&b, mean_of_means));
        assert!((ib.lo - ia.lo - 10.0).abs() < 1e-4 && (ib.hi - ia.hi - 10.0).abs() < 1e-4);
    }
}
