//! The impairment model of a follower-to-follower link: multiplicative fading, eq. 4.11 / 5.8.
//!
//! The sender j transmits its state; receiver i gets it multiplied by a random factor
//! δ_ji ~ N(δ*, σ²) kept in (0, 1]. The thesis then has the receiver divide by the mean it knows,
//! p_j* = (δ_ji / δ*) p_j and ω̄_j* = (δ_ji / δ*) ω̄_j (eq. 4.11): this module produces the faded
//! signal δ_ji p_j, δ_ji ω̄_j and hands δ* beside it ([`LinkSample::delta_mean`]); the division is
//! the receiver's (it is part of the control law, not of the channel).
//!
//! # Truncation
//!
//! "Kept in (0, 1]" is realised by rejection sampling: δ = δ* + σ z with z standard normal is
//! drawn again until it lies in (0, 1], at most [`MAX_ATTEMPTS`] times. The result is exactly the
//! normal distribution truncated to (0, 1] ([`TruncatedNormal`]). If every attempt falls outside
//! (probability below 10⁻¹¹ for any δ* ∈ (0, 1] and σ ≤ 1; it only matters for absurd spreads),
//! the last draw is clamped into [[`DELTA_FLOOR`], 1]: a bounded loop in a real-time process
//! rather than an unbounded one.
//!
//! Truncation moves the mean. With α = −δ*/σ and β = (1 − δ*)/σ,
//! Z = Φ(β) − Φ(α) and φ, Φ the standard normal density and distribution,
//!
//! ```text
//! E[δ] = δ* + σ (φ(α) − φ(β)) / Z
//! ```
//!
//! (see [`TruncatedNormal::expectation`]). For the thesis' δ* = 0.45: σ = 0.05 gives α = −9,
//! β = 11, Z = 1 − 1.1·10⁻¹⁹ and E\[δ\] − δ* = 5.1·10⁻²⁰: nothing is cut. σ = 0.2 gives
//! α = −2.25, β = 2.75, Z = 0.98480 (1.5 % of the normal draws are rejected), E\[δ\] = 0.45460
//! (+0.0046, +1.02 %) and a standard deviation of 0.1899 instead of 0.2. The receiver's 1/δ*
//! (eq. 4.11) is then biased by the same +1.02 %: the thesis assumes E\[δ\] = δ*.
//!
//! # Keyed draws
//!
//! The draw of (link, tick) depends only on (seed, from, to, tick): a [`Xoshiro256PlusPlus`] is
//! seeded with `seed_from_u64(key(seed, from, to, tick))` ([`key`], a SplitMix64 chain with a
//! domain tag). Arrival order, process scheduling and the number of earlier draws cannot change
//! it, so runs repeat exactly and a link's δ sequence can be recomputed offline from the log's
//! seed.
//!
//! σ = 0 gives δ = δ* exactly, without touching a generator.

use plant::bus::{Broadcast, LEADER, LinkSample, VehicleId};
use plant::scenario::{Fading, Scenario};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

/// Most normal draws per δ before falling back to clamping (see the module docs).
pub const MAX_ATTEMPTS: u32 = 64;

/// Lower bound of the clamping fallback: δ never reaches 0, as "(0, 1]" demands.
pub const DELTA_FLOOR: f64 = 1e-6;

/// A normal distribution N(δ*, σ²) truncated to (0, 1]: the law of δ_ji (eq. 4.11).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruncatedNormal {
    /// δ*, the location of the underlying normal and the mean the receivers know; (0, 1].
    pub delta_star: f64,
    /// σ, the spread of the underlying normal; ≥ 0 (0: δ = δ* always).
    pub sigma: f64,
}

impl TruncatedNormal {
    /// N(δ*, σ²) on (0, 1].
    pub fn new(delta_star: f64, sigma: f64) -> Self {
        Self { delta_star, sigma }
    }

    /// (α, β) = (−δ*/σ, (1 − δ*)/σ), the bounds in units of σ.
    fn bounds(&self) -> (f64, f64) {
        (
            -self.delta_star / self.sigma,
            (1.0 - self.delta_star) / self.sigma,
        )
    }

