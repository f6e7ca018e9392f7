//! The exact distribution of one 8-bit sample of a pixel (docs/control.md §7): Poisson shot
//! noise on the expected value, plus Gaussian read noise, rounded and clipped to 0..=255.
//!
//! [`PixelNoise::sample`] draws from it by simulation (a Poisson draw, a normal draw); this
//! module computes its 256 probabilities once and draws by inverse transform, one uniform
//! number and a short table walk per pixel. The background table of a frame's far pixels
//! (two frames of samples, ~600 000 at 640x480) is drawn this way: the same distribution,
//! several times faster than simulating every sample, which was most of the camera's
//! start-up.

use super::PixelNoise;
use rand::Rng;
use rand::rngs::StdRng;

/// Entries of the guide table that gives the inverse transform its starting index.
const GUIDE_LEN: usize = 1024;

/// Poisson terms further than this many standard deviations from the mean are left out
/// (their mass is below 1e-20).
const POISSON_SPAN_SD: f64 = 12.0;

/// The distribution of one 8-bit sample of a pixel of a given expected value.
#[derive(Debug, Clone)]
pub struct PixelDistribution {
    /// `cdf[k]` = P(sample <= k); `cdf[255]` is exactly 1.
    cdf: [f64; 256],
    /// `guide[j]` = the smallest k with `cdf[k] > j / GUIDE_LEN`.
    guide: [u8; GUIDE_LEN],
}

impl PixelDistribution {
    /// The distribution of `noise.sample(mean_dn, _)`.
    pub fn new(noise: &PixelNoise, mean_dn: f64) -> Self {
        let mut pmf = [0.0f64; 256];
        for (value, p) in shot_terms(noise.shot_noise, mean_dn) {
            match noise.read.map(|n| n.std_dev()).filter(|&s| s > 0.0) {
                None => pmf[clip(value.round())] += p,
                Some(sd) => add_read_noise(&mut pmf, value, sd, p),
            }
        }
        let total: f64 = pmf.iter().sum();
        let mut cdf = [0.0f64; 256];
        let mut acc = 0.0;
        for (c, p) in cdf.iter_mut().zip(pmf) {
            acc += p / total;
            *c = acc.min(1.0);
        }
        cdf[255] = 1.0;
        let mut guide = [0u8; GUIDE_LEN];
        let mut k = 0usize;
        for (j, g) in guide.iter_mut().enumerate() {
            let u = j as f64 / GUIDE_LEN as f64;
            while cdf[k] <= u && k < 255 {
                k += 1;
            }
            *g = k as u8;
        }
        PixelDistribution { cdf, guide }
    }

    /// P(sample = `k`).
    pub fn probability(&self, k: u8) -> f64 {
        let k = k as usize;
        self.cdf[k] - if k == 0 { 0.0 } else { self.cdf[k - 1] }
    }

    /// One sample: the smallest k with `cdf[k] > u` for a uniform u in [0, 1).
    pub fn sample(&self, rng: &mut StdRng) -> u8 {
        let u: f64 = rng.random();
        let mut k = self.guide[(u * GUIDE_LEN as f64) as usize] as usize;
        while self.cdf[k] <= u && k < 255 {
            k += 1;
        }
        k as u8
    }
}

/// The pixel's value before read noise, with its probability: the Poisson counts around
/// `mean_dn` with shot noise, else `mean_dn` itself.
fn shot_terms(shot_noise: bool, mean_dn: f64) -> Vec<(f64, f64)> {
    if !shot_noise || mean_dn <= 0.0 {
        return vec![(mean_dn, 1.0)];
    }
    let span = POISSON_SPAN_SD * mean_dn.sqrt() + POISSON_SPAN_SD;
    let lo = (mean_dn - span).max(0.0).floor() as u64;
    let hi = (mean_dn + span).ceil() as u64;
    (lo..=hi)
        .map(|n| {
            let n_f = n as f64;
            let log_p = n_f * mean_dn.ln() - mean_dn - libm::lgamma(n_f + 1.0);
            (n_f, log_p.exp())
        })
        .collect()
}

