//! The covariance is symmetric positive definite, shrinks as LEDs (or a prior) are added,
//! and bad inputs are refused with their reason.

mod common;

use common::{observe, paper, raised, random_pose};
use keepsight_planar_pose::{
    LedObservation, PlanarError, PlanarPose, PosePrior, RefineOptions, estimate_pose,
};
use nalgebra::{Matrix3, SymmetricEigen};
use rand::SeedableRng;
use rand::rngs::StdRng;

/// Smallest eigenvalue of a symmetric matrix.
fn min_eigenvalue(m: &Matrix3<f64>) -> f64 {
    SymmetricEigen::new(*m).eigenvalues.min()
}

#[test]
fn covariance_is_positive_definite_and_shrinks_with_more_leds() {
    // Nested sets: a pair in different columns, a triple, all four.
    let nested: [&[usize]; 3] = [&[0, 2], &[0, 1, 2], &[0, 1, 2, 3]];
    for (scene, r_hi, seed) in [(paper(), 2.75, 21), (raised(), 3.0, 22)] {
        let mut rng = StdRng::seed_from_u64(seed);
        for _ in 0..200 {
            let truth = random_pose(&scene, &mut rng, 1.2, r_hi, 70.0);
            let prior = PosePrior::isotropic(truth, 0.05, 3f64.to_radians());
            let options = RefineOptions::default();
            let mut previous: Option<Matrix3<f64>> = None;
            for ids in nested {
                let obs = observe(&scene, &truth, ids, || 0.0);
                let cov = estimate_pose(&scene.camera, &scene.layout, &obs, None, &options)
                    .unwrap()
                    .covariance;
                assert!(
                    (cov - cov.transpose()).amax() <= 1e-12 * cov.amax(),
                    "symmetric"
                );
                assert!(
                    cov.cholesky().is_some() && min_eigenvalue(&cov) > 0.0,
                    "{ids:?}"
                );
                if let Some(prev) = previous {
                    // Adding an LED adds information: prev - cov is positive semidefinite
                    // and the position variance drops.
                    let gap = min_eigenvalue(&(prev - cov));
                    assert!(gap > -1e-12 * prev.amax(), "{ids:?}: {gap}");
                    assert!(cov[(0, 0)] + cov[(1, 1)] < prev[(0, 0)] + prev[(1, 1)]);
                }
                previous = Some(cov);
                let with_prior =
                    estimate_pose(&scene.camera, &scene.layout, &obs, Some(&prior), &options)
                        .unwrap()
                        .covariance;
                assert!(min_eigenvalue(&(cov - with_prior)) > -1e-12 * cov.amax());
                assert!(with_prior.trace() < cov.trace());
            }
            // The covariance scales with the pixel noise squared.
            let obs = observe(&scene, &truth, nested[2], || 0.0);
            let double = RefineOptions {
                pixel_sigma_px: 2.0 * options.pixel_sigma_px,
                ..options
            };
            let c1 = estimate_pose(&scene.camera, &scene.layout, &obs, None, &options).unwrap();
            let c2 = estimate_pose(&scene.camera, &scene.layout, &obs, None, &double).unwrap();
            assert!((c2.covariance - c1.covariance * 4.0).amax() < 1e-9 * c2.covariance.amax());
        }
    }
}

#[test]
fn bad_inputs_are_refused_with_their_reason() {
    let scene = paper();
    let (cam, lm) = (&scene.camera, &scene.layout);
    let o = RefineOptions::default();
    let truth = PlanarPose::new(-1.5, -0.5, 0.2);
    let good = observe(&scene, &truth, &[0, 1, 2], || 0.0);
    let est = |obs: &[LedObservation], prior: Option<&PosePrior>, o: &RefineOptions| {
        estimate_pose(cam, lm, obs, prior, o)
    };
    assert_eq!(est(&[], None, &o), Err(PlanarError::NoLeds));
    let dup = [good[0], good[1], good[0]];
    assert_eq!(est(&dup, None, &o), Err(PlanarError::DuplicateIdentity(0)));
    let bad_id = [LedObservation::new(4, 300.0, 200.0), good[1]];
    assert_eq!(est(&bad_id, None, &o), Err(PlanarError::BadIdentity(4)));
    let nan = [LedObservation::new(0, f64::NAN, 200.0), good[1]];
    assert!(matches!(
        est(&nan, None, &o),
        Err(PlanarError::NotFinite(_))
    ));
    let zero = RefineOptions {
        pixel_sigma_px: 0.0,
        ..o
    };
    assert_eq!(est(&good, None, &zero), Err(PlanarError::BadSigma(0.0)));
    let mut prior = PosePrior::isotropic(truth, 0.05, 0.05);
    prior.covariance[(0, 1)] = 1.0;
    assert_eq!(
        est(&good, Some(&prior), &o),
        Err(PlanarError::BadPriorCovariance)
    );
    prior.covariance = -Matrix3::identity();
    assert_eq!(
        est(&good, Some(&prior), &o),
        Err(PlanarError::BadPriorCovariance)
    );
    // TL imaged below the horizon gives no range and no pose.
    let wrong_row = [
        LedObservation::new(0, good[0].u_px, 2.0 * cam.cy_px - good[0].v_px),
        good[1],
    ];
    assert_eq!(est(&wrong_row, None, &o), Err(PlanarError::NoRange(0)));
}
