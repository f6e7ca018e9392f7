use super::*;
use crate::eval::{AnnulusSpec, PoseError, annulus_poses};
use crate::ippe::IppeSolver;
use keepsight_geometry::{CameraIntrinsics, LedProjection};

struct Scene {
    camera: CvCamera,
    landmark: Landmark,
    goal: Pose2,
    solver: HomographySolver,
}

fn scene(distortion: [f64; 5]) -> Scene {
    let intrinsics = CameraIntrinsics::from_hfov(640, 480, 60.0, distortion);
    let goal = Pose2 {
        x_m: -1.2,
        y_m: 0.0,
        psi_rad: 0.0,
    };
    let landmark = Landmark::facing_goal(0.4, 85f64.to_radians(), &goal);
    let camera = CvCamera::new(intrinsics).unwrap();
    let features = GoalFeatures::from_camera_model(&intrinsics, &landmark, &goal).unwrap();
    let solver = HomographySolver::new(
        &features,
        &camera,
        &landmark,
        &landmark.goal_image_pose(&goal),
    )
    .unwrap();
    Scene {
        camera,
        landmark,
        goal,
        solver,
    }
}

/// The exact (noise-free) detection of the LEDs from `pose`.
fn detection(s: &Scene, pose: &Pose2) -> LedDetection {
    let px = LedProjection::of(&s.camera.intrinsics, &s.landmark, pose)
        .pixels
        .map(|p| p.expect("LED projects"));
    let und = s.camera.undistort_px(&px).unwrap();
    LedDetection {
        leds_px: px,
        undistorted_px: [und[0], und[1], und[2], und[3]],
        spots: Default::default(),
        blobs_found: 4,
        tracked: false,
    }
}

fn spread_poses(s: &Scene, n: usize) -> Vec<Pose2> {
    let spec = AnnulusSpec {
        r_min_m: 1.2,
        r_max_m: 2.4,
        max_view_angle_rad: 75f64.to_radians(),
        image_margin_px: 5.0,
    };
    annulus_poses(&spec, &s.camera.intrinsics, &s.landmark, n, 7)
}

#[test]
fn exact_pixels_give_the_exact_pose_over_the_annulus() {
    let s = scene([0.0; 5]);
    for pose in spread_poses(&s, 100) {
        let (est, case) = s.solver.solve(&detection(&s, &pose), &s.camera).unwrap();
        let e = PoseError::of(&est, &pose);
        assert_eq!(case, HomographyCase::Decomposed);
        // OpenCV's homography and decomposition leave ~1e-5 of numerical error.
        assert!(
            e.position_m < 5e-5 && e.heading_rad < 5e-5,
            "{pose:?}: {e:?}"
        );
    }
}

#[test]
fn distorted_pixels_are_undistorted_before_the_homography() {
    let s = scene([-0.2, 0.05, 0.001, -0.001, 0.0]);
    for pose in spread_poses(&s, 30) {
        let (est, _) = s.solver.solve(&detection(&s, &pose), &s.camera).unwrap();
        let e = PoseError::of(&est, &pose);
        assert!(
            e.position_m < 5e-5 && e.heading_rad < 5e-5,
            "{pose:?}: {e:?}"
        );
    }
}

#[test]
fn at_the_goal_the_pure_rotation_case_gives_the_goal_position() {
    let s = scene([0.0; 5]);
    for dpsi in [0.0, 0.1, -0.2] {
        let pose = Pose2 {
            psi_rad: s.goal.psi_rad + dpsi,
            ..s.goal
        };
        let (est, case) = s.solver.solve(&detection(&s, &pose), &s.camera).unwrap();
        assert_eq!(case, HomographyCase::PureRotation, "dpsi {dpsi}");
        let e = PoseError::of(&est, &pose);
        assert!(e.position_m < 1e-9 && e.heading_rad < 1e-6, "{e:?}");
    }
    // A fraction of a millimetre off the goal is inside OpenCV's pure-rotation threshold:
    // the goal position is returned, less than a millimetre off.
    let near = Pose2 {
        x_m: s.goal.x_m - 3e-4,
        ..s.goal
    };
    let (est, _) = s.solver.solve(&detection(&s, &near), &s.camera).unwrap();
    assert!(PoseError::of(&est, &near).position_m < 1e-3);
}

#[test]
fn ippe_square_agrees_on_exact_pixels() {
    let s = scene([0.0; 5]);
    let ippe = IppeSolver::new(&s.landmark);
    for pose in spread_poses(&s, 50) {
        let est = ippe.solve(&detection(&s, &pose), &s.camera).unwrap();
        let e = PoseError::of(&est, &pose);
        // Exact points sit on IPPE's sqrt singularity (see ippe.rs); the nudged retry costs
        // up to ~0.2 mm here, far below the noise of real centroids.
        assert!(
            e.position_m < 1e-3 && e.heading_rad < 1e-3,
            "{pose:?}: {e:?}"
        );
    }
}
