//! The project's one pseudo-random number generator: SplitMix64 (Steele, Lea & Flood,
//! "Fast splittable pseudorandom number generators", OOPSLA 2014; reference code by
//! S. Vigna, <https://prng.di.unimi.it/splitmix64.c>).
//!
//! Every random quantity in the simulator (e.g. the rail-irregularity phases) is drawn from
//! this generator, never from an external crate, so that a seed means the same numbers on
//! every platform and every Rust version: the algorithm is wrapping integer arithmetic only,
//! and [`SplitMix64::next_f64`] is an exact integer-to-float conversion. It is not
//! cryptographic; its 64-bit state is plenty for seeded, reproducible studies.

/// SplitMix64: a 64-bit state advanced by a Weyl increment, output through a mixing function.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// Golden-ratio Weyl increment of the reference algorithm.
    const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

    /// A generator whose stream is fully determined by `seed` (any value, including 0).
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 uniformly distributed bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(Self::GAMMA);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1): the top 53 bits scaled by 2⁻⁵³ (exact, so platform-independent).
    pub fn next_f64(&mut self) -> f64 {
        const SCALE: f64 = 1.0 / (1u64 << 53) as f64;
        (self.next_u64() >> 11) as f64 * SCALE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn first_five(seed: u64) -> [u64; 5] {
        let mut rng = SplitMix64::new(seed);
        std::array::from_fn(|_| rng.next_u64())
    }

    #[test]
    fn seed_0_matches_reference() {
        // Outputs of the reference splitmix64.c for x = 0.
        assert_eq!(
            first_five(0),
            [
                0xE220_A839_7B1D_CDAF,
                0x6E78_9E6A_A1B9_65F4,
                0x06C4_5D18_8009_454F,
                0xF88B_B8A8_724C_81EC,
                0x1B39_896A_51A8_749B,
            ]
        );
    }

    #[test]
    fn seed_1234567_matches_reference() {
        assert_eq!(
            first_five(1_234_567),
            [
                6_457_827_717_110_365_317,
                3_203_168_211_198_807_973,
                9_817_491_932_198_370_423,
                4_593_380_528_125_082_431,
                16_408_922_859_458_223_821,
            ]
        );
    }

    #[test]
    fn next_f64_is_top_53_bits_in_unit_interval() {
        let mut a = SplitMix64::new(1_234_567);
        // 6457827717110365317 >> 11, times 2^-53.
        assert_eq!(a.next_f64(), 0.350_079_542_021_408_1);
        let mut b = a.clone();
        for _ in 0..10_000 {
            let u = a.next_f64();
            assert!((0.0..1.0).contains(&u));
            assert_eq!(u, (b.next_u64() >> 11) as f64 / 9_007_199_254_740_992.0);
        }
        // Extremes of the mapping.
        assert_eq!(
            (u64::MAX >> 11) as f64 / 9_007_199_254_740_992.0,
            1.0 - f64::EPSILON / 2.0
        );
    }

    #[test]
    fn mean_of_uniforms_is_one_half() {
        let mut rng = SplitMix64::new(42);
        let n = 100_000;
        let mean = (0..n).map(|_| rng.next_f64()).sum::<f64>() / n as f64;
        // Standard error 1/sqrt(12 n) ≈ 9.1e-4; allow 5 sigma.
        assert!((mean - 0.5).abs() < 4.6e-3, "mean {mean}");
    }
}
