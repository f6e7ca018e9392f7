//! Statistics of the fast noise against the exact Poisson + Gaussian model.

use super::*;
use rand::SeedableRng;

const N: usize = 200_000;

fn moments(v: &[u8]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().map(|&p| p as f64).sum::<f64>() / n;
    let var = v.iter().map(|&p| (p as f64 - mean).powi(2)).sum::<f64>() / n;
    (mean, var)
}

fn fast_samples(settings: &SyntheticCameraConfig, mean_dn: f64, seed: u64) -> Vec<u8> {
    let noise = FastNoise::new(settings, &mut StdRng::seed_from_u64(1));
    let mut out = vec![0u8; N];
    noise.fill(&vec![mean_dn; N], &mut out, &mut NormalStream::new(seed));
    out
}

#[test]
fn mean_and_variance_match_the_exact_model() {
    let settings = SyntheticCameraConfig::default();
    let exact = PixelNoise::new(&settings);
    let mut rng = StdRng::seed_from_u64(5);
    for mean_dn in [12.0, 40.0, 120.0, 200.0] {
        let (m_fast, v_fast) = moments(&fast_samples(&settings, mean_dn, 9));
        let exact_samples: Vec<u8> = (0..N).map(|_| exact.sample(mean_dn, &mut rng)).collect();
        let (m_exact, v_exact) = moments(&exact_samples);
        // Analytic: mean = mean_dn, variance = mean_dn + read² + 1/12 (rounding).
        let v_model = mean_dn + 4.0 + 1.0 / 12.0;
        let sd_of_mean = (v_model / N as f64).sqrt();
        // The variance estimate's sd is about v sqrt(2 / N) (0.3 % here); allow 1.5 %.
        for (m, v, which) in [(m_fast, v_fast, "fast"), (m_exact, v_exact, "exact")] {
            assert!(
                (m - mean_dn).abs() < 5.0 * sd_of_mean,
                "{which} at {mean_dn}: mean {m}"
            );
            assert!(
                (v / v_model - 1.0).abs() < 0.015,
                "{which} at {mean_dn}: variance {v} vs {v_model}"
            );
        }
    }
}

#[test]
fn successive_pixels_are_uncorrelated() {
    // Window rows are consecutive in the stream, so lag 1 is a horizontal neighbour and a
    // lag of the window width a vertical one: check every lag up to 64.
    let v = fast_samples(&SyntheticCameraConfig::default(), 40.0, 3);
    let (mean, var) = moments(&v);
    let limit = 5.0 / (N as f64).sqrt(); // 5 standard errors of a correlation estimate
    for lag in 1..=64 {
        let c = v
            .iter()
            .zip(&v[lag..])
            .map(|(&a, &b)| (a as f64 - mean) * (b as f64 - mean))
            .sum::<f64>()
            / ((N - lag) as f64 * var);
        assert!(c.abs() < limit, "lag {lag}: correlation {c}");
    }
}

#[test]
fn streams_are_deterministic_per_seed_and_differ_between_seeds() {
    let s = SyntheticCameraConfig::default();
    assert_eq!(fast_samples(&s, 50.0, 7), fast_samples(&s, 50.0, 7));
    assert_ne!(fast_samples(&s, 50.0, 7), fast_samples(&s, 50.0, 8));
}

#[test]
fn noiseless_fast_settings_give_exact_values() {
    let settings = SyntheticCameraConfig {
        shot_noise: false,
        read_noise_dn: 0.0,
        ..Default::default()
    };
    let noise = FastNoise::new(&settings, &mut StdRng::seed_from_u64(1));
    assert_eq!(noise.sample(12.4, 2.5), 12);
    assert_eq!(noise.sample(300.0, -1.0), 255);
}
