//! The filter's random numbers: a small, seeded, portable generator, so that a run is a pure
//! function of its seed on every platform and no `rand` dependency is needed.
//!
//! - Bits: xoshiro256++ (Blackman and Vigna, 2019), 256 bits of state, period 2^256 - 1.
//! - Seeding: the four state words are four outputs of splitmix64 started at the seed, the
//!   seeding the xoshiro authors recommend (it never yields the all-zero state in practice
//!   and decorrelates nearby seeds).
//! - Uniform: the top 53 bits scaled into [0, 1).
//! - Normal: Marsaglia's polar method (Box-Muller without the sine and cosine), keeping the
//!   second value of each accepted pair for the next call.

/// A seeded xoshiro256++ generator with uniform and standard-normal draws.
#[derive(Debug, Clone, PartialEq)]
pub struct Rng {
    s: [u64; 4],
    spare: Option<f64>,
}

impl Rng {
    /// A generator whose whole stream is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        let mut state = seed;
        let mut next = || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Self::from_state([next(), next(), next(), next()])
    }

    /// A generator started at a raw xoshiro state (must not be all zero).
    pub fn from_state(s: [u64; 4]) -> Self {
        assert!(s != [0; 4], "xoshiro256++ needs a non-zero state");
        Self { s, spare: None }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A uniform draw in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard-normal draw (mean 0, variance 1).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let m = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * m);
                return u * m;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moments(mut draw: impl FnMut() -> f64, n: usize) -> (f64, f64) {
        let (mut sum, mut sq) = (0.0, 0.0);
        for _ in 0..n {
            let x = draw();
            sum += x;
            sq += x * x;
        }
        let mean = sum / n as f64;
        (mean, sq / n as f64 - mean * mean)
    }

    #[test]
    fn xoshiro_matches_the_reference_first_outputs() {
        // Reference: the C code at prng.di.unimi.it with s = {1, 2, 3, 4}.
        let mut r = Rng::from_state([1, 2, 3, 4]);
        assert_eq!(r.next_u64(), 41_943_041);
        assert_eq!(r.next_u64(), 58_720_359);
        assert_eq!(r.next_u64(), 3_588_806_011_781_223);
    }

    #[test]
    fn uniform_has_the_moments_of_u01() {
        let mut r = Rng::new(7);
        let (mean, var) = moments(|| r.uniform(), 200_000);
        // Standard errors: 0.00065 for the mean, 0.00019 for the variance.
        assert!((mean - 0.5).abs() < 0.003, "{mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.001, "{var}");
    }

    #[test]
    fn normal_has_mean_zero_and_unit_variance() {
        let mut r = Rng::new(11);
        let (mean, var) = moments(|| r.normal(), 200_000);
        // Standard errors: 0.0022 for the mean, 0.0032 for the variance.
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.015, "{var}");
        let mut r = Rng::new(11);
        let beyond_2 = (0..200_000).filter(|_| r.normal().abs() > 2.0).count();
        let frac = beyond_2 as f64 / 200_000.0;
        assert!((frac - 0.0455).abs() < 0.003, "{frac}");
    }

    #[test]
    fn the_same_seed_gives_the_same_stream() {
        let (mut a, mut b, mut c) = (Rng::new(3), Rng::new(3), Rng::new(4));
        for _ in 0..100 {
            let x = a.normal();
            assert_eq!(x.to_bits(), b.normal().to_bits());
            assert_ne!(x.to_bits(), c.normal().to_bits());
        }
    }
}
