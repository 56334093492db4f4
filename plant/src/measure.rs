//! Measurement noise: what an agent sees of its own car is the truth plus white Gaussian noise
//! with the scenario's standard deviations (`[noise]`: position_m on x and y, angle_rad on φ
//! and ψ, speed_mps on v, steer_rate_radps on w).
//!
//! Why deterministic per (seed, vehicle, tick): a run must be reproducible to the bit whatever
//! the order in which the plant serves its cars, and a replay of one tick must not depend on
//! how many draws came before it. So the draws of (seed, vehicle, tick) come from a fresh
//! [`Xoshiro256PlusPlus`] keyed by those three numbers and a domain tag ([`crate::keyed`]), so
//! that other users of the run's seed, e.g. channel fading, draw from unrelated streams. All
//! six components are always drawn, in the order x, y, φ, ψ, v, w, so a zero standard
//! deviation on one does not shift the others.

use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};

use crate::keyed;
use crate::scenario::Noise;

/// Domain tag hashed into every noise stream ("plant/noise"), separating it from other
/// consumers of the scenario seed.
pub const DOMAIN: u64 = 0x706c_616e_742f_6e6f;

/// The 64-bit seed of the noise stream of (seed, vehicle, tick): [`keyed::key`] with
/// [`DOMAIN`].
pub fn stream_seed(seed: u64, vehicle: u32, tick: u64) -> u64 {
    keyed::key(seed, DOMAIN, &[u64::from(vehicle), tick])
}

/// The generator of (seed, vehicle, tick).
pub fn rng(seed: u64, vehicle: u32, tick: u64) -> Xoshiro256PlusPlus {
    keyed::stream(seed, DOMAIN, &[u64::from(vehicle), tick])
}

/// The noise added to (x, y, φ, ψ, v, w) for (seed, vehicle, tick), in m, m, rad, rad, m/s,
/// rad/s. Depends only on those three numbers and `noise`.
pub fn sample(noise: &Noise, seed: u64, vehicle: u32, tick: u64) -> [f64; 6] {
    let sd = [
        noise.position_m,
        noise.position_m,
        noise.angle_rad,
        noise.angle_rad,
        noise.speed_mps,
        noise.steer_rate_radps,
    ];
    let mut r = rng(seed, vehicle, tick);
    sd.map(|s| {
        let z: f64 = StandardNormal.sample(&mut r);
        s * z
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn noise() -> Noise {
        Noise {
            position_m: 0.002,
            angle_rad: 0.003,
            speed_mps: 0.005,
            steer_rate_radps: 0.02,
        }
    }

    #[test]
    fn repeats_per_seed_vehicle_tick() {
        let n = noise();
        assert_eq!(sample(&n, 7, 2, 1234), sample(&n, 7, 2, 1234));
        assert_ne!(
            sample(&n, 7, 2, 1234),
            sample(&n, 8, 2, 1234),
            "another seed"
        );
        assert_ne!(
            sample(&n, 7, 2, 1234),
            sample(&n, 7, 3, 1234),
            "another vehicle"
        );
        assert_ne!(
            sample(&n, 7, 2, 1234),
            sample(&n, 7, 2, 1235),
            "another tick"
        );
        // A zero standard deviation zeroes its component and leaves the others as they were.
        let quiet = Noise {
            angle_rad: 0.0,
            ..n.clone()
        };
        let (a, b) = (sample(&n, 7, 2, 9), sample(&quiet, 7, 2, 9));
        assert_eq!((b[2], b[3]), (0.0, 0.0));
        assert_eq!((a[0], a[1], a[4], a[5]), (b[0], b[1], b[4], b[5]));
    }

    #[test]
    fn sample_std_matches_configured() {
        let n = noise();
        let sd = [
            n.position_m,
            n.position_m,
            n.angle_rad,
            n.angle_rad,
            n.speed_mps,
            n.steer_rate_radps,
        ];
        let draws: Vec<[f64; 6]> = (0..20_000).map(|k| sample(&n, 1, 1, k)).collect();
        for (j, want) in sd.iter().enumerate() {
            let xs: Vec<f64> = draws.iter().map(|d| d[j]).collect();
            let mean = xs.iter().sum::<f64>() / xs.len() as f64;
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
            let got = var.sqrt();
            eprintln!(
                "component {j}: sample std {got:.6} vs {want} ({:+.2} %), mean {mean:+.2e}",
                100.0 * (got / want - 1.0)
            );
            assert_relative_eq!(got, *want, max_relative = 0.05);
            assert!(mean.abs() < 0.05 * want, "mean {mean}");
        }
        // Neighbouring vehicles' streams are uncorrelated.
        let other: Vec<f64> = (0..20_000).map(|k| sample(&n, 1, 2, k)[0]).collect();
        let corr = draws.iter().zip(&other).map(|(a, b)| a[0] * b).sum::<f64>()
            / (20_000.0 * n.position_m * n.position_m);
        assert!(corr.abs() < 0.05, "correlation {corr}");
    }
}