/// Adds, with weight `p`, the distribution of `round(value + N(0, sd²))` clipped to
/// 0..=255: bin k takes the normal's mass between k - 0.5 and k + 0.5 (bin 0 everything
/// below 0.5, bin 255 everything from 254.5).
fn add_read_noise(pmf: &mut [f64; 256], value: f64, sd: f64, p: f64) {
    let below = |edge: f64| 0.5 * libm::erfc((value - edge) / (sd * core::f64::consts::SQRT_2));
    let mut last = 0.0;
    for (k, bin) in pmf.iter_mut().enumerate() {
        let upper = if k == 255 { 1.0 } else { below(k as f64 + 0.5) };
        *bin += p * (upper - last).max(0.0);
        last = upper;
    }
}

/// A rounded value clipped to a bin index, as `PixelNoise::sample` clips.
fn clip(rounded: f64) -> usize {
    rounded.clamp(0.0, 255.0) as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use keepsight_config::SyntheticCameraConfig;
    use rand::SeedableRng;

    fn noise(shot_noise: bool, read_noise_dn: f64) -> PixelNoise {
        PixelNoise::new(&SyntheticCameraConfig {
            shot_noise,
            read_noise_dn,
            ..Default::default()
        })
    }

    /// Frequencies of `draws` simulated samples (the reference: `PixelNoise::sample`).
    fn simulated(noise: &PixelNoise, mean_dn: f64, draws: usize) -> Vec<f64> {
        let mut rng = StdRng::seed_from_u64(11);
        let mut counts = vec![0.0; 256];
        for _ in 0..draws {
            counts[noise.sample(mean_dn, &mut rng) as usize] += 1.0;
        }
        counts.iter().map(|c| c / draws as f64).collect()
    }

    #[test]
    fn probabilities_match_the_simulated_pixel() {
        let draws = 400_000;
        for (shot, read, mean) in [(true, 2.0, 12.0), (true, 0.0, 3.5), (false, 1.5, 0.3)] {
            let n = noise(shot, read);
            let dist = PixelDistribution::new(&n, mean);
            let freq = simulated(&n, mean, draws);
            for k in 0..=255u8 {
                let p = dist.probability(k);
                // Binomial standard error of the frequency, plus a floor for empty bins.
                let se = (p * (1.0 - p) / draws as f64).sqrt();
                let diff = (freq[k as usize] - p).abs();
                assert!(
                    diff <= 5.0 * se + 1e-5,
                    "shot {shot} read {read} mean {mean}: P({k}) = {p}, simulated {}",
                    freq[k as usize]
                );
            }
        }
    }

    #[test]
    fn clipping_puts_the_tails_in_the_end_bins() {
        // Mean 0 with read noise: half of it rounds below 0.5... and lands in bin 0.
        let dist = PixelDistribution::new(&noise(false, 4.0), 0.0);
        assert!(
            (dist.probability(0) - 0.5 - (0.5 - 0.5 * libm::erfc(0.5 / (4.0 * 2f64.sqrt())))).abs()
                < 1e-12
        );
        let bright = PixelDistribution::new(&noise(true, 2.0), 255.0);
        assert!(bright.probability(255) > 0.45);
        let sum: f64 = (0..=255u8).map(|k| bright.probability(k)).sum();
        assert!((sum - 1.0).abs() < 1e-12);
    }

    #[test]
    fn noiseless_and_huge_noise_settings_stay_a_distribution() {
        let exact = PixelDistribution::new(&noise(false, 0.0), 12.4);
        assert_eq!(exact.probability(12), 1.0);
        let mut rng = StdRng::seed_from_u64(1);
        assert!((0..1000).all(|_| exact.sample(&mut rng) == 12));
        let wild = PixelDistribution::new(&noise(true, 1e300), 255.0);
        let sum: f64 = (0..=255u8).map(|k| wild.probability(k)).sum();
        assert!((sum - 1.0).abs() < 1e-9, "{sum}");
        assert!((0..1000).all(|_| {
            let v = wild.sample(&mut rng);
            v == 0 || v == 255
        }));
    }

    #[test]
    fn inverse_transform_samples_have_the_distribution() {
        let n = noise(true, 2.0);
        let dist = PixelDistribution::new(&n, 12.0);
        let mut rng = StdRng::seed_from_u64(5);
        let draws = 400_000;
        let mut counts = vec![0.0; 256];
        for _ in 0..draws {
            counts[dist.sample(&mut rng) as usize] += 1.0;
        }
        for k in 0..=255u8 {
            let p = dist.probability(k);
            let se = (p * (1.0 - p) / draws as f64).sqrt();
            assert!(
                (counts[k as usize] / draws as f64 - p).abs() <= 5.0 * se + 1e-5,
                "bin {k}"
            );
        }
    }
}
