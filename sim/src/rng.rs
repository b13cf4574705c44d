//! Seeded noise for every emulated sensor: xoshiro256** with SplitMix64 seeding and
//! Box–Muller Gaussians. Our own code, so the same seed gives the same stream on every
//! platform and every dependency version.

/// The independent noise streams of one seed, one per consumer, so that adding a
/// consumer or drawing more from one never shifts another's numbers. Not parameters:
/// changing an id only reshuffles the noise, which the seed already does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// The operator's upper-arm IMU (bias and noise).
    UpperArmImu = 101,
    /// The operator's forearm IMU.
    ForearmImu = 102,
    /// The operator's hand IMU (orientation and swivel teleoperation).
    HandImu = 103,
    /// The upper-arm IMU's turn-on constants (accelerometer bias and scale, hard iron).
    UpperArmImuTurnOn = 104,
    /// The forearm IMU's turn-on constants.
    ForearmImuTurnOn = 105,
    /// The hand IMU's turn-on constants.
    HandImuTurnOn = 106,
    /// The wrist F/T sensor's bias and noise.
    FtSensor = 301,
    /// Where each bunch's berries sit.
    BunchBerries = 501,
    /// The perception model's wrist-camera estimate noise.
    Perception = 601,
    /// The head camera's detection noise: its own stream, so the number of head views
    /// (a search) does not shift the wrist camera's noise.
    HeadPerception = 602,
    /// The operator's body (tremor phases).
    OperatorBody = 701,
    /// The operator's decisions (reaction times, endpoint scatter, missed presses).
    OperatorPolicy = 702,
    /// The arm motion of a reference IMU recording (`operator::reference`).
    ReferenceMotion = 801,
}

impl From<Stream> for u64 {
    fn from(s: Stream) -> u64 {
        s as u64
    }
}

/// A deterministic random stream.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
    spare_normal: Option<u64>,
}

impl Rng {
    /// A stream from a seed; `stream` separates independent consumers of one seed.
    pub fn new(seed: u64, stream: impl Into<u64>) -> Self {
        let stream: u64 = stream.into();
        let mut x = seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let mut next = || {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Self {
            s: [next(), next(), next(), next()],
            spare_normal: None,
        }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal N(0, 1).
    pub fn normal(&mut self) -> f64 {
        if let Some(bits) = self.spare_normal.take() {
            return f64::from_bits(bits);
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare_normal = Some((r * s).to_bits());
        r * c
    }

    /// A vector of three independent N(0, σ²).
    pub fn normal3(&mut self, sigma: f64) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(
            self.normal() * sigma,
            self.normal() * sigma,
            self.normal() * sigma,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::Rng;

    /// Same seed ⇒ same stream; another stream ⇒ another sequence; moments of N(0,1).
    #[test]
    fn deterministic_and_normal() {
        let (mut a, mut b, mut c) = (Rng::new(7, 1u64), Rng::new(7, 1u64), Rng::new(7, 2u64));
        let xs: Vec<f64> = (0..20_000).map(|_| a.normal()).collect();
        let ys: Vec<f64> = (0..20_000).map(|_| b.normal()).collect();
        assert_eq!(xs, ys);
        assert_ne!(xs[0], c.normal());
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.03,
            "mean {mean}, var {var}"
        );
    }
}
