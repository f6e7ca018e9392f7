//! Actuator model: velocity and acceleration limits, seeded multiplicative noise and
//! per-wheel slip of a differential drive.

use keepsight_config::PlantConfig;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

/// Moves `current` toward `target` by at most `max_delta`.
pub fn slew(current: f64, target: f64, max_delta: f64) -> f64 {
    current + (target - current).clamp(-max_delta, max_delta)
}

/// Seeded disturbances between the actuator velocity and the realized motion.
#[derive(Debug, Clone)]
pub struct Disturbance {
    rng: StdRng,
    noise: Option<Normal<f64>>,
    slip_fraction: f64,
    wheel_base_m: f64,
}

impl Disturbance {
    /// Noise and slip as configured, drawn from a generator seeded with `seed`.
    pub fn new(cfg: &PlantConfig, seed: u64) -> Self {
        let noise = (cfg.actuation_noise_fraction > 0.0)
            .then(|| Normal::new(0.0, cfg.actuation_noise_fraction).expect("validated sigma"));
        Disturbance {
            rng: StdRng::seed_from_u64(seed),
            noise,
            slip_fraction: cfg.wheel_slip_fraction,
            wheel_base_m: cfg.wheel_base_m,
        }
    }

    /// The (v, omega) the robot really moves with for one step, given the actuator's.
    pub fn realize(&mut self, v_mps: f64, omega_radps: f64) -> (f64, f64) {
        let (mut v, mut w) = (v_mps, omega_radps);
        if let Some(n) = self.noise {
            v *= 1.0 + n.sample(&mut self.rng);
            w *= 1.0 + n.sample(&mut self.rng);
        }
        if self.slip_fraction > 0.0 {
            let half = self.wheel_base_m / 2.0;
            let left = (v - w * half) * (1.0 - self.rng.random_range(0.0..self.slip_fraction));
            let right = (v + w * half) * (1.0 - self.rng.random_range(0.0..self.slip_fraction));
            v = (left + right) / 2.0;
            w = (right - left) / self.wheel_base_m;
        }
        (v, w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slew_limits_the_change() {
        assert_eq!(slew(0.0, 1.0, 0.25), 0.25);
        assert_eq!(slew(0.0, -1.0, 0.25), -0.25);
        assert_eq!(slew(0.9, 1.0, 0.25), 1.0);
    }

    #[test]
    fn no_disturbance_by_default() {
        let mut d = Disturbance::new(&PlantConfig::default(), 7);
        assert_eq!(d.realize(0.3, -0.7), (0.3, -0.7));
    }

    #[test]
    fn slip_only_ever_loses_motion_and_is_reproducible() {
        let cfg = PlantConfig {
            wheel_slip_fraction: 0.2,
            ..PlantConfig::default()
        };
        let mut a = Disturbance::new(&cfg, 3);
        let mut b = Disturbance::new(&cfg, 3);
        for _ in 0..100 {
            let (v, w) = a.realize(0.3, 0.0);
            assert!((0.3 * 0.8 - 1e-12..=0.3).contains(&v), "{v}");
            assert!(w.abs() <= 0.3 * 0.2 / cfg.wheel_base_m + 1e-12);
            assert_eq!((v, w), b.realize(0.3, 0.0));
        }
    }

    #[test]
    fn noise_is_centred_with_the_configured_spread() {
        let cfg = PlantConfig {
            actuation_noise_fraction: 0.1,
            ..PlantConfig::default()
        };
        let mut d = Disturbance::new(&cfg, 11);
        let samples: Vec<f64> = (0..4000).map(|_| d.realize(1.0, 0.0).0).collect();
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        let var = samples.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / samples.len() as f64;
        assert!((mean - 1.0).abs() < 0.01, "{mean}");
        assert!((var.sqrt() - 0.1).abs() < 0.01, "{}", var.sqrt());
    }
}
