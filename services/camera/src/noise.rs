//! Sensor noise: Poisson shot noise on the expected signal (gain 1 e-/DN), Gaussian read
//! noise, rounding and clipping to 8 bits (docs/control.md §7).
//!
//! Background pixels far from every spot all have the same distribution, so their values are
//! drawn once into a table of independent samples at construction; each frame copies a
//! contiguous stretch of it starting at a random offset. Within a frame every background
//! pixel is therefore an independent draw of the exact distribution; across frames the far
//! background repeats shifted. Pixels near spots (every pixel the detector measures a
//! centroid on) are drawn fresh for every frame.

use keepsight_config::SyntheticCameraConfig;
use rand::Rng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal, Poisson};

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
        let samples = (0..2 * frame_px)
            .map(|_| noise.sample(background_dn, rng))
            .collect();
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
mod tests {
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
