//! Distractor lights, a partly hidden landmark, a landmark at the image border and bad frames
//! give `valid = false` with the right reason, never a valid wrong pose.

mod common;

use common::{goal, pipeline, render_and_estimate};
use keepsight_config::{Config, DistractorConfig};
use keepsight_geometry::LedProjection;
use keepsight_msgs::{PixelFormat, Pose2, PoseInvalidReason};
use keepsight_pose_estimator::eval::{AnnulusSpec, PoseError, annulus_poses, halton};

fn light(x: f64, y: f64, z: f64) -> DistractorConfig {
    DistractorConfig {
        x,
        y,
        z,
        relative_intensity: 1.0,
    }
}

fn estimate_with(config: &Config, pose: Pose2) -> keepsight_msgs::PoseEstimate {
    let (mut camera, mut estimator) = pipeline(config);
    render_and_estimate(&mut camera, &mut estimator, pose, 1).1
}

/// The goal pose turned so that the left LEDs' true u is `u_px`.
fn goal_turned_until_left_leds_at(u_px: f64) -> Pose2 {
    let config = Config::default();
    let (k, lm) = (config.camera.intrinsics(), config.landmark());
    let u_of = |psi: f64| {
        let p = Pose2 {
            psi_rad: psi,
            ..goal()
        };
        LedProjection::of(&k, &lm, &p).pixels[0].unwrap()[0]
    };
    // Turning right (psi decreasing) moves the image to the left.
    let (mut lo, mut hi) = (-0.6, 0.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if u_of(mid) > u_px { hi = mid } else { lo = mid }
    }
    Pose2 {
        psi_rad: 0.5 * (lo + hi),
        ..goal()
    }
}

#[test]
fn a_distractor_away_from_the_landmark_is_rejected_and_the_pose_stays_right() {
    let mut config = Config::default();
    config.camera.synthetic.distractors = vec![light(0.4, -0.7, 0.45), light(-0.3, 0.5, -0.6)];
    let pose = Pose2 {
        psi_rad: 0.05,
        ..goal()
    };
    let est = estimate_with(&config, pose);
    assert!(est.valid, "{}", est.reason);
    assert!(PoseError::of(&est.pose, &pose).position_m < 0.01);
}

#[test]
fn lights_that_make_a_second_square_are_ambiguous() {
    let mut config = Config::default();
    // With TR and BR, these form another 0.4 m square right of the landmark.
    config.camera.synthetic.distractors = vec![light(0.0, -0.6, 0.2), light(0.0, -0.6, -0.2)];
    let est = estimate_with(
        &config,
        Pose2 {
            psi_rad: -0.1,
            ..goal()
        },
    );
    assert!(!est.valid);
    assert_eq!(est.reason, PoseInvalidReason::TooManyBlobs);
}

#[test]
fn a_sky_full_of_lights_is_too_many_blobs() {
    let mut config = Config::default();
    config.camera.synthetic.distractors = (0..14)
        .map(|i| light(0.3, -0.9 + 0.13 * i as f64, 0.6))
        .collect();
    let est = estimate_with(&config, goal());
    assert_eq!(
        (est.valid, est.reason),
        (false, PoseInvalidReason::TooManyBlobs)
    );
}

#[test]
fn a_hidden_led_gives_too_few_blobs() {
    let mut config = Config::default();
    config.camera.synthetic.hidden_leds = vec![1];
    let est = estimate_with(&config, goal());
    assert_eq!(
        (est.valid, est.reason),
        (false, PoseInvalidReason::TooFewBlobs)
    );
    assert_eq!(est.leds_found, 3);
}

#[test]
fn a_hidden_led_and_a_stray_light_are_degenerate_geometry() {
    let mut config = Config::default();
    config.camera.synthetic.hidden_leds = vec![2];
    config.camera.synthetic.distractors = vec![light(0.0, -0.35, -0.05)];
    let est = estimate_with(&config, goal());
    assert_eq!(
        (est.valid, est.reason),
        (false, PoseInvalidReason::DegenerateGeometry)
    );
}

#[test]
fn leds_at_the_image_border_are_reported() {
    let config = Config::default();
    for u in [0.5, 2.0, 4.0] {
        let est = estimate_with(&config, goal_turned_until_left_leds_at(u));
        assert_eq!(
            (est.valid, est.reason),
            (false, PoseInvalidReason::AtImageBorder),
            "u = {u}"
        );
    }
    // Well inside the border the same view is valid again.
    let pose = goal_turned_until_left_leds_at(12.0);
    let est = estimate_with(&config, pose);
    assert!(est.valid, "{}", est.reason);
    assert!(PoseError::of(&est.pose, &pose).position_m < 0.01);
    // Half the landmark out of the image: two LEDs left.
    let est = estimate_with(&config, goal_turned_until_left_leds_at(-30.0));
    assert_eq!(
        (est.valid, est.reason),
        (false, PoseInvalidReason::TooFewBlobs)
    );
}