    /// Z = Φ(β) − Φ(α): the probability that one normal draw is accepted.
    pub fn acceptance(&self) -> f64 {
        if self.sigma == 0.0 {
            return 1.0;
        }
        let (a, b) = self.bounds();
        phi_cdf(b) - phi_cdf(a)
    }

    /// E\[δ\] = δ* + σ (φ(α) − φ(β)) / Z, the mean of the truncated law.
    pub fn expectation(&self) -> f64 {
        if self.sigma == 0.0 {
            return self.delta_star;
        }
        let (a, b) = self.bounds();
        self.delta_star + self.sigma * (phi_pdf(a) - phi_pdf(b)) / self.acceptance()
    }

    /// Standard deviation of the truncated law,
    /// σ √(1 + (α φ(α) − β φ(β)) / Z − ((φ(α) − φ(β)) / Z)²).
    pub fn std_dev(&self) -> f64 {
        if self.sigma == 0.0 {
            return 0.0;
        }
        let (a, b) = self.bounds();
        let z = self.acceptance();
        let m = (phi_pdf(a) - phi_pdf(b)) / z;
        self.sigma
            * (1.0 + (a * phi_pdf(a) - b * phi_pdf(b)) / z - m * m)
                .max(0.0)
                .sqrt()
    }

    /// P(δ ≤ x) = (Φ((x − δ*)/σ) − Φ(α)) / Z on (0, 1] (a step at δ* when σ = 0).
    pub fn cdf(&self, x: f64) -> f64 {
        if self.sigma == 0.0 {
            return if x >= self.delta_star { 1.0 } else { 0.0 };
        }
        if x <= 0.0 {
            return 0.0;
        }
        if x >= 1.0 {
            return 1.0;
        }
        let (a, _) = self.bounds();
        ((phi_cdf((x - self.delta_star) / self.sigma) - phi_cdf(a)) / self.acceptance())
            .clamp(0.0, 1.0)
    }

    /// One draw by rejection (see the module docs); σ = 0 returns δ* and draws nothing.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        self.sample_bounded(rng, MAX_ATTEMPTS).0
    }

    /// One draw with at most `attempts` normal draws; also says whether it had to clamp.
    fn sample_bounded<R: Rng + ?Sized>(&self, rng: &mut R, attempts: u32) -> (f64, bool) {
        if self.sigma == 0.0 {
            return (self.delta_star, false);
        }
        let mut d = self.delta_star;
        for _ in 0..attempts.max(1) {
            let z: f64 = StandardNormal.sample(rng);
            d = self.delta_star + self.sigma * z;
            if d > 0.0 && d <= 1.0 {
                return (d, false);
            }
        }
        (d.clamp(DELTA_FLOOR, 1.0), true)
    }
}

/// Domain tag hashed into every fading stream (ASCII "channel/"), separating it from the other
/// consumers of the scenario seed (the plant's measurement noise uses its own tag).
pub const DOMAIN: u64 = u64::from_be_bytes(*b"channel/");

/// The generator key of one (link, tick): a SplitMix64 chain over seed (with [`DOMAIN`]),
/// (from, to) and tick.
///
/// Each step is SplitMix64's finaliser (Steele, Lea & Flood 2014), a bijection of u64, so for a
/// fixed seed distinct links give distinct intermediate states and distinct ticks of one link
/// distinct keys.
pub fn key(seed: u64, from: VehicleId, to: VehicleId, tick: u64) -> u64 {
    let link = (u64::from(from) << 32) | u64::from(to);
    plant::keyed::key(seed, DOMAIN, &[link, tick])
}

