//! One column (two LEDs one above the other, or a single LED) is flagged: unobservable
//! without a prior, and with one the pose on the circle the pixels allow that is most
//! consistent with the prior.

mod common;

use common::{observe, paper, raised, random_pose};
use keepsight_planar_pose::{
    Observability, PlanarError, PlanarPose, PosePrior, RefineOptions, estimate_pose, wrap_angle,
};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

const ONE_COLUMN: [&[usize]; 6] = [&[0, 3], &[1, 2], &[0], &[1], &[2], &[3]];

/// Mahalanobis distance of `pose` from the prior.
fn prior_cost(prior: &PosePrior, pose: &PlanarPose) -> f64 {
    let e = Vector3::new(
        pose.x_m - prior.mean.x_m,
        pose.y_m - prior.mean.y_m,
        wrap_angle(pose.psi_rad - prior.mean.psi_rad),
    );
    e.dot(&(prior.covariance.try_inverse().unwrap() * e))
}

#[test]
fn one_column_is_unobservable_without_a_prior_and_prior_consistent_with_one() {
    for (scene, r_hi, seed) in [(paper(), 2.75, 5), (raised(), 3.0, 6)] {
        let mut rng = StdRng::seed_from_u64(seed);
        let pos = Normal::new(0.0, 0.05).unwrap();
        let psi = Normal::new(0.0, 3f64.to_radians()).unwrap();
        let options = RefineOptions::default();
        let sharp = RefineOptions {
            pixel_sigma_px: 1e-3,
            ..options
        };
        for _ in 0..100 {
            let truth = random_pose(&scene, &mut rng, 1.5, r_hi, 60.0);
            let mean = PlanarPose::new(
                truth.x_m + pos.sample(&mut rng),
                truth.y_m + pos.sample(&mut rng),
                truth.psi_rad + psi.sample(&mut rng),
            );
            let prior = PosePrior::isotropic(mean, 0.05, 3f64.to_radians());
            let at_truth = PosePrior::isotropic(truth, 0.05, 3f64.to_radians());
            for ids in ONE_COLUMN {
                let obs = observe(&scene, &truth, ids, || 0.0);
                let none = estimate_pose(&scene.camera, &scene.layout, &obs, None, &options);
                assert_eq!(
                    none,
                    Err(PlanarError::Unobservable { columns: 1 }),
                    "{ids:?}"
                );
                let est = estimate_pose(&scene.camera, &scene.layout, &obs, Some(&prior), &options)
                    .unwrap();
                assert_eq!(est.observability, Observability::OneColumn, "{ids:?}");
                // The least total cost: no higher than at the truth, where the pixel term
                // is zero (the prior pulls the pose off the circle the pixels allow: one LED
                // at 2.7 m gives its range only to about 2 cm per 0.3 px).
                let pixel_chi2 =
                    est.residual_rms_px.powi(2) * ids.len() as f64 / options.pixel_sigma_px.powi(2);
                let c_est = pixel_chi2 + prior_cost(&prior, &est.pose);
                let c_truth = prior_cost(&prior, &truth);
                assert!(c_est <= c_truth + 1e-9, "{ids:?}: {c_est} > {c_truth}");
                // Trusting the pixels far more than the prior puts it on the circle.
                let est = estimate_pose(&scene.camera, &scene.layout, &obs, Some(&prior), &sharp)
                    .unwrap();
                assert!(
                    est.residual_rms_px < 1e-4,
                    "{ids:?}: {}",
                    est.residual_rms_px
                );
                assert!(prior_cost(&prior, &est.pose) <= c_truth + 1e-6, "{ids:?}");
                // A prior at the truth gives the truth back.
                let est = estimate_pose(
                    &scene.camera,
                    &scene.layout,
                    &obs,
                    Some(&at_truth),
                    &options,
                )
                .unwrap();
                let (dp, dpsi) = common::errors(&est.pose, &truth);
                assert!(dp < 1e-9 && dpsi < 1e-9, "{ids:?}: {dp} {dpsi}");
            }
        }
    }
}

#[test]
fn two_leds_of_one_row_in_different_columns_are_fully_observable() {
    let scene = paper();
    let truth = PlanarPose::new(-1.8, -0.9, 0.3);
    for ids in [[0, 1], [3, 2]] {
        let obs = observe(&scene, &truth, &ids, || 0.0);
        let est = estimate_pose(
            &scene.camera,
            &scene.layout,
            &obs,
            None,
            &RefineOptions::default(),
        )
        .unwrap();
        assert_eq!(est.observability, Observability::Full);
    }
}
