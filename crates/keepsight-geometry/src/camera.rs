//! Pinhole camera with OpenCV's radial-tangential distortion, mounted on the robot with its
//! optical axis along the robot x axis (docs/design.md §3.3), pixel u to the right and v down.

use keepsight_msgs::Pose2;
use nalgebra::{Matrix3, Point3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// Intrinsics of the pinhole camera (pixel-centre convention: pixel (i, j) is centred at
/// u = j, v = i, so the image spans u in [-0.5, width - 0.5]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraIntrinsics {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Focal length along u, pixels.
    pub fx_px: f64,
    /// Focal length along v, pixels.
    pub fy_px: f64,
    /// Principal point u, pixels.
    pub cx_px: f64,
    /// Principal point v, pixels.
    pub cy_px: f64,
    /// OpenCV distortion coefficients (k1, k2, p1, p2, k3); all zero for an ideal pinhole.
    pub distortion: [f64; 5],
}

impl CameraIntrinsics {
    /// Square-pixel camera with the principal point at the image centre and the given
    /// horizontal field of view.
    pub fn from_hfov(width_px: u32, height_px: u32, hfov_deg: f64, distortion: [f64; 5]) -> Self {
        let fx = (width_px as f64 / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        CameraIntrinsics {
            width_px,
            height_px,
            fx_px: fx,
            fy_px: fx,
            cx_px: (width_px as f64 - 1.0) / 2.0,
            cy_px: (height_px as f64 - 1.0) / 2.0,
            distortion,
        }
    }

    /// Camera matrix K.
    pub fn k_matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx_px, 0.0, self.cx_px, 0.0, self.fy_px, self.cy_px, 0.0, 0.0, 1.0,
        )
    }

    /// Half of the horizontal field of view, radians (to the image border, undistorted).
    pub fn half_hfov_rad(&self) -> f64 {
        ((self.width_px as f64 / 2.0) / self.fx_px).atan()
    }

    /// Whether the camera has any non-zero distortion coefficient.
    pub fn is_distorted(&self) -> bool {
        self.distortion.iter().any(|&c| c != 0.0)
    }

    /// Applies distortion to normalized image coordinates (x, y) = (X/Z, Y/Z).
    pub fn distort_normalized(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Projects a point given in camera coordinates (x right, y down, z forward) to pixels;
    /// `None` when it is not in front of the camera.
    pub fn project_camera_point(&self, p_cam: &Vector3<f64>) -> Option<[f64; 2]> {
        if p_cam.z <= 1e-9 {
            return None;
        }
        let (xd, yd) = self.distort_normalized(p_cam.x / p_cam.z, p_cam.y / p_cam.z);
        Some([self.fx_px * xd + self.cx_px, self.fy_px * yd + self.cy_px])
    }

    /// Projects a world point seen by a camera at `cam` to pixels (with distortion); `None`
    /// when it is not in front of the camera.
    pub fn project_world_point(&self, cam: &CameraPose, p_w: &Point3<f64>) -> Option<[f64; 2]> {
        self.project_camera_point(&cam.world_to_camera(p_w))
    }

    /// Whether a pixel lies inside the image, at least `margin_px` from its border.
    pub fn contains(&self, px: [f64; 2], margin_px: f64) -> bool {
        let lo = -0.5 + margin_px;
        px[0] >= lo
            && px[1] >= lo
            && px[0] <= self.width_px as f64 - 0.5 - margin_px
            && px[1] <= self.height_px as f64 - 0.5 - margin_px
    }
}

/// Pose of the camera in the world: the camera sits at the robot's position and at the
/// landmark centre's height (world z = 0), looking along the robot's heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    /// Camera-to-world rotation; its columns are the camera axes in world coordinates:
    /// x_c = (sin psi, -cos psi, 0), y_c = (0, 0, -1), z_c = (cos psi, sin psi, 0).
    pub r_cw: Rotation3<f64>,
    /// Camera centre in world coordinates, metres.
    pub centre_w: Point3<f64>,
}

impl CameraPose {
    /// Camera pose of a robot at `pose`.
    pub fn of_robot(pose: &Pose2) -> Self {
        CameraPose {
            r_cw: camera_to_world_rotation(pose.psi_rad),
            centre_w: Point3::new(pose.x_m, pose.y_m, 0.0),
        }
    }

    /// Transforms a world point into camera coordinates.
    pub fn world_to_camera(&self, p_w: &Point3<f64>) -> Vector3<f64> {
        self.r_cw.inverse() * (p_w - self.centre_w)
    }
}

/// Camera-to-world rotation R_cw(psi) of a camera whose optical axis is the robot x axis
/// (docs/control.md §5.4).
pub fn camera_to_world_rotation(psi_rad: f64) -> Rotation3<f64> {
    let (s, c) = psi_rad.sin_cos();
    Rotation3::from_matrix_unchecked(Matrix3::new(s, 0.0, c, -c, 0.0, s, 0.0, -1.0, 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hfov_sixty_degrees_at_640() {
        let k = CameraIntrinsics::from_hfov(640, 480, 60.0, [0.0; 5]);
        assert!((k.fx_px - 320.0 / 30f64.to_radians().tan()).abs() < 1e-9);
        assert!((k.half_hfov_rad().to_degrees() - 30.0).abs() < 1e-9);
    }

    #[test]
    fn point_to_the_robots_left_projects_left_of_centre() {
        let k = CameraIntrinsics::from_hfov(640, 480, 60.0, [0.0; 5]);
        let cam = CameraPose::of_robot(&Pose2 {
            x_m: 0.0,
            y_m: 0.0,
            psi_rad: 0.0,
        });
        // World +y is to the left of a robot heading along +x.
        let p = cam.world_to_camera(&Point3::new(2.0, 0.5, 0.0));
        let px = k.project_camera_point(&p).unwrap();
        assert!(px[0] < k.cx_px);
        assert!((px[1] - k.cy_px).abs() < 1e-9);
        // u - cx = -f tan(phi) with phi = atan(0.5 / 2).
        assert!(((px[0] - k.cx_px) + k.fx_px * 0.25).abs() < 1e-9);
    }

    #[test]
    fn point_above_projects_up() {
        let k = CameraIntrinsics::from_hfov(640, 480, 60.0, [0.0; 5]);
        let cam = CameraPose::of_robot(&Pose2 {
            x_m: 0.0,
            y_m: 0.0,
            psi_rad: 1.0,
        });
        let ahead = Point3::new(1.0f64.cos() * 2.0, 1.0f64.sin() * 2.0, 0.3);
        let px = k
            .project_camera_point(&cam.world_to_camera(&ahead))
            .unwrap();
        assert!(px[1] < k.cy_px);
        assert!((px[0] - k.cx_px).abs() < 1e-9);
    }

    #[test]
    fn rotation_is_orthonormal() {
        let r = camera_to_world_rotation(0.7);
        let m = r.matrix();
        assert!((m.transpose() * m - Matrix3::identity()).norm() < 1e-12);
        assert!((m.determinant() - 1.0).abs() < 1e-12);
    }
}
