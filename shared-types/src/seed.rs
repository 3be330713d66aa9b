//! Seed derivation: every random stream in quadsim is a ChaCha stream keyed by a base seed and
//! an index path, never by a clock, a thread or a worker id.
//!
//! `derive(base, &[iteration, direction, sign])` and `derive(base, &[episode])` give independent
//! 64-bit seeds; [`rng`] turns one into a `ChaCha8Rng`. The mixing is SplitMix64's finalizer,
//! applied per path element, so paths of different lengths and orders do not collide in practice.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Domain tags keep streams for different purposes apart even when their indices agree.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Terrain heights of an episode.
    Terrain = 1,
    /// Randomized dynamics (masses, friction) of an episode.
    Dynamics = 2,
    /// Exploration noise of an ARS iteration.
    Exploration = 3,
    /// Anything an episode's scenario draws (ball timing, start jitter).
    Scenario = 4,
    /// Resampling in a study's statistics (bootstrap, Monte-Carlo permutations).
    Statistics = 5,
}

fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A 64-bit seed derived from `base`, a purpose and an index path.
pub fn derive(base: u64, stream: Stream, path: &[u64]) -> u64 {
    let mut s = mix(base ^ mix(stream as u64));
    for (depth, &p) in path.iter().enumerate() {
        s = mix(s ^ mix(p.wrapping_add((depth as u64 + 1) << 56)));
    }
    s
}

/// The ChaCha8 stream for a derived seed.
pub fn rng(base: u64, stream: Stream, path: &[u64]) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(derive(base, stream, path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_differ() {
        let a = derive(7, Stream::Terrain, &[1, 2]);
        let b = derive(7, Stream::Terrain, &[2, 1]);
        let c = derive(7, Stream::Dynamics, &[1, 2]);
        let d = derive(7, Stream::Terrain, &[1, 2, 0]);
        assert!(a != b && a != c && a != d && b != c);
        assert_eq!(a, derive(7, Stream::Terrain, &[1, 2]));
    }

    /// The mixing is SplitMix64's (its first output from state 0 is the reference vector), and
    /// the derived seeds are frozen: a change here changes every episode of every run, and with
    /// them every hash the README prints.
    #[test]
    fn seeds_are_frozen() {
        assert_eq!(mix(0), 0xe220_a839_7b1d_cdaf, "SplitMix64 reference");
        let got = [
            derive(0, Stream::Terrain, &[]),
            derive(7, Stream::Terrain, &[1, 2]),
            derive(5, Stream::Exploration, &[3, 1, 0]),
            derive(u64::MAX, Stream::Scenario, &[u64::MAX]),
        ];
        assert_eq!(
            got,
            [
                0x5e41_ab08_7439_611e,
                0xd0f2_cb66_69ef_edd5,
                0x7e39_c911_7105_a079,
                0xc511_4c5b_6489_810e,
            ]
        );
    }
}
