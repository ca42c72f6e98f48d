//! Every seed and random stream of the tool in one place, so that the same scenario and seed
//! give the same numbers, bit for bit, whatever runs in parallel.
//!
//! - The plant's streams: [`rng`]`(plant.seed, STREAM_DISTURBANCE | STREAM_SENSOR)` (ChaCha8,
//!   one stream id per purpose, so adding sensor noise does not change the disturbance).
//! - A Monte-Carlo sample's plant seed: [`sample_seed`]`(sweep.seed, i)`.
//! - A learning iteration's plant seed with `vary_seed`: [`sample_seed`]`(plant.seed, I)`.
//! - SPSA's perturbation signs of gradient estimate k: [`rademacher`]`(seed, k, n)`, drawn
//!   from [`rng`]`(`[`sample_seed`]`(seed, k), STREAM_SPSA)` (seed: `learning.es.spsa.seed`,
//!   default the plant seed).
//! - Robust learning's plants and the held-out plants are sweep samples with indices in two
//!   disjoint ranges far above any `sweep --samples` count: learning plant k is sample
//!   [`learn_plant`]`(k)` = `LEARN_PLANTS + k`, held-out plant k is [`holdout_plant`]`(k)` =
//!   `HOLDOUT_PLANTS + k` (k below [`PLANT_RANGE`]). Its drawn values come from stream
//!   `1000 + index` of the sweep seed and its plant seed is [`sample_seed`]`(sweep.seed,
//!   index)`, a bijection of the index, so no two of them share a seed.
//! - CMA-ES's and Bayesian optimisation's draws: [`STREAM_CMAES`], [`STREAM_BO`] (seed:
//!   `learning.cmaes.seed`, `learning.bo.seed`, default the plant seed).
//! - The search for an automatic dither set: [`rng`]`(0, STREAM_DITHER_SEARCH)`, fixed, so
//!   the set depends only on the number of gains.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Stream id of the plant's disturbance terms.
pub(crate) const STREAM_DISTURBANCE: u64 = 1;
/// Stream id of the plant's sensor noise.
pub(crate) const STREAM_SENSOR: u64 = 2;
/// Stream id of SPSA's perturbation signs.
pub const STREAM_SPSA: u64 = 3;
/// Stream id of the random starts of the automatic dither-set search.
pub const STREAM_DITHER_SEARCH: u64 = 4;
/// Stream id of the configurations sampled for H's eigenvalue range (the ultimate bound),
/// drawn from [`rng`]`(0, STREAM_INERTIA_SAMPLES)`: fixed, so the range depends only on the
/// model and the joint ranges.
pub const STREAM_INERTIA_SAMPLES: u64 = 5;
/// Stream id of CMA-ES's candidates: generation g draws from
/// [`rng`]`(`[`sample_seed`]`(seed, g), STREAM_CMAES)`.
pub(crate) const STREAM_CMAES: u64 = 6;
/// Stream id of Bayesian optimisation's random points: the initial design from
/// [`rng`]`(seed, STREAM_BO)`, the candidates of step t from
/// [`rng`]`(`[`sample_seed`]`(seed, t), STREAM_BO)`.
pub(crate) const STREAM_BO: u64 = 7;

/// Stream id of the bootstrap resamples of the paired statistics (`stats`).
pub(crate) const STREAM_BOOTSTRAP: u64 = 8;
/// Stream id of the plants of the uncertainty study: plant k of set s (0 in range, 1 out of
/// range) draws from [`rng`]`(`[`sample_seed`]`(s, k), STREAM_UNCERTAINTY_STUDY)`.
pub(crate) const STREAM_UNCERTAINTY_STUDY: u64 = 9;

/// Width of each plant range: learning and held-out plants are numbered below it.
pub(crate) const PLANT_RANGE: u64 = 1 << 40;
/// First sweep index of the learning plants (above `sweep`'s own samples, at most 1e9).
pub(crate) const LEARN_PLANTS: u64 = 1 << 40;
/// First sweep index of the held-out plants.
pub(crate) const HOLDOUT_PLANTS: u64 = 2 << 40;

/// Sweep index of learning plant `k` (`k < PLANT_RANGE`).
pub fn learn_plant(k: u64) -> usize {
    (LEARN_PLANTS + k.min(PLANT_RANGE - 1)) as usize
}

/// Sweep index of held-out plant `k` (`k < PLANT_RANGE`).
pub fn holdout_plant(k: u64) -> usize {
    (HOLDOUT_PLANTS + k.min(PLANT_RANGE - 1)) as usize
}

/// A seeded random stream.
pub fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// SplitMix64's finaliser: spreads nearby seeds over the whole range.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e3779b97f4a7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

/// Seed of draw `i` of a family seeded with `base` (a sweep's sample, a learning iteration).
pub fn sample_seed(base: u64, i: usize) -> u64 {
    mix(mix(base) ^ (i as u64).wrapping_mul(0xd1b54a32d192ed03))
}

/// `n` independent signs, +1 or -1 with probability 1/2 each (a Rademacher vector): SPSA's
/// perturbation directions of gradient estimate `k`, seeded with `seed`.
pub fn rademacher(seed: u64, k: u64, n: usize) -> Vec<f64> {
    use rand::Rng;
    let mut r = rng(sample_seed(seed, k as usize), STREAM_SPSA);
    (0..n)
        .map(|_| if r.gen::<bool>() { 1.0 } else { -1.0 })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_reproducible_and_independent() {
        let a: u64 = rng(7, STREAM_SENSOR).gen();
        let b: u64 = rng(7, STREAM_SENSOR).gen();
        let c: u64 = rng(7, STREAM_DISTURBANCE).gen();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(sample_seed(1, 0), sample_seed(1, 1));
        assert_eq!(sample_seed(3, 5), sample_seed(3, 5));
        let d = rademacher(4, 9, 1000);
        assert_eq!(d, rademacher(4, 9, 1000));
        assert_ne!(d, rademacher(4, 10, 1000));
        assert!(d.iter().all(|x| x.abs() == 1.0));
        let plus = d.iter().filter(|x| **x > 0.0).count();
        assert!((400..600).contains(&plus), "{plus}");
    }

    #[test]
    fn learning_and_held_out_plants_never_share_an_index_or_a_seed() {
        let learn: std::collections::HashSet<u64> = (0..5000)
            .map(|k| sample_seed(2026, learn_plant(k)))
            .collect();
        assert_eq!(learn.len(), 5000);
        for k in 0..5000 {
            assert!(!learn.contains(&sample_seed(2026, holdout_plant(k))));
            assert!(learn_plant(k) >= 1_000_000_000, "above any sweep sample");
        }
        assert!(learn_plant(PLANT_RANGE + 7) < holdout_plant(0));
        // sample_seed is a bijection of the index: distinct indices, distinct seeds.
        assert_ne!(
            sample_seed(1, learn_plant(0)),
            sample_seed(1, holdout_plant(0))
        );
    }
}
