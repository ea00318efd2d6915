//! Reproducible random streams: each sample's stream is derived from
//! (campaign seed, sample index) alone, so results do not depend on thread
//! count, sharding or order. xoshiro256++ (Blackman & Vigna 2019), seeded
//! by SplitMix64; normal deviates by the Box–Muller transform with `libm`,
//! so the same seed gives the same bits on every machine.

/// One sample's stream.
#[derive(Debug, Clone)]
pub struct Stream {
    s: [u64; 4],
    spare: Option<f64>,
}

fn splitmix(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Stream {
    /// The stream of sample `index` of the campaign with `seed`.
    pub fn new(seed: u64, index: u64) -> Stream {
        let mut x = seed ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let s = [splitmix(&mut x), splitmix(&mut x), splitmix(&mut x), splitmix(&mut x)];
        Stream { s, spare: None }
    }

    /// 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let out = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        out
    }

    /// Uniform on (0, 1): 53 random bits, never 0.
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// A standard normal deviate (Box–Muller, both values used).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = libm::sqrt(-2.0 * libm::log(u1));
        let (s, c) = libm::sincos(2.0 * core::f64::consts::PI * u2);
        self.spare = Some(r * s);
        r * c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_distinct_and_normal() {
        let a: Vec<f64> = (0..5).map(|_| Stream::new(7, 3).normal()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(Stream::new(7, 3).next_u64(), Stream::new(7, 4).next_u64());
        // Moments of 2e5 deviates: mean 0 ± 4σ/√n, variance 1 ± 4√(2/n),
        // kurtosis 3 ± 4√(96/n).
        let mut s = Stream::new(1, 0);
        let n = 200_000;
        let z: Vec<f64> = (0..n).map(|_| s.normal()).collect();
        let m = z.iter().sum::<f64>() / n as f64;
        let v = z.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64;
        let k = z.iter().map(|x| (x - m).powi(4)).sum::<f64>() / n as f64 / (v * v);
        let nf = n as f64;
        assert!(m.abs() < 4.0 / nf.sqrt(), "mean {m}");
        assert!((v - 1.0).abs() < 4.0 * (2.0 / nf).sqrt(), "variance {v}");
        assert!((k - 3.0).abs() < 4.0 * (96.0 / nf).sqrt(), "kurtosis {k}");
    }
}
