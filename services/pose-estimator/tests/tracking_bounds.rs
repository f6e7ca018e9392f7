//! Where the tracking shortcut ends: LEDs moving to just inside and just beyond their
//! tracking regions, and a tracking region cut by the image edge.

mod common;

use common::{pipeline, render_and_estimate};
use keepsight_camera::SyntheticCamera;
use keepsight_config::{Config, PoseFilter};
use keepsight_geometry::LedProjection;
use keepsight_msgs::Pose2;
use keepsight_pose_estimator::eval::PoseError;

fn config() -> Config {
    let mut config = Config::default();
    config.estimator.filter = PoseFilter::None;
    config
}

fn leds(camera: &SyntheticCamera, pose: &Pose2) -> [[f64; 2]; 4] {
    LedProjection::of(camera.intrinsics(), camera.landmark(), pose)
        .pixels
        .map(|p| p.expect("LED in view"))
}

/// Largest image displacement of an LED between two poses, pixels (per axis).
fn shift_px(camera: &SyntheticCamera, a: &Pose2, b: &Pose2) -> f64 {
    leds(camera, a)
        .iter()
        .zip(leds(camera, b))
        .map(|(p, q)| (p[0] - q[0]).abs().max((p[1] - q[1]).abs()))
        .fold(0.0, f64::max)
}

/// `start` turned (heading changed) until the LEDs have moved by `px` pixels.
fn turned_by_px(camera: &SyntheticCamera, start: &Pose2, px: f64) -> Pose2 {
    let (mut lo, mut hi) = (0.0, 0.2);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let p = Pose2 {
            psi_rad: start.psi_rad + mid,
            ..*start
        };
        if shift_px(camera, start, &p) < px {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Pose2 {
        psi_rad: start.psi_rad + lo,
        ..*start
    }
}

#[test]
fn leds_just_inside_their_regions_stay_tracked_and_beyond_them_are_searched_again() {
    let config = config();
    let roi = config.estimator.roi_half_size_px as f64;
    let (mut camera, mut estimator) = pipeline(&config);
    let start = Pose2 {
        x_m: -1.6,
        y_m: 0.1,
        psi_rad: -0.06,
    };
    for (seq, (shift, tracked)) in [(roi - 4.0, true), (roi + 6.0, false)]
        .into_iter()
        .enumerate()
    {
        estimator.reset();
        let seq = 2 * seq as u64;
        let (_, first) = render_and_estimate(&mut camera, &mut estimator, start, seq);
        assert!(first.valid, "{}", first.reason);
        let moved = turned_by_px(&camera, &start, shift);
        let (_, est) = render_and_estimate(&mut camera, &mut estimator, moved, seq + 1);
        assert!(est.valid, "shift {shift} px: {}", est.reason);
        let det = estimator.last_detection().unwrap();
        assert_eq!(det.tracked, tracked, "shift {shift} px");
        assert!(
            PoseError::of(&est.pose, &moved).position_m < 0.02,
            "shift {shift} px"
        );
    }
}

#[test]
fn a_tracking_region_cut_by_the_image_edge_still_tracks_and_loses_leds_cleanly() {
    let config = config();
    let (mut camera, mut estimator) = pipeline(&config);
    let facing = Pose2 {
        x_m: -1.5,
        y_m: 0.2,
        psi_rad: -0.13,
    };
    // Turn right until the leftmost LED sits 10 px from the left edge: its region (24 px
    // half size) reaches past the edge.
    let (mut lo, mut hi) = (0.0, 0.6);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let p = Pose2 {
            psi_rad: facing.psi_rad - mid,
            ..facing
        };
        let u_min = leds(&camera, &p)
            .iter()
            .map(|q| q[0])
            .fold(f64::MAX, f64::min);
        if u_min > 10.0 { lo = mid } else { hi = mid }
    }
    let near_edge = Pose2 {
        psi_rad: facing.psi_rad - lo,
        ..facing
    };
    let (_, first) = render_and_estimate(&mut camera, &mut estimator, near_edge, 0);
    assert!(first.valid, "{}", first.reason);
    let nudged = Pose2 {
        psi_rad: near_edge.psi_rad - 0.002, // about 1 px further left
        ..near_edge
    };
    let (_, second) = render_and_estimate(&mut camera, &mut estimator, nudged, 1);
    assert!(second.valid, "{}", second.reason);
    assert!(estimator.last_detection().unwrap().tracked);
    assert!(PoseError::of(&second.pose, &nudged).position_m < 0.02);
    // Further left the LED's centroid window is cut by the edge: no pose, no panic, and the
    // next frame back in view is found again.
    let out = Pose2 {
        psi_rad: near_edge.psi_rad - 0.02,
        ..near_edge
    };
    let (_, third) = render_and_estimate(&mut camera, &mut estimator, out, 2);
    assert!(!third.valid);
    let (_, back) = render_and_estimate(&mut camera, &mut estimator, facing, 3);
    assert!(back.valid, "{}", back.reason);
}
