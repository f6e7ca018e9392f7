//! Accuracy over the visible annulus at default noise (issue targets): 200 seeded poses with
//! r in [r*, 2 r*], the robot within 70 degrees of the landmark normal and every LED in view.

mod common;

use common::{centroid_rms_px, pipeline, render_and_estimate};
use keepsight_config::{Config, PoseFilter, PoseMethod};
use keepsight_geometry::Polar;
use keepsight_pose_estimator::eval::{AnnulusSpec, PoseError, annulus_poses, quantile};

struct Sample {
    r_m: f64,
    error: PoseError,
    centroid_sq_px: f64,
}

fn run(method: PoseMethod, filter: PoseFilter) -> (Config, Vec<Sample>) {
    let mut config = Config::default();
    config.estimator.method = method;
    config.estimator.filter = filter;
    let (mut camera, mut estimator) = pipeline(&config);
    let spec = AnnulusSpec {
        r_min_m: config.r_star_m(),
        r_max_m: config.r_max_m(),
        max_view_angle_rad: 70f64.to_radians(),
        image_margin_px: 10.0,
    };
    let poses = annulus_poses(&spec, camera.intrinsics(), camera.landmark(), 200, 1000);
    let mut samples = Vec::new();
    for (seq, pose) in poses.into_iter().enumerate() {
        estimator.reset();
        let (frame, est) = render_and_estimate(&mut camera, &mut estimator, pose, seq as u64);
        assert_eq!(est.leds_found, 4, "frame {seq} at {pose:?}: {}", est.reason);
        assert!(est.valid, "frame {seq} at {pose:?}: {}", est.reason);
        samples.push(Sample {
            r_m: Polar::of(&pose).r_m,
            error: PoseError::of(&est.pose, &pose),
            centroid_sq_px: centroid_rms_px(&est, &frame).powi(2),
        });
    }
    (config, samples)
}

fn check_targets(method: PoseMethod, filter: PoseFilter) {
    let (config, samples) = run(method, filter);
    let r_star = config.r_star_m();
    let centroid_rms =
        (samples.iter().map(|s| s.centroid_sq_px).sum::<f64>() / samples.len() as f64).sqrt();
    assert!(
        centroid_rms < 0.1,
        "{method:?}: centroid RMS {centroid_rms:.3} px"
    );

    let position = |lo: f64, hi: f64| -> Vec<f64> {
        samples
            .iter()
            .filter(|s| s.r_m >= lo * r_star && s.r_m <= hi * r_star)
            .map(|s| s.error.position_m)
            .collect()
    };
    let near = position(1.0, 1.15);
    let far = position(1.85, 2.0);
    assert!(
        near.len() >= 20 && far.len() >= 20,
        "{} near, {} far",
        near.len(),
        far.len()
    );
    let all = position(1.0, 2.0);
    let heading: Vec<f64> = samples
        .iter()
        .map(|s| s.error.heading_rad.to_degrees())
        .collect();
    let report = format!(
        "{method:?}/{filter:?}: median near r* {:.1} mm, near 2r* {:.1} mm, p95 {:.1} mm, heading median {:.3} deg",
        quantile(&near, 0.5) * 1e3,
        quantile(&far, 0.5) * 1e3,
        quantile(&all, 0.95) * 1e3,
        quantile(&heading, 0.5)
    );
    eprintln!("{report}, centroid RMS {centroid_rms:.3} px");
    assert!(quantile(&near, 0.5) <= 0.01, "{report}");
    assert!(quantile(&far, 0.5) <= 0.025, "{report}");
    assert!(quantile(&all, 0.95) <= 0.06, "{report}");
    assert!(quantile(&heading, 0.5) <= 0.3, "{report}");
}

#[test]
fn the_default_estimator_meets_the_accuracy_targets() {
    let d = Config::default().estimator;
    // Every pose is a fresh start (reset), so the EKF reports its first measurement.
    check_targets(d.method, d.filter);
}

#[test]
fn the_plain_homography_meets_the_accuracy_targets() {
    check_targets(PoseMethod::Homography, PoseFilter::None);
}

#[test]
fn ippe_square_meets_the_accuracy_targets() {
    check_targets(PoseMethod::IppeSquare, PoseFilter::None);
}

#[test]
fn lens_distortion_is_rendered_and_removed_consistently() {
    let mut config = Config::default();
    config.camera.distortion = [-0.15, 0.03, 0.0005, -0.0005, 0.0];
    let (mut camera, mut estimator) = pipeline(&config);
    let spec = AnnulusSpec {
        r_min_m: config.r_star_m(),
        r_max_m: config.r_max_m(),
        max_view_angle_rad: 70f64.to_radians(),
        image_margin_px: 10.0,
    };
    let poses = annulus_poses(&spec, camera.intrinsics(), camera.landmark(), 60, 2000);
    let mut errors = Vec::new();
    for (seq, pose) in poses.into_iter().enumerate() {
        estimator.reset();
        let (_, est) = render_and_estimate(&mut camera, &mut estimator, pose, seq as u64);
        assert!(est.valid, "frame {seq}: {}", est.reason);
        errors.push(PoseError::of(&est.pose, &pose).position_m);
    }
    let (median, p95) = (quantile(&errors, 0.5), quantile(&errors, 0.95));
    assert!(
        median < 0.01 && p95 < 0.06,
        "median {median:.4} m, p95 {p95:.4} m"
    );
}