#[test]
fn random_distractors_never_give_a_valid_wrong_pose() {
    let config = Config::default();
    let spec = AnnulusSpec {
        r_min_m: 1.2,
        r_max_m: 2.4,
        max_view_angle_rad: 70f64.to_radians(),
        image_margin_px: 10.0,
    };
    let poses = annulus_poses(
        &spec,
        &config.camera.intrinsics(),
        &config.landmark(),
        150,
        500,
    );
    let (mut valid, mut rejected) = (0, 0);
    for (i, pose) in poses.iter().enumerate() {
        let mut c = config.clone();
        // One to four lights near the landmark plane, placed by a Halton sequence.
        let n = 1 + i % 4;
        c.camera.synthetic.distractors = (0..n)
            .map(|j| {
                let h = (i * 4 + j + 1) as u64;
                DistractorConfig {
                    x: -0.3 + 0.6 * halton(h, 2),
                    y: -1.2 + 2.4 * halton(h, 3),
                    z: -0.5 + 1.0 * halton(h, 5),
                    relative_intensity: 0.5 + 1.5 * halton(h, 7),
                }
            })
            .collect();
        let est = estimate_with(&c, *pose);
        if est.valid {
            valid += 1;
            let e = PoseError::of(&est.pose, pose);
            assert!(
                e.position_m < 0.06,
                "frame {i}: valid but {:.3} m off ({pose:?})",
                e.position_m
            );
        } else {
            rejected += 1;
            assert!(
                matches!(
                    est.reason,
                    PoseInvalidReason::TooManyBlobs
                        | PoseInvalidReason::DegenerateGeometry
                        | PoseInvalidReason::ImplausiblePose
                ),
                "frame {i}: {}",
                est.reason
            );
        }
    }
    eprintln!("{valid} valid, {rejected} rejected");
    assert!(
        valid > 75,
        "most stray lights are rejected and the landmark still found: {valid} valid"
    );
}

#[test]
fn frames_that_do_not_match_the_camera_are_bad_frames() {
    let config = Config::default();
    let (mut camera, mut estimator) = pipeline(&config);
    let (frame, pixels) = camera.render_owned(&keepsight_camera::FrameRequest {
        pose: goal(),
        ..Default::default()
    });
    let pixels = pixels.to_vec();
    let mut wrong_size = frame.header;
    wrong_size.width_px = 320;
    let mut wrong_format = frame.header;
    wrong_format.pixel_format = PixelFormat::Bgr8;
    for (pix, header) in [
        (&pixels[..], wrong_size),
        (&pixels[..], wrong_format),
        (&pixels[..1000], frame.header),
    ] {
        let est = estimator.estimate(pix, &header);
        assert_eq!(
            (est.valid, est.reason),
            (false, PoseInvalidReason::BadFrame)
        );
    }
    assert!(estimator.estimate(&pixels, &frame.header).valid);
}

#[test]
fn a_light_next_to_an_led_is_not_taken_for_it() {
    // A lamp as bright as an LED a few millimetres from TL (a reflection, a lamp on the line
    // of sight): its blob merges with the LED or sits right beside it.
    for offset_m in [0.002, 0.005, 0.01, 0.02] {
        for r in [1.2, 1.8, 2.4] {
            let mut config = Config::default();
            config.camera.synthetic.distractors = vec![light(0.0, 0.2 + offset_m, 0.2 - offset_m)];
            let pose = Pose2 {
                x_m: -r,
                y_m: 0.3,
                psi_rad: 0.1,
            };
            let est = estimate_with(&config, pose);
            let error_m = PoseError::of(&est.pose, &pose).position_m;
            eprintln!(
                "offset {offset_m} m, r = {r} m: {} ({error_m:.4} m)",
                est.reason
            );
            if est.valid {
                // Only when the light is a blob of its own and the true square was picked.
                assert!(
                    offset_m >= 0.01 && error_m < 0.01,
                    "offset {offset_m} m at r = {r}: valid, {error_m:.3} m off"
                );
            } else {
                assert!(
                    matches!(
                        est.reason,
                        PoseInvalidReason::TooManyBlobs | PoseInvalidReason::DegenerateGeometry
                    ),
                    "{}",
                    est.reason
                );
            }
        }
    }
}
