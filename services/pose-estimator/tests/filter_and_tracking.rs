//! The EKF driven by commands, and ROI tracking with its full-frame fallback.

mod common;

use common::{pipeline, render_and_estimate};
use keepsight_config::{Config, PoseFilter};
use keepsight_geometry::unicycle::exact_arc;
use keepsight_msgs::Pose2;
use keepsight_pose_estimator::eval::{PoseError, quantile};

/// Drives forward along a T-curve-like arc with the commands fed to the estimator; returns
/// the position errors after the first second.
fn drive(filter: PoseFilter, feed_commands: bool) -> Vec<f64> {
    let mut config = Config::default();
    config.estimator.filter = filter;
    let (mut camera, mut estimator) = pipeline(&config);
    let mut pose = Pose2 {
        x_m: -2.2,
        y_m: 0.5,
        psi_rad: -0.05,
    };
    let (v, omega) = (0.15, -0.04);
    let mut errors = Vec::new();
    for seq in 0..150u64 {
        let (_, est) = render_and_estimate(&mut camera, &mut estimator, pose, seq);
        assert!(est.valid, "frame {seq}: {}", est.reason);
        if feed_commands {
            estimator.on_command(v, omega, seq * 33_333_333);
        }
        if seq >= 30 {
            errors.push(PoseError::of(&est.pose, &pose).position_m);
        }
        // The plant realises 95 % of the commanded speed.
        pose = exact_arc(&pose, 0.95 * v, omega, 33_333_333e-9);
    }
    errors
}

#[test]
fn the_ekf_fed_with_commands_beats_single_frames() {
    let plain = drive(PoseFilter::None, true);
    let filtered = drive(PoseFilter::Ekf, true);
    let (p, f) = (quantile(&plain, 0.5), quantile(&filtered, 0.5));
    assert!(f < 0.5 * p, "EKF median {f:.4} m vs single frames {p:.4} m");
    assert!(quantile(&filtered, 0.95) < quantile(&plain, 0.95));
}

#[test]
fn tracking_follows_small_motion_and_falls_back_after_a_jump() {
    let mut config = Config::default();
    config.estimator.filter = PoseFilter::None;
    let (mut camera, mut estimator) = pipeline(&config);
    let mut pose = Pose2 {
        x_m: -1.5,
        y_m: 0.2,
        psi_rad: 0.0,
    };
    let (_, first) = render_and_estimate(&mut camera, &mut estimator, pose, 0);
    assert!(first.valid);
    assert!(
        !estimator.last_detection().unwrap().tracked,
        "first frame searches in full"
    );
    pose.psi_rad += 0.01; // about 5 px of image motion
    let (_, second) = render_and_estimate(&mut camera, &mut estimator, pose, 1);
    assert!(second.valid && estimator.last_detection().unwrap().tracked);
    // A jump far beyond the tracking regions: found again by the full-frame search.
    pose.psi_rad -= 0.3;
    let (_, third) = render_and_estimate(&mut camera, &mut estimator, pose, 2);
    assert!(third.valid, "{}", third.reason);
    assert!(!estimator.last_detection().unwrap().tracked);
    assert!(PoseError::of(&third.pose, &pose).position_m < 0.01);
}

#[test]
fn warm_up_finds_the_goal_view_and_leaves_no_trace() {
    for filter in [PoseFilter::Ekf, PoseFilter::None] {
        let mut config = Config::default();
        config.estimator.filter = filter;
        let (mut camera, mut fresh) = pipeline(&config);
        let (_, mut warmed) = pipeline(&config);
        assert!(
            warmed.warm_up(),
            "{filter:?}: no valid pose from the goal view"
        );
        assert!(warmed.warm_up(), "{filter:?}: warm-up is repeatable");
        // Near the goal view the warm-up frames were made from: leftover tracking or filter
        // state would change these estimates.
        let goal = config.scenario.goal.to_pose();
        let mut pose = Pose2 {
            x_m: goal.x_m - 0.05,
            y_m: goal.y_m + 0.02,
            psi_rad: goal.psi_rad + 0.01,
        };
        for seq in 0..5 {
            // Commands keep the EKF filtering (without them every frame re-initialises it).
            for e in [&mut fresh, &mut warmed] {
                e.on_command(0.3, 0.12, seq * 33_333_333);
            }
            let (_, a) = render_and_estimate(&mut camera, &mut fresh, pose, seq);
            let (_, b) = render_and_estimate(&mut camera, &mut warmed, pose, seq);
            assert!(a.valid, "{filter:?} frame {seq}: {}", a.reason);
            assert_eq!(a, b, "{filter:?} frame {seq}: warm-up changed the estimate");
            pose.x_m += 0.01;
            pose.psi_rad += 0.004;
        }
    }
}
