//! From a camera pose to the planar robot pose, and the image features the controller uses.

use keepsight_geometry::{CameraIntrinsics, LED_COUNT, Landmark, LedProjection, wrap_angle};
use keepsight_msgs::Pose2;
use nalgebra::{Matrix3, Vector3};

/// Planar robot pose of a camera with camera-to-world rotation `r_cw` and centre `centre_w`
/// (world frame): position = centre (x, y), heading = direction of the optical axis
/// z_c = (cos psi, sin psi, 0) projected onto the floor (docs/control.md §5.4).
pub fn robot_pose_of_camera(r_cw: &Matrix3<f64>, centre_w: &Vector3<f64>) -> Pose2 {
    Pose2 {
        x_m: centre_w.x,
        y_m: centre_w.y,
        psi_rad: wrap_angle(r_cw[(1, 2)].atan2(r_cw[(0, 2)])),
    }
}

/// Image of the landmark centre: the intersection of the diagonals TL–BR and TR–BL
/// (perspective-correct), from undistorted pixels. `None` for parallel diagonals.
pub fn landmark_centre_px(undistorted: &[[f64; 2]; LED_COUNT]) -> Option<[f64; 2]> {
    let h = |p: [f64; 2]| Vector3::new(p[0], p[1], 1.0);
    let d1 = h(undistorted[0]).cross(&h(undistorted[2]));
    let d2 = h(undistorted[1]).cross(&h(undistorted[3]));
    let c = d1.cross(&d2);
    (c.z.abs() > 1e-12).then(|| [c.x / c.z, c.y / c.z])
}

/// Bearing of an undistorted pixel column from the optical axis, positive to the left
/// (docs/design.md §3.3: u - c_x = -f tan phi).
pub fn bearing_of_column(intrinsics: &CameraIntrinsics, u_px: f64) -> f64 {
    (-(u_px - intrinsics.cx_px) / intrinsics.fx_px).atan()
}

/// RMS distance between the detected LED pixels and the LEDs projected through the camera
/// model from the planar pose `pose`, pixels (infinite if an LED does not project).
pub fn reprojection_rms_px(
    intrinsics: &CameraIntrinsics,
    landmark: &Landmark,
    pose: &Pose2,
    detected_px: &[[f64; 2]; LED_COUNT],
) -> f64 {
    let proj = LedProjection::of(intrinsics, landmark, pose);
    let mut sum = 0.0;
    for (p, d) in proj.pixels.iter().zip(detected_px) {
        let Some(p) = p else {
            return f64::INFINITY;
        };
        sum += (p[0] - d[0]).powi(2) + (p[1] - d[1]).powi(2);
    }
    (sum / LED_COUNT as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use keepsight_geometry::{CameraPose, Polar};

    #[test]
    fn diagonal_intersection_is_the_image_of_the_centre() {
        let k = CameraIntrinsics::from_hfov(640, 480, 60.0, [0.0; 5]);
        let goal = Pose2 {
            x_m: -1.2,
            y_m: 0.0,
            psi_rad: 0.0,
        };
        let lm = Landmark::facing_goal(0.4, 85f64.to_radians(), &goal);
        let pose = Pose2 {
            x_m: -1.5,
            y_m: -1.0,
            psi_rad: 0.75,
        };
        let px = LedProjection::of(&k, &lm, &pose).pixels.map(|p| p.unwrap());
        let c = landmark_centre_px(&px).unwrap();
        let truth = k
            .project_world_point(&CameraPose::of_robot(&pose), &nalgebra::Point3::origin())
            .unwrap();
        assert!((c[0] - truth[0]).abs() < 1e-9 && (c[1] - truth[1]).abs() < 1e-9);
        let phi = bearing_of_column(&k, c[0]);
        assert!((phi - Polar::of(&pose).phi_rad).abs() < 1e-12);
        assert!(reprojection_rms_px(&k, &lm, &pose, &px) < 1e-9);
    }

    #[test]
    fn camera_rotation_gives_the_robot_heading() {
        let psi = -2.3;
        let r = keepsight_geometry::camera_to_world_rotation(psi);
        let p = robot_pose_of_camera(r.matrix(), &Vector3::new(1.0, 2.0, 0.0));
        assert!((p.psi_rad - psi).abs() < 1e-12);
        assert_eq!((p.x_m, p.y_m), (1.0, 2.0));
    }
}