/// δ_ji of link `from → to` at `tick` under N(δ*, σ²) on (0, 1]: a pure function of its
/// arguments (see [`key`]).
pub fn delta(seed: u64, from: VehicleId, to: VehicleId, tick: u64, law: TruncatedNormal) -> f64 {
    if law.sigma == 0.0 {
        return law.delta_star;
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(key(seed, from, to, tick));
    law.sample(&mut rng)
}

/// The faded broadcast: δ × (x, y, φ, v, w, vel, acc), eq. 4.11 (p_j = (x, y, φ) and ω̄_j = (v, w),
/// with the world-frame velocity and acceleration, which are images of ω̄_j, faded alike).
///
/// ψ, health, fault estimate, slot and team pass unchanged: they form the protected header of
/// the message. Eq. 4.11 fades only p_j and ω̄_j; health and the formation bookkeeping drive
/// discrete decisions (exclusion, re-assignment, Algorithm 3.1) that every healthy car must take
/// on identical data, and a radio protects such fields with coding and checksums rather than
/// letting their amplitude fade. ψ, the steering angle, is not part of p_j = (x, y, φ).
pub fn fade_broadcast(delta: f64, sent: &Broadcast) -> Broadcast {
    sent.faded(delta)
}

/// Which fading acts on a link at some instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impairment {
    /// The law of δ_ji.
    pub law: TruncatedNormal,
    /// Index of the acting entry in the scenario's `fading` list.
    pub entry: usize,
}

/// The fading schedule of a run: for each link and time, which [`Fading`] entry acts.
///
/// Entries are tried in the scenario's order and the first whose
/// [`applies`](Fading::applies)`(from, to, t)` holds wins (start inclusive, end exclusive).
/// Links from the leader are clean whatever the entries say.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Schedule {
    fading: Vec<Fading>,
}

impl Schedule {
    /// The schedule of `scenario.fading`.
    pub fn new(scenario: &Scenario) -> Self {
        Self::from_entries(scenario.fading.clone())
    }

    /// A schedule from a list of entries (first match wins).
    pub fn from_entries(fading: Vec<Fading>) -> Self {
        Self { fading }
    }

    /// The entries, in order.
    pub fn entries(&self) -> &[Fading] {
        &self.fading
    }

    /// What acts on `from → to` at time `t`, s: `None` for a clean link.
    pub fn at(&self, from: VehicleId, to: VehicleId, t: f64) -> Option<Impairment> {
        if from == LEADER {
            return None;
        }
        self.fading
            .iter()
            .enumerate()
            .find(|(_, f)| f.applies(from, to, t))
            .map(|(entry, f)| Impairment {
                law: TruncatedNormal::new(f.mean, f.sigma),
                entry,
            })
    }
}

/// The link `from → to` at `tick` (time `t`, s) carrying `sent`.
///
/// Clean links deliver `sent` unchanged with δ = δ* = 1 and `faded = 0`; faded ones deliver
/// [`fade_broadcast`]`(δ_ji, sent)` with δ_ji = [`delta`]`(seed, from, to, tick, law)` and
/// `delta_mean = δ*`. `valid` is 1: the caller clears it for a silent sender.
pub fn fade(
    seed: u64,
    schedule: &Schedule,
    from: VehicleId,
    to: VehicleId,
    tick: u64,
    t: f64,
    sent: &Broadcast,
) -> LinkSample {
    let clean = LinkSample {
        from,
        to,
        faded: 0,
        valid: 1,
        delta: 1.0,
        delta_mean: 1.0,
        sent: *sent,
        received: *sent,
    };
    match schedule.at(from, to, t) {
        None => clean,
        Some(imp) => {
            let d = delta(seed, from, to, tick, imp.law);
            LinkSample {
                faded: 1,
                delta: d,
                delta_mean: imp.law.delta_star,
                received: fade_broadcast(d, sent),
                ..clean
            }
        }
    }
}

