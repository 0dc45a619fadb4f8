//! The one seeded hash of mb2c, so that every derived seed and checksum is computed the same way.
//!
//! - [`splitmix64`]: one step of SplitMix64 (Steele, Lea & Flood 2014; the constants of Vigna's
//!   reference `splitmix64.c`): unrelated-looking outputs for neighbouring inputs. Seeds derived
//!   from a seed and an index (a step, a day, a retraining) use it.
//! - [`mix64`]: its finaliser alone (the step without the golden-ratio increment).
//! - [`fnv1a`]: FNV-1a, 64 bit, over bytes: purpose names of seeds, and model-file checksums (it
//!   catches flipped or shifted bytes; it is no authenticity check).

/// The golden-ratio increment of SplitMix64.
pub const GOLDEN_GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

/// SplitMix64's finaliser (variant 13 of Stafford's mixers).
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// One SplitMix64 step: the state advanced by [`GOLDEN_GAMMA`], then [`mix64`].
pub fn splitmix64(x: u64) -> u64 {
    mix64(x.wrapping_add(GOLDEN_GAMMA))
}

/// FNV-1a, 64 bit.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // Vigna's splitmix64.c seeded with 1234567: the state advances by the gamma each call.
        let expected = [6_457_827_717_110_365_317u64, 3_203_168_211_198_807_973, 9_817_491_932_198_370_423];
        let mut state = 1_234_567u64;
        for e in expected {
            assert_eq!(splitmix64(state), e);
            state = state.wrapping_add(GOLDEN_GAMMA);
        }
    }

    #[test]
    fn fnv1a_matches_the_published_test_vectors() {
        // From the FNV reference test suite (Noll): "", "a", "foobar".
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
