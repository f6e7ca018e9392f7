//! At 0.3 px of pixel noise over 2000 random poses of the paper's workspace: the median
//! position error for four, three and two LEDs, the long tails a prior removes, and the
//! covariance matching the errors.

mod common;

use common::{errors, observe, paper, quantile, random_pose, subsets, two_columns};
use keepsight_planar_pose::{PlanarEstimate, PlanarPose, PosePrior, RefineOptions, estimate_pose};
use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

const SIGMA_PX: f64 = 0.3;
const TRIALS: usize = 2000;
const PRIOR_POSITION_SIGMA_M: f64 = 0.05;
const PRIOR_HEADING_SIGMA_DEG: f64 = 3.0;

/// Errors of one LED count over the trials.
#[derive(Default)]
struct Errors {
    position_m: Vec<f64>,
    heading_rad: Vec<f64>,
    nees: Vec<f64>,
}

impl Errors {
    fn push(&mut self, est: &PlanarEstimate, truth: &PlanarPose) {
        let (dp, dpsi) = errors(&est.pose, truth);
        self.position_m.push(dp);
        self.heading_rad.push(dpsi);
        let e = Vector3::new(
            est.pose.x_m - truth.x_m,
            est.pose.y_m - truth.y_m,
            keepsight_planar_pose::wrap_angle(est.pose.psi_rad - truth.psi_rad),
        );
        let info = est.covariance.try_inverse().expect("invertible covariance");
        self.nees.push(e.dot(&(info * e)));
    }

    fn median_m(&mut self) -> f64 {
        quantile(&mut self.position_m, 0.5)
    }

    fn p99_m(&mut self) -> f64 {
        quantile(&mut self.position_m, 0.99)
    }

    fn mean_nees(&self) -> f64 {
        self.nees.iter().sum::<f64>() / self.nees.len() as f64
    }
}

#[test]
fn noise_medians_grow_gently_with_fewer_leds_and_a_prior_cuts_the_tails() {
    let scene = paper();
    let mut rng = StdRng::seed_from_u64(30);
    let pixel = Normal::new(0.0, SIGMA_PX).unwrap();
    let prior_pos = Normal::new(0.0, PRIOR_POSITION_SIGMA_M).unwrap();
    let prior_psi = Normal::new(0.0, PRIOR_HEADING_SIGMA_DEG.to_radians()).unwrap();
    let triples = subsets(3);
    let pairs: Vec<Vec<usize>> = subsets(2).into_iter().filter(|s| two_columns(s)).collect();
    let options = RefineOptions {
        pixel_sigma_px: SIGMA_PX,
        ..RefineOptions::default()
    };
    // Index 0, 1, 2: four, three, two LEDs; without and with the prior.
    let mut free: [Errors; 3] = Default::default();
    let mut with_prior: [Errors; 3] = Default::default();
    for _ in 0..TRIALS {
        let truth = random_pose(&scene, &mut rng, 1.2, 2.75, 60.0);
        let mean = PlanarPose::new(
            truth.x_m + prior_pos.sample(&mut rng),
            truth.y_m + prior_pos.sample(&mut rng),
            truth.psi_rad + prior_psi.sample(&mut rng),
        );
        let prior = PosePrior::isotropic(
            mean,
            PRIOR_POSITION_SIGMA_M,
            PRIOR_HEADING_SIGMA_DEG.to_radians(),
        );
        let sets = [
            vec![0, 1, 2, 3],
            triples[rng.random_range(0..triples.len())].clone(),
            pairs[rng.random_range(0..pairs.len())].clone(),
        ];
        for (k, ids) in sets.iter().enumerate() {
            let obs = observe(&scene, &truth, ids, || pixel.sample(&mut rng));
            let est = estimate_pose(&scene.camera, &scene.layout, &obs, None, &options).unwrap();
            free[k].push(&est, &truth);
            let est =
                estimate_pose(&scene.camera, &scene.layout, &obs, Some(&prior), &options).unwrap();
            with_prior[k].push(&est, &truth);
        }
    }
    let mut medians = [0.0; 3];
    for (k, n) in [4, 3, 2].iter().enumerate() {
        medians[k] = free[k].median_m();
        let (p99, p99_prior) = (free[k].p99_m(), with_prior[k].p99_m());
        let median_prior = with_prior[k].median_m();
        let heading_deg = quantile(&mut free[k].heading_rad, 0.5).to_degrees();
        println!(
            "{n} LEDs: median {:.1} mm (heading {heading_deg:.2} deg), p99 {:.1} mm, mean NEES \
             {:.2}; with prior: median {:.1} mm, p99 {:.1} mm, mean NEES {:.2}",
            medians[k] * 1e3,
            p99 * 1e3,
            free[k].mean_nees(),
            median_prior * 1e3,
            p99_prior * 1e3,
            with_prior[k].mean_nees(),
        );
        assert!(medians[k] < 0.08, "{n} LEDs: median {} m", medians[k]);
        assert!(p99_prior < p99, "{n} LEDs: prior p99 {p99_prior} >= {p99}");
        assert!(
            median_prior <= medians[k],
            "{n} LEDs: the prior must not hurt the median"
        );
        // The covariance describes the errors: mean NEES near 3 (chi² with 3 dof).
        for nees in [free[k].mean_nees(), with_prior[k].mean_nees()] {
            assert!((2.5..3.6).contains(&nees), "{n} LEDs: mean NEES {nees}");
        }
    }
    assert!(
        medians[0] <= medians[1] && medians[1] <= medians[2],
        "{medians:?}"
    );
    assert!(medians[2] < 2.5 * medians[0], "{medians:?}");
}
