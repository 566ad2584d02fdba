//! Seeded random streams and the distributions the error models draw from.
//!
//! Every random quantity of the simulator comes from a stream keyed by (seed, parts…) — for
//! example (seed, STREAM_KEYPOINTS, k, camera) — so that a timestamp's observations depend on
//! nothing but the seed and k, and parallel work (views, pairs) stays deterministic.
//! Normal samples use Box–Muller; heavier tails use a two-component Gaussian mixture.

use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Stream tags (the first part after the seed).
pub(crate) const STREAM_SCENE: u64 = 1;
pub(crate) const STREAM_CAMERAS: u64 = 2;
pub(crate) const STREAM_PEOPLE: u64 = 3;
pub(crate) const STREAM_KEYPOINTS: u64 = 10;
pub(crate) const STREAM_BODY_INIT: u64 = 11;
pub(crate) const STREAM_POINTMAPS: u64 = 12;
pub(crate) const STREAM_JOINT_BIAS: u64 = 13;
pub(crate) const STREAM_IDENTITY: u64 = 14;

/// SplitMix64's finaliser: a bijective mix of 64 bits.
pub(crate) fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// An independent generator for the stream (seed, parts…).
pub(crate) fn stream(seed: u64, parts: &[u64]) -> StdRng {
    let mut h = mix(seed);
    for &p in parts {
        h = mix(h ^ mix(p.wrapping_add(0x632B_E59B_D9B4_E019)));
    }
    StdRng::seed_from_u64(h)
}

/// A standard normal sample (Box–Muller, one of the pair).
pub(crate) fn normal(rng: &mut StdRng) -> f64 {
    // u1 in (0, 1] so that ln(u1) is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Two independent standard normal samples (both Box–Muller outputs).
pub(crate) fn normal_pair(rng: &mut StdRng) -> (f64, f64) {
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    let r = (-2.0 * u1.ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
    (r * c, r * s)
}

/// A standard normal 3-vector.
pub(crate) fn normal3(rng: &mut StdRng) -> Vector3<f64> {
    let (a, b) = normal_pair(rng);
    Vector3::new(a, b, normal(rng))
}

/// Uniform on [lo, hi) (lo when the range is empty).
pub(crate) fn uniform(rng: &mut StdRng, lo: f64, hi: f64) -> f64 {
    if hi > lo {
        lo + (hi - lo) * rng.random::<f64>()
    } else {
        lo
    }
}

/// Log-uniform on [lo, hi], lo > 0.
pub(crate) fn log_uniform(rng: &mut StdRng, lo: f64, hi: f64) -> f64 {
    uniform(rng, lo.ln(), hi.ln()).exp()
}

/// Size of [`normal_table`], a power of two.
pub(crate) const NORMAL_TABLE_SIZE: usize = 1 << 16;

/// A fixed table of standard normal samples (Box–Muller from a fixed stream), for the
/// per-pixel noise of the pointmaps: pixel noise is `table[hash(stream key, pixel) & mask]`,
/// which is as random as needed there and an order of magnitude cheaper than fresh draws.
pub(crate) fn normal_table() -> &'static [f64] {
    static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut rng = stream(0x5EED, &[]);
        (0..NORMAL_TABLE_SIZE).map(|_| normal(&mut rng)).collect()
    })
}

/// True with probability p.
pub(crate) fn chance(rng: &mut StdRng, p: f64) -> bool {
    p > 0.0 && rng.random::<f64>() < p
}

/// The heavy-tailed unit scale of the keypoint noise: 1 with probability 1 − share, `factor`
/// with probability `share` (the wide component of the Gaussian mixture).
pub(crate) fn mixture_scale(rng: &mut StdRng, share: f64, factor: f64) -> f64 {
    if chance(rng, share) {
        factor
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| stream(7, &[1, 2]).random()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        let b: u64 = stream(7, &[1, 3]).random();
        let c: u64 = stream(8, &[1, 2]).random();
        let d: u64 = stream(7, &[2, 1]).random();
        assert!(a[0] != b && a[0] != c && a[0] != d);
    }

    #[test]
    fn normal_has_unit_moments() {
        let mut rng = stream(1, &[]);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
        let lu: Vec<f64> = (0..1000)
            .map(|_| log_uniform(&mut rng, 0.01, 0.5))
            .collect();
        assert!(lu.iter().all(|&x| (0.01..=0.5).contains(&x)));
    }
}