/// φ(x), the standard normal density.
fn phi_pdf(x: f64) -> f64 {
    (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// Φ(x), the standard normal distribution, from [`erfc`].
fn phi_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// erfc(x) to about 1e-15 relative: the positive-term series
/// erf x = (2/√π) e^(−x²) Σ 2ⁿ x^(2n+1) / (1·3···(2n+1)) below 3, the continued fraction
/// erfc x = (e^(−x²)/√π) / (x + (1/2)/(x + 1/(x + (3/2)/(x + …)))) from 3 on (evaluated from its
/// tail), erfc(−x) = 2 − erfc(x).
fn erfc(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 3.0 {
        let mut term = x;
        let mut sum = x;
        let mut n = 0.0;
        while term > sum * 1e-17 {
            n += 1.0;
            term *= 2.0 * x * x / (2.0 * n + 1.0);
            sum += term;
        }
        1.0 - 2.0 / std::f64::consts::PI.sqrt() * (-x * x).exp() * sum
    } else {
        let mut t = x;
        for k in (1..=120).rev() {
            t = x + (f64::from(k) / 2.0) / t;
        }
        (-x * x).exp() / std::f64::consts::PI.sqrt() / t
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    /// |a − b| ≤ max_relative · max(|a|, |b|) or |a − b| ≤ epsilon.
    macro_rules! assert_relative_eq {
        ($a:expr, $b:expr, max_relative = $r:expr) => {{
            let (a, b): (f64, f64) = ($a, $b);
            assert!(
                (a - b).abs() <= $r * a.abs().max(b.abs()),
                "{a:e} vs {b:e} (relative {:e})",
                $r
            );
        }};
        ($a:expr, $b:expr, epsilon = $e:expr) => {{
            let (a, b): (f64, f64) = ($a, $b);
            assert!((a - b).abs() <= $e, "{a:e} vs {b:e} (epsilon {:e})", $e);
        }};
    }

    fn broadcast() -> Broadcast {
        Broadcast {
            x: 1.5,
            y: -2.25,
            phi: 0.75,
            psi: 0.125,
            v: 1.35,
            w: -0.5,
            vel: [0.9, 1.1],
            acc: [-0.3, 0.2],
            health: 0.8,
            fault_estimate: [0.1, -0.05],
            slot: 2,
            team: 3,
        }
    }

    fn entry(
        from: VehicleId,
        to: Option<VehicleId>,
        mean: f64,
        sigma: f64,
        start_s: f64,
        end_s: Option<f64>,
    ) -> Fading {
        Fading {
            from,
            to,
            mean,
            sigma,
            start_s,
            end_s,
        }
    }

    #[test]
    fn erfc_matches_reference_values() {
        // Reference values: Abramowitz & Stegun table 7.1 and standard normal tables.
        assert_relative_eq!(erfc(0.0), 1.0, max_relative = 1e-15);
        assert_relative_eq!(erfc(0.5), 0.479_500_122_186_953_5, max_relative = 1e-14);
        assert_relative_eq!(erfc(1.0), 0.157_299_207_050_285_13, max_relative = 1e-14);
        assert_relative_eq!(erfc(2.0), 4.677_734_981_047_266e-3, max_relative = 1e-13);
        assert_relative_eq!(erfc(3.0), 2.209_049_699_858_544e-5, max_relative = 1e-13);
        assert_relative_eq!(erfc(5.0), 1.537_459_794_428_035e-12, max_relative = 1e-13);
        assert_relative_eq!(erfc(-1.0), 1.842_700_792_949_715, max_relative = 1e-15);
        assert_relative_eq!(
            phi_cdf(-9.0),
            1.128_588_405_953_84e-19,
            max_relative = 1e-12
        );
        assert_relative_eq!(phi_cdf(1.959_963_984_540_054), 0.975, max_relative = 1e-14);
        // Continuity where the two branches meet.
        let x = 3.0 * std::f64::consts::SQRT_2 / std::f64::consts::SQRT_2;
        assert_relative_eq!(erfc(x - 1e-12), erfc(x + 1e-12), max_relative = 1e-10);
    }

    #[test]
    fn truncated_mean_closed_form() {
        let narrow = TruncatedNormal::new(0.45, 0.05);
        assert_relative_eq!(narrow.expectation(), 0.45, epsilon = 1e-15);
        assert_relative_eq!(narrow.std_dev(), 0.05, max_relative = 1e-12);
        let wide = TruncatedNormal::new(0.45, 0.2);
        // E[δ] = δ* + σ (φ(α) − φ(β)) / Z, α = −2.25, β = 2.75.
        assert_relative_eq!(wide.acceptance(), 0.984_796, epsilon = 2e-6);
        assert_relative_eq!(wide.expectation(), 0.454_60, epsilon = 1e-5);
        assert_relative_eq!(wide.std_dev(), 0.189_9, epsilon = 1e-4);
        eprintln!(
            "truncated N(0.45, σ²) on (0, 1]: σ = 0.05: Z = {:.6}, E = {:.8}, sd = {:.6}; σ = 0.2: Z = {:.6}, E = {:.6}, sd = {:.6}",
            narrow.acceptance(),
            narrow.expectation(),
            narrow.std_dev(),
            wide.acceptance(),
            wide.expectation(),
            wide.std_dev()
        );
    }

    #[test]
    fn draws_repeat_for_the_same_key_and_differ_for_another_seed() {
        let law = TruncatedNormal::new(0.45, 0.2);
        for tick in [0, 1, 7999, 8000, 123_456_789] {
            let a = delta(42, 2, 1, tick, law);
            let b = delta(42, 2, 1, tick, law);
            assert_eq!(a.to_bits(), b.to_bits(), "tick {tick}");
        }
        let same: usize = (0..1000)
            .filter(|&k| delta(42, 2, 1, k, law) == delta(43, 2, 1, k, law))
            .count();
        assert_eq!(
            same, 0,
            "seed 42 and 43 gave {same} equal draws out of 1000"
        );
        // Another link or another tick is another stream.
        assert_ne!(delta(42, 2, 1, 5, law), delta(42, 1, 2, 5, law));
        assert_ne!(delta(42, 2, 1, 5, law), delta(42, 2, 1, 6, law));
        assert_ne!(key(42, 2, 1, 5), key(42, 1, 2, 5));
    }

    #[test]
    fn every_delta_lies_in_the_unit_interval() {
        for (mean, sigma) in [
            (0.45, 0.05),
            (0.45, 0.2),
            (0.05, 0.5),
            (1.0, 0.3),
            (0.9, 3.0),
            (0.5, 100.0),
        ] {
            let law = TruncatedNormal::new(mean, sigma);
            for k in 0..5000 {
                let d = delta(7, 3, 1, k, law);
                assert!(
                    d > 0.0 && d <= 1.0,
                    "δ = {d} for N({mean}, {sigma}²) at tick {k}"
                );
            }
        }
    }

    #[test]
    fn the_fallback_clamps_into_the_unit_interval() {
        let law = TruncatedNormal::new(0.5, 1e6);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut clamped = 0;
        for _ in 0..200 {
            let (d, c) = law.sample_bounded(&mut rng, 1);
            assert!((DELTA_FLOOR..=1.0).contains(&d), "δ = {d}");
            clamped += usize::from(c);
        }
        assert!(
            clamped > 190,
            "σ = 10⁶ should almost always miss (0, 1]: {clamped} clamped"
        );
        // At the thesis' numbers, the bound is never reached.
        assert!(
            TruncatedNormal::new(0.45, 0.2)
                .acceptance()
                .powi(MAX_ATTEMPTS as i32)
                > 0.3
        );
        assert!(
            (1.0 - TruncatedNormal::new(1.0, 1.0).acceptance()).powi(MAX_ATTEMPTS as i32) < 1e-11
        );
    }

    /// Kolmogorov–Smirnov distance of `n` keyed draws (ticks 0…n−1 of link 2 → 1) from the law.
    fn ks(law: TruncatedNormal, seed: u64, n: u64) -> f64 {
        let mut x: Vec<f64> = (0..n).map(|k| delta(seed, 2, 1, k, law)).collect();
        x.sort_by(f64::total_cmp);
        let n = x.len() as f64;
        x.iter()
            .enumerate()
            .map(|(i, &v)| {
                let f = law.cdf(v);
                (f - i as f64 / n).max((i + 1) as f64 / n - f)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn draws_follow_the_truncated_normal_kolmogorov_smirnov() {
        let n = 20_000;
        let critical = 1.63 / (n as f64).sqrt();
        for (mean, sigma) in [(0.45, 0.05), (0.45, 0.2)] {
            let law = TruncatedNormal::new(mean, sigma);
            let d = ks(law, 1, n);
            let draws: Vec<f64> = (0..n).map(|k| delta(1, 2, 1, k, law)).collect();
            let m = draws.iter().sum::<f64>() / n as f64;
            let sd =
                (draws.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n as f64 - 1.0)).sqrt();
            eprintln!(
                "KS N({mean}, {sigma}²) on (0, 1], n = {n}: D = {d:.5} (1 % critical {critical:.5}); mean {m:.5} (law {:.5}), sd {sd:.5} (law {:.5})",
                law.expectation(),
                law.std_dev()
            );
            assert!(d < critical, "D = {d} ≥ {critical} for N({mean}, {sigma}²)");
            // 5 standard errors of the mean.
            assert!((m - law.expectation()).abs() < 5.0 * law.std_dev() / (n as f64).sqrt());
        }
        let wide = TruncatedNormal::new(0.45, 0.2);
        // Across seeds at one (link, tick) the keys are as good as across ticks.
        let mut x: Vec<f64> = (0..n).map(|s| delta(s, 2, 1, 8000, wide)).collect();
        x.sort_by(f64::total_cmp);
        let across_seeds = x
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                let f = wide.cdf(v);
                (f - i as f64 / n as f64).max((i + 1) as f64 / n as f64 - f)
            })
            .fold(0.0, f64::max);
        // Consecutive ticks of one link are uncorrelated (lag-1 correlation within 4 standard
        // errors of 0).
        let d: Vec<f64> = (0..n).map(|k| delta(1, 2, 1, k, wide)).collect();
        let m = d.iter().sum::<f64>() / n as f64;
        let var = d.iter().map(|x| (x - m) * (x - m)).sum::<f64>();
        let lag1 = d.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / var;
        eprintln!(
            "KS across seeds N(0.45, 0.2²): D = {across_seeds:.5}; lag-1 correlation over ticks {lag1:+.5}"
        );
        assert!(across_seeds < critical, "across seeds D = {across_seeds}");
        assert!(
            lag1.abs() < 4.0 / (n as f64).sqrt(),
            "lag-1 correlation {lag1}"
        );
        // The untruncated law N(0.45, 0.2²) is rejected by the same test: the truncation is seen.
        let mut x: Vec<f64> = (0..n).map(|k| delta(1, 2, 1, k, wide)).collect();
        x.sort_by(f64::total_cmp);
        let untruncated = x
            .iter()
            .enumerate()
            .map(|(i, &v)| (phi_cdf((v - 0.45) / 0.2) - i as f64 / n as f64).abs())
            .fold(0.0, f64::max);
        assert!(untruncated > critical, "untruncated D = {untruncated}");
    }

    #[test]
    fn zero_sigma_gives_the_mean_exactly() {
        let law = TruncatedNormal::new(0.45, 0.0);
        for k in 0..100 {
            assert_eq!(delta(9, 2, 1, k, law), 0.45);
        }
        assert_eq!(law.expectation(), 0.45);
        let schedule = Schedule::from_entries(vec![entry(2, Some(1), 0.45, 0.0, 0.0, None)]);
        let s = fade(9, &schedule, 2, 1, 17, 0.017, &broadcast());
        assert_eq!(s.delta, 0.45);
        assert_eq!(s.received.x, 0.45 * 1.5);
    }

    #[test]
    fn leader_links_are_clean() {
        // Even an (invalid) entry naming the leader does not fade its links.
        let schedule = Schedule::from_entries(vec![
            entry(0, None, 0.45, 0.2, 0.0, None),
            entry(0, Some(1), 0.3, 0.0, 0.0, None),
        ]);
        for tick in 0..100 {
            assert_eq!(schedule.at(LEADER, 1, tick as f64 * 0.01), None);
            let s = fade(
                5,
                &schedule,
                LEADER,
                1,
                tick,
                tick as f64 * 0.01,
                &broadcast(),
            );
            assert_eq!((s.faded, s.valid, s.delta, s.delta_mean), (0, 1, 1.0, 1.0));
            assert_eq!(s.received, s.sent);
            assert_eq!(s.sent, broadcast());
        }
    }

    #[test]
    fn the_schedule_respects_start_end_and_order() {
        let schedule = Schedule::from_entries(vec![
            entry(2, Some(1), 0.45, 0.05, 8.0, Some(12.0)),
            entry(2, None, 0.7, 0.1, 10.0, None),
            entry(1, None, 0.3, 0.0, 0.0, None),
        ]);
        assert_eq!(schedule.at(2, 1, 7.999), None);
        let on = schedule.at(2, 1, 8.0).unwrap();
        assert_eq!((on.law, on.entry), (TruncatedNormal::new(0.45, 0.05), 0));
        // First match wins while both act.
        assert_eq!(schedule.at(2, 1, 11.0).unwrap().entry, 0);
        // End is exclusive; the later entry takes over.
        assert_eq!(schedule.at(2, 1, 12.0).unwrap().entry, 1);
        assert_eq!(schedule.at(2, 3, 9.0), None);
        assert_eq!(
            schedule.at(2, 3, 10.0).unwrap().law,
            TruncatedNormal::new(0.7, 0.1)
        );
        // `to = None` covers every receiver of the sender, from t = 0.
        for to in [2, 3, 4] {
            assert_eq!(schedule.at(1, to, 0.0).unwrap().entry, 2);
        }
        assert_eq!(schedule.at(3, 1, 100.0), None);
        let before = fade(1, &schedule, 2, 1, 7999, 7.999, &broadcast());
        assert_eq!(
            (before.faded, before.delta, before.delta_mean),
            (0, 1.0, 1.0)
        );
        assert_eq!(before.received, before.sent);
        let after = fade(1, &schedule, 2, 1, 8000, 8.0, &broadcast());
        assert_eq!((after.faded, after.valid, after.delta_mean), (1, 1, 0.45));
        assert_ne!(after.delta, 1.0);
    }

    #[test]
    fn fading_multiplies_exactly_the_listed_fields() {
        let sent = broadcast();
        let d = 0.375; // exact in binary: products are exact too
        let r = fade_broadcast(d, &sent);
        let expected = Broadcast {
            x: d * sent.x,
            y: d * sent.y,
            phi: d * sent.phi,
            v: d * sent.v,
            w: d * sent.w,
            vel: [d * sent.vel[0], d * sent.vel[1]],
            acc: [d * sent.acc[0], d * sent.acc[1]],
            psi: sent.psi,
            health: sent.health,
            fault_estimate: sent.fault_estimate,
            slot: sent.slot,
            team: sent.team,
        };
        assert_eq!(r, expected);
        // And through `fade`, with the δ it reports.
        let schedule = Schedule::from_entries(vec![entry(2, Some(1), 0.45, 0.2, 0.0, None)]);
        let s = fade(11, &schedule, 2, 1, 3, 0.003, &sent);
        assert_eq!(s.sent, sent);
        assert_eq!(s.received, fade_broadcast(s.delta, &sent));
        assert_eq!((s.from, s.to), (2, 1));
    }

    #[test]
    fn schedule_from_a_parsed_scenario() {
        let text = r#"
            name = "fading-2to1"
            duration_s = 20.0

            [leader]
            path = { kind = "circle", speed = 1.35, omega = 0.5 }

            [[followers]]
            id = 1

            [[followers]]
            id = 2

            [[fading]]
            from = 2
            to = 1
            mean = 0.45
            sigma = 0.05
            start_s = 8.0
        "#;
        let scenario = Scenario::parse(text, Path::new("t.toml")).expect("parses");
        scenario.validate(Path::new("t.toml")).expect("valid");
        let schedule = Schedule::new(&scenario);
        let links = scenario.links();
        assert_eq!(links, vec![(0, 1), (0, 2), (2, 1), (1, 2)]);
        let period = scenario.timing.control_period_s;
        let onset: Vec<Option<u64>> = links
            .iter()
            .map(|&(from, to)| {
                (0..scenario.ticks()).find(|&k| schedule.at(from, to, k as f64 * period).is_some())
            })
            .collect();
        assert_eq!(onset, vec![None, None, Some(8000), None]);
        let imp = schedule.at(2, 1, 19.999).unwrap();
        assert_eq!(imp.law, TruncatedNormal::new(0.45, 0.05));
        assert_eq!(imp.entry, 0);
    }
}
