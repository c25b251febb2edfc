//! A small deterministic generator (SplitMix64, Steele, Lea and Flood 2014),
//! so that the phantom, the verification problems and the tests give the
//! same numbers whatever the version of a random-number crate.

/// SplitMix64: the state advances by the golden-ratio increment, and each
/// output is the state through a fixed bijective mixing function.
pub struct SplitMix(pub u64);

impl SplitMix {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}
