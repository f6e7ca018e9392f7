//! Sensor noise: Poisson shot noise on the expected signal (gain 1 e-/DN), Gaussian read
//! noise, rounding and clipping to 8 bits (docs/control.md §7).
//!
//! Background pixels far from every spot all have the same distribution, so their values are
//! drawn once (by inverse transform of that exact distribution, see [`distribution`]) into a
//! table of independent samples at construction; each frame copies a contiguous stretch of it starting at a random offset.
//! Within a frame every background pixel is therefore an independent draw of the exact
//! distribution; across frames the far background repeats shifted.
//!
//! Pixels near spots (every pixel the detector measures a centroid on) are drawn fresh for
//! every frame by [`FastNoise`]: the expected value plus a Gaussian deviate with the
//! variance of shot plus read noise, `mean + sqrt(mean + read²) z`, z taken from a table of
//! standardized normal samples by a SplitMix64 stream seeded per frame. That keeps each
//! pixel's mean and variance exact and the pixels independent (the stream's successive
//! 12-bit indices are independent); it drops only the Poisson skewness, 1/sqrt(mean) of a
//! spot pixel's standard deviation, which the centroid (first moments) does not see. It
//! costs a few nanoseconds per pixel instead of a Poisson draw's tens.
use keepsight_config::SyntheticCameraConfig;
use rand::Rng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal, Poisson};

pub mod distribution;
pub use distribution::PixelDistribution;

/// Per-pixel noise model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelNoise {
    shot_noise: bool,
    read: Option<Normal<f64>>,
}

impl PixelNoise {
    /// The noise the synthetic-camera settings describe.
    pub fn new(settings: &SyntheticCameraConfig) -> Self {
        PixelNoise {
            shot_noise: settings.shot_noise,
            read: (settings.read_noise_dn > 0.0)
                .then(|| Normal::new(0.0, settings.read_noise_dn).expect("finite read noise")),
        }
    }

    /// One 8-bit sample of a pixel whose expected value is `mean_dn`.
    pub fn sample(&self, mean_dn: f64, rng: &mut StdRng) -> u8 {
        let mut value = if self.shot_noise && mean_dn > 0.0 {
            Poisson::new(mean_dn).map_or(mean_dn, |p| p.sample(rng))
        } else {
            mean_dn
        };
        if let Some(read) = &self.read {
            value += read.sample(rng);
        }
        value.round().clamp(0.0, 255.0) as u8
    }
}

/// Standard-normal deviates in [`FastNoise`]'s table (a power of two; 12-bit indices).
pub const NORMAL_TABLE_LEN: usize = 4096;

/// Fast per-pixel noise with the mean and variance of [`PixelNoise`] (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct FastNoise {
    shot_noise: bool,
    read_var_dn2: f64,
    normals: Box<[f32]>,
}

impl FastNoise {
    /// The fast form of `settings`' noise; its normal table is drawn from `rng`.
    pub fn new(settings: &SyntheticCameraConfig, rng: &mut StdRng) -> Self {
        let mut z: Vec<f64> = (0..NORMAL_TABLE_LEN)
            .map(|_| rng.sample(rand_distr::StandardNormal))
            .collect();
        // Standardize exactly: mean 0, variance 1 over the table.
        let n = z.len() as f64;
        let mean = z.iter().sum::<f64>() / n;
        let sd = (z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        for v in &mut z {
            *v = (*v - mean) / sd;
        }
        FastNoise {
            shot_noise: settings.shot_noise,
            read_var_dn2: settings.read_noise_dn * settings.read_noise_dn,
            normals: z.into_iter().map(|v| v as f32).collect(),
        }
    }

    /// One 8-bit sample of a pixel whose expected value is `mean_dn`, with the deviate `z`.
    pub fn sample(&self, mean_dn: f64, z: f32) -> u8 {
        let shot = if self.shot_noise {
            mean_dn.max(0.0)
        } else {
            0.0
        };
        let sd = (shot + self.read_var_dn2).sqrt();
        (mean_dn + sd * f64::from(z)).round().clamp(0.0, 255.0) as u8
    }

    /// Writes a sample of each `means[i]` into `dst[i]`, deviates from `stream`.
    pub fn fill(&self, means: &[f64], dst: &mut [u8], stream: &mut NormalStream) {
        for (px, &mean) in dst.iter_mut().zip(means) {
            *px = self.sample(mean, self.normals[stream.next_index()]);
        }
    }
}

/// Independent 12-bit table indices from a SplitMix64 generator (five per 64-bit output).
#[derive(Debug, Clone)]
pub struct NormalStream {
    state: u64,
    bits: u64,
    left: u32,
}

impl NormalStream {
    /// A stream seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        NormalStream {
            state: seed,
            bits: 0,
            left: 0,
        }
    }

    /// The next index into a table of [`NORMAL_TABLE_LEN`] entries.
    pub fn next_index(&mut self) -> usize {
        if self.left == 0 {
            self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            self.bits = z ^ (z >> 31);
            self.left = 5;
        }
        let i = (self.bits & (NORMAL_TABLE_LEN as u64 - 1)) as usize;
        self.bits >>= 12;
        self.left -= 1;
        i
    }
}

