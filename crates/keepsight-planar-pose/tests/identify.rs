//! Identities of unlabeled points: every subset of one to four LEDs from many poses, in
//! shuffled order, with 0.3 px of noise; the ambiguous ones (one column) with a prior.

mod common;

use common::{Scene, observe, paper, raised, random_pose, subsets, two_columns};
use keepsight_planar_pose::{
    IdentifiedBy, IdentifyOptions, PlanarError, PlanarPose, PosePrior, identify_leds,
};
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

/// Counts of one scene's identifications.
#[derive(Debug, Default)]
struct Tally {
    by_geometry: usize,
    by_residual: usize,
    by_prior: usize,
    ambiguous_without_prior: usize,
    /// Assignments by the prior that were wrong.
    wrong_by_prior: usize,
}

/// Identifies every subset of the LEDs from `poses` random poses and checks every identity
/// (those the prior decided are counted); the prior's mean is off the truth by
/// (position, heading) sigmas `prior_sigma`.
fn run(scene: &Scene, r_hi: f64, seed: u64, poses: usize, prior_sigma: (f64, f64)) -> Tally {
    let mut rng = StdRng::seed_from_u64(seed);
    let pixel = Normal::new(0.0, 0.3).unwrap();
    let (pos, psi) = (
        Normal::new(0.0, prior_sigma.0).unwrap(),
        Normal::new(0.0, prior_sigma.1).unwrap(),
    );
    let options = IdentifyOptions::default();
    let mut tally = Tally::default();
    for _ in 0..poses {
        let truth = random_pose(scene, &mut rng, 1.2, r_hi, 70.0);
        let mean = PlanarPose::new(
            truth.x_m + pos.sample(&mut rng),
            truth.y_m + pos.sample(&mut rng),
            truth.psi_rad + psi.sample(&mut rng),
        );
        let prior = PosePrior::isotropic(mean, prior_sigma.0, prior_sigma.1);
        for k in 1..=4 {
            for ids in subsets(k) {
                let mut obs = observe(scene, &truth, &ids, || pixel.sample(&mut rng));
                obs.shuffle(&mut rng);
                let points: Vec<[f64; 2]> = obs.iter().map(|o| [o.u_px, o.v_px]).collect();
                let id = match identify_leds(&scene.camera, &scene.layout, &points, None, &options)
                {
                    Ok(id) => id,
                    Err(PlanarError::Ambiguous { .. }) => {
                        assert!(!two_columns(&ids), "{ids:?} from {truth:?} is ambiguous");
                        tally.ambiguous_without_prior += 1;
                        let prior = Some(&prior);
                        identify_leds(&scene.camera, &scene.layout, &points, prior, &options)
                            .unwrap()
                    }
                    Err(e) => panic!("{ids:?} from {truth:?}: {e}"),
                };
                if id.by == IdentifiedBy::Prior && id.observations != obs {
                    tally.wrong_by_prior += 1;
                } else {
                    assert_eq!(id.observations, obs, "{ids:?} from {truth:?}: {:?}", id.by);
                }
                match id.by {
                    IdentifiedBy::Geometry => tally.by_geometry += 1,
                    IdentifiedBy::Residual => tally.by_residual += 1,
                    IdentifiedBy::Prior => tally.by_prior += 1,
                }
            }
        }
    }
    tally
}

#[test]
fn every_subset_is_identified_in_the_paper_geometry() {
    // The rows straddle the camera: the sign of the elevation is the row, u the column;
    // only one column (a single LED, or TL+BL, TR+BR) needs the prior.
    let tally = run(&paper(), 2.75, 11, 400, (0.02, 1f64.to_radians()));
    println!("paper: {tally:?}");
    // Per pose: 4 single LEDs and 2 one-column pairs need the prior, the other 9 do not.
    assert_eq!(tally.ambiguous_without_prior, 400 * 6);
    assert_eq!(tally.by_prior, 400 * 6);
    assert_eq!(tally.by_geometry, 400 * 9);
    assert_eq!(tally.wrong_by_prior, 0);
}

#[test]
fn a_loose_prior_rarely_misnames_a_lone_led() {
    // A prior 5 cm and 3 deg off shifts the prediction by up to ~30 px, as much as the
    // columns' separation seen obliquely from 2.75 m: a lone LED is then sometimes misnamed.
    let tally = run(&paper(), 2.75, 14, 400, (0.05, 3f64.to_radians()));
    let rate = tally.wrong_by_prior as f64 / tally.by_prior as f64;
    println!("paper, loose prior: {tally:?}, {:.2} % wrong", 100.0 * rate);
    assert!(rate < 0.05, "{tally:?}");
}

#[test]
fn every_subset_is_identified_with_both_rows_above_the_camera() {
    // Both rows above the camera: the sign of the elevation does not give the row, so two
    // LEDs in different columns are told apart by which assignment fits (their ground
    // points must be the square's width apart) and the rest by the prior.
    let tally = run(&raised(), 3.0, 12, 300, (0.02, 1f64.to_radians()));
    println!("raised: {tally:?}");
    assert!(tally.by_residual > 0 && tally.by_geometry > 0, "{tally:?}");
    assert_eq!(tally.wrong_by_prior, 0);
}

#[test]
fn a_far_prior_names_a_single_led_by_the_nearest_prediction() {
    // From the goal the left and right columns are 185 px apart: a prior 10 cm and 5 deg
    // off (50 px of image shift) still names a lone LED, as the prediction weighs the
    // shift its covariance allows.
    let scene = paper();
    let truth = PlanarPose::new(-1.2, 0.0, 0.0);
    let mut rng = StdRng::seed_from_u64(13);
    for id in 0..4 {
        let obs = observe(&scene, &truth, &[id], || 0.0);
        let points = [[obs[0].u_px, obs[0].v_px]];
        let mean = PlanarPose::new(
            -1.2 + rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
            rng.random_range(-5f64..5.0).to_radians(),
        );
        let prior = PosePrior::isotropic(mean, 0.1, 5f64.to_radians());
        let options = IdentifyOptions::default();
        let got = identify_leds(
            &scene.camera,
            &scene.layout,
            &points,
            Some(&prior),
            &options,
        )
        .unwrap();
        assert_eq!(got.observations[0].id, id);
        assert_eq!((got.by, got.candidates), (IdentifiedBy::Prior, 2));
    }
}

#[test]
fn points_that_no_assignment_explains_are_refused() {
    let scene = paper();
    let options = IdentifyOptions::default();
    let cy = scene.camera.cy_px;
    // Three points above the horizon: only two LEDs are above the camera.
    let points = [[300.0, cy - 50.0], [340.0, cy - 50.0], [380.0, cy - 50.0]];
    assert_eq!(
        identify_leds(&scene.camera, &scene.layout, &points, None, &options),
        Err(PlanarError::NoConsistentAssignment)
    );
    assert_eq!(
        identify_leds(&scene.camera, &scene.layout, &[], None, &options),
        Err(PlanarError::NoLeds)
    );
    assert_eq!(
        identify_leds(
            &scene.camera,
            &scene.layout,
            &[[0.0, 0.0]; 5],
            None,
            &options
        ),
        Err(PlanarError::TooManyPoints(5))
    );
    assert!(matches!(
        identify_leds(
            &scene.camera,
            &scene.layout,
            &[[f64::NAN, 1.0]],
            None,
            &options
        ),
        Err(PlanarError::NotFinite(_))
    ));
}
