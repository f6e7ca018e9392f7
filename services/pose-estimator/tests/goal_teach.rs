//! Goal features: taught from frames at the goal (what `keepsight teach` does), saved and
//! loaded, and used by the estimator in place of the camera-model features.

mod common;

use common::{goal, pipeline, render_and_estimate};
use keepsight_camera::{FrameRequest, SyntheticCamera};
use keepsight_config::{Config, PoseFilter};
use keepsight_msgs::Pose2;
use keepsight_pose_estimator::eval::PoseError;
use keepsight_pose_estimator::{EstimatorError, GoalFeatures, GoalTeacher, PoseEstimator};

fn teach(config: &Config, frames: u64) -> GoalFeatures {
    let mut camera = SyntheticCamera::new(config);
    let mut teacher = GoalTeacher::new(config).unwrap();
    for seq in 0..frames {
        let (frame, pixels) = camera.render_owned(&FrameRequest {
            seq,
            pose: goal(),
            ..Default::default()
        });
        teacher.add_frame(pixels, &frame.header).unwrap();
    }
    assert_eq!(teacher.frames_detected() as u64, frames);
    teacher.finish().unwrap()
}

#[test]
fn taught_features_match_the_camera_model() {
    let config = Config::default();
    let taught = teach(&config, 30);
    let model = GoalFeatures::for_config(&config).unwrap();
    for (t, m) in taught.leds_px.iter().zip(&model.leds_px) {
        assert!(
            (t[0] - m[0]).abs() < 0.03 && (t[1] - m[1]).abs() < 0.03,
            "{t:?} vs {m:?}"
        );
    }
    assert!(
        (taught.d_star_m - model.d_star_m).abs() < 0.002,
        "d* {}",
        taught.d_star_m
    );
    assert!((taught.horizon_v_px - model.horizon_v_px).abs() < 0.03);
    assert_eq!(taught.frames_averaged, 30);
    assert!(
        taught.spread_px > 0.0 && taught.spread_px < 0.1,
        "{}",
        taught.spread_px
    );
}

#[test]
fn saved_features_drive_the_estimator() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("goal.json");
    let mut config = Config::default();
    config.estimator.filter = PoseFilter::None;
    teach(&config, 20).save(&path).unwrap();
    assert_eq!(GoalFeatures::load(&path).unwrap(), teach(&config, 20));
    config.estimator.goal_features_file = Some(path.clone());
    let (mut camera, mut estimator) = pipeline(&config);
    let pose = Pose2 {
        x_m: -1.6,
        y_m: 0.5,
        psi_rad: -0.2,
    };
    let (_, est) = render_and_estimate(&mut camera, &mut estimator, pose, 99);
    assert!(est.valid, "{}", est.reason);
    assert!(PoseError::of(&est.pose, &pose).position_m < 0.01);

    // Features from another camera size are refused with a message naming the fix.
    let mut other = config.clone();
    other.camera.width_px = 320;
    other.camera.height_px = 240;
    let e = PoseEstimator::new(&other).unwrap_err();
    assert!(
        matches!(e, EstimatorError::GoalFeaturesMismatch { .. }),
        "{e}"
    );
    assert!(e.to_string().contains("keepsight teach"), "{e}");
    // A missing file names the key.
    config.estimator.goal_features_file = Some(dir.path().join("missing.json"));
    let e = PoseEstimator::new(&config).unwrap_err();
    assert!(
        e.to_string().contains("estimator.goal_features_file"),
        "{e}"
    );
}

#[test]
fn teaching_without_the_landmark_in_view_fails_clearly() {
    let config = Config::default();
    let mut camera = SyntheticCamera::new(&config);
    let mut teacher = GoalTeacher::new(&config).unwrap();
    let away = Pose2 {
        psi_rad: 1.5,
        ..goal()
    };
    for seq in 0..3 {
        let (frame, pixels) = camera.render_owned(&FrameRequest {
            seq,
            pose: away,
            ..Default::default()
        });
        assert!(teacher.add_frame(pixels, &frame.header).is_err());
    }
    let e = teacher.finish().unwrap_err();
    assert!(
        matches!(e, EstimatorError::NoGoalDetections { attempted: 3 }),
        "{e}"
    );
}
