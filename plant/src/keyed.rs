//! Keyed random streams: every random number of a run comes from a generator that is a pure
//! function of (scenario seed, domain, keys) — measurement noise of (vehicle, tick), fading of
//! (link, tick), a campaign draw of (draw, quantity).
//!
//! Why keyed and not one sequential generator: a run must be reproducible to the bit whatever
//! the order in which processes serve their cars and links, and a replay of one tick must not
//! depend on how many draws came before it. The domain tag keeps the consumers of one seed on
//! unrelated streams.

use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

/// The splitmix64 finalizer (Steele, Lea & Flood 2014): a bijective mix of 64 bits.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The 64-bit key of (seed, domain, keys): `seed ^ domain`, then each key, chained through
/// [`splitmix64`]. Each step is a bijection, so for a fixed seed distinct key lists of one
/// length give distinct intermediate states.
pub fn key(seed: u64, domain: u64, keys: &[u64]) -> u64 {
    keys.iter()
        .fold(splitmix64(seed ^ domain), |h, &k| splitmix64(h ^ k))
}

/// The generator of (seed, domain, keys): a fresh [`Xoshiro256PlusPlus`] seeded with [`key`].
pub fn stream(seed: u64, domain: u64, keys: &[u64]) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(key(seed, domain, keys))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chain_is_the_nested_finalizer() {
        let (s, d) = (7, 0x1234);
        assert_eq!(
            key(s, d, &[3, 9]),
            splitmix64(splitmix64(splitmix64(s ^ d) ^ 3) ^ 9)
        );
        assert_ne!(key(s, d, &[3, 9]), key(s, d, &[9, 3]));
    }
}