/// A table of independent background samples, copied into frames at random offsets.
#[derive(Debug, Clone)]
pub struct BackgroundTable {
    samples: Vec<u8>,
    frame_px: usize,
}

impl BackgroundTable {
    /// Draws `2 * width * height` samples of a background pixel of level `background_dn`.
    pub fn new(
        width_px: u32,
        height_px: u32,
        background_dn: f64,
        noise: &PixelNoise,
        rng: &mut StdRng,
    ) -> Self {
        let frame_px = width_px as usize * height_px as usize;
        let pixel = PixelDistribution::new(noise, background_dn);
        let samples = (0..2 * frame_px).map(|_| pixel.sample(rng)).collect();
        BackgroundTable { samples, frame_px }
    }

    /// Fills the `width_px` x `height_px` image in `dst` (rows `stride_bytes` apart) with
    /// background from a random offset of the table.
    pub fn fill(
        &self,
        dst: &mut [u8],
        width_px: u32,
        height_px: u32,
        stride_bytes: u32,
        rng: &mut StdRng,
    ) {
        let w = width_px as usize;
        let offset = rng.random_range(0..=self.samples.len() - self.frame_px);
        let src = &self.samples[offset..offset + self.frame_px];
        for (row, src_row) in src.chunks_exact(w).enumerate().take(height_px as usize) {
            let start = row * stride_bytes as usize;
            dst[start..start + w].copy_from_slice(src_row);
        }
    }
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod exact_tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn background_statistics_match_poisson_plus_read_noise() {
        let settings = SyntheticCameraConfig::default();
        let noise = PixelNoise::new(&settings);
        let mut rng = StdRng::seed_from_u64(3);
        let table = BackgroundTable::new(320, 240, settings.background_dn, &noise, &mut rng);
        let mut img = vec![0u8; 320 * 240];
        table.fill(&mut img, 320, 240, 320, &mut rng);
        let n = img.len() as f64;
        let mean = img.iter().map(|&p| p as f64).sum::<f64>() / n;
        let var = img.iter().map(|&p| (p as f64 - mean).powi(2)).sum::<f64>() / n;
        // Poisson(12) + N(0, 2²) + rounding: mean 12, variance 12 + 4 + 1/12.
        assert!((mean - 12.0).abs() < 0.05, "mean {mean}");
        assert!((var - 16.08).abs() < 0.4, "variance {var}");
    }

    #[test]
    fn noiseless_settings_give_exact_values() {
        let settings = SyntheticCameraConfig {
            shot_noise: false,
            read_noise_dn: 0.0,
            ..Default::default()
        };
        let noise = PixelNoise::new(&settings);
        let mut rng = StdRng::seed_from_u64(3);
        assert_eq!(noise.sample(12.4, &mut rng), 12);
        assert_eq!(noise.sample(300.0, &mut rng), 255);
    }
}
