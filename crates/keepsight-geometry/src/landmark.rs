//! The landmark: four LEDs on a square in a vertical plane through the world origin, centred
//! at camera height and facing the goal, each emitting into a cone about the plane normal.

use crate::angles::wrap_angle;
use crate::camera::{CameraIntrinsics, CameraPose};
use keepsight_msgs::Pose2;
use nalgebra::{Matrix3, Point3, Rotation3, Vector3};

/// Number of LEDs on the landmark.
pub const LED_COUNT: usize = 4;

/// Landmark geometry in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landmark {
    /// Side of the LED square, metres.
    pub side_m: f64,
    /// Direction the landmark faces (its plane normal), radians from world x. The goal image
    /// is taken from this direction, so it equals theta* when the landmark faces the goal.
    pub facing_rad: f64,
    /// Half angle of each LED's emission cone about the plane normal, radians.
    pub cone_half_angle_rad: f64,
}

impl Landmark {
    /// A landmark facing the goal pose `goal` (its normal points from the origin to the goal).
    pub fn facing_goal(side_m: f64, cone_half_angle_rad: f64, goal: &Pose2) -> Self {
        Landmark {
            side_m,
            facing_rad: goal.y_m.atan2(goal.x_m),
            cone_half_angle_rad,
        }
    }

    /// Unit normal of the LED plane (pointing toward the side the LEDs are seen from).
    pub fn normal_w(&self) -> Vector3<f64> {
        Vector3::new(self.facing_rad.cos(), self.facing_rad.sin(), 0.0)
    }

    /// Unit vector along the square's rows, pointing to the right of a viewer facing it.
    pub fn right_w(&self) -> Vector3<f64> {
        Vector3::new(-self.facing_rad.sin(), self.facing_rad.cos(), 0.0)
    }

    /// Signed distance of a world point from the LED plane, metres (positive on the side the
    /// LEDs are seen from). For the goal camera this is the d* of the homography
    /// H = R + t n*ᵀ/d* (docs/control.md §5.1).
    pub fn plane_distance_m(&self, p_w: &Point3<f64>) -> f64 {
        p_w.coords.dot(&self.normal_w())
    }

    /// Rotation from the landmark's object frame (x right, y up, z = plane normal towards the
    /// viewer; the frame of [`Landmark::led_points_object`]) to the world frame.
    pub fn object_to_world(&self) -> Rotation3<f64> {
        Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            self.right_w(),
            Vector3::z(),
            self.normal_w(),
        ]))
    }

    /// Angle of a robot position about the landmark, measured from the plane normal,
    /// radians in (-pi, pi]: 0 straight in front, ±pi/2 in the plane.
    pub fn viewing_angle_rad(&self, pose: &Pose2) -> f64 {
        wrap_angle(pose.y_m.atan2(pose.x_m) - self.facing_rad)
    }

    /// The pose from which the goal (reference) image is taken: the goal position, facing the
    /// landmark centre (phi* = 0, docs/design.md §3.4).
    pub fn goal_image_pose(&self, goal: &Pose2) -> Pose2 {
        Pose2 {
            x_m: goal.x_m,
            y_m: goal.y_m,
            psi_rad: wrap_angle((-goal.y_m).atan2(-goal.x_m)),
        }
    }

    /// World positions of the LEDs in order TL, TR, BR, BL as seen from the front (the order
    /// of OpenCV's `SOLVEPNP_IPPE_SQUARE`).
    pub fn led_points_w(&self) -> [Point3<f64>; LED_COUNT] {
        let h = self.side_m / 2.0;
        let right = self.right_w() * h;
        let up = Vector3::z() * h;
        let o = Point3::origin();
        [
            o - right + up,
            o + right + up,
            o + right - up,
            o - right - up,
        ]
    }

    /// LED positions in the landmark's own frame (x right, y up, z out of the plane), in
    /// IPPE_SQUARE order, metres.
    pub fn led_points_object(&self) -> [[f64; 3]; LED_COUNT] {
        let h = self.side_m / 2.0;
        [[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]]
    }

    /// Whether a viewer at `eye_w` lies inside the emission cone of the LED at `led_w`.
    pub fn emits_towards(&self, led_w: &Point3<f64>, eye_w: &Point3<f64>) -> bool {
        let to_eye = eye_w - led_w;
        let n = to_eye.norm();
        n > 1e-9 && to_eye.dot(&self.normal_w()) / n > self.cone_half_angle_rad.cos()
    }
}

/// Where each LED lands in the image for one robot pose (no image rendering).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LedProjection {
    /// Pixel (u, v) of each LED in TL, TR, BR, BL order; `None` when the LED is behind the
    /// camera or the camera is outside its emission cone.
    pub pixels: [Option<[f64; 2]>; LED_COUNT],
    /// Whether every LED is emitting towards the camera, in front of it and inside the image.
    pub all_in_image: bool,
}

impl LedProjection {
    /// Projects the landmark's LEDs for a robot at `pose`.
    pub fn of(camera: &CameraIntrinsics, landmark: &Landmark, pose: &Pose2) -> Self {
        let cam = CameraPose::of_robot(pose);
        let mut pixels = [None; LED_COUNT];
        let mut all_in_image = true;
        for (slot, led) in pixels.iter_mut().zip(landmark.led_points_w()) {
            let px = if landmark.emits_towards(&led, &cam.centre_w) {
                camera.project_camera_point(&cam.world_to_camera(&led))
            } else {
                None
            };
            all_in_image &= px.is_some_and(|p| camera.contains(p, 0.0));
            *slot = px;
        }
        LedProjection {
            pixels,
            all_in_image,
        }
    }

    /// Smallest and largest u over the projected LEDs (`u_left`, `u_right`), if all project.
    pub fn u_extremes(&self) -> Option<(f64, f64)> {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for p in &self.pixels {
            let u = (*p)?[0];
            lo = lo.min(u);
            hi = hi.max(u);
        }
        Some((lo, hi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (CameraIntrinsics, Landmark, Pose2) {
        let goal = Pose2 {
            x_m: -1.2,
            y_m: 0.0,
            psi_rad: 0.0,
        };
        (
            CameraIntrinsics::from_hfov(640, 480, 60.0, [0.0; 5]),
            Landmark::facing_goal(0.4, 80f64.to_radians(), &goal),
            goal,
        )
    }

    #[test]
    fn goal_view_is_a_centred_square_in_tl_tr_br_bl_order() {
        let (k, lm, goal) = setup();
        let proj = LedProjection::of(&k, &lm, &goal);
        assert!(proj.all_in_image);
        let p: Vec<[f64; 2]> = proj.pixels.iter().map(|p| p.unwrap()).collect();
        let side_px = k.fx_px * 0.4 / 1.2;
        assert!((p[1][0] - p[0][0] - side_px).abs() < 1e-9, "TR right of TL");
        assert!((p[3][1] - p[0][1] - side_px).abs() < 1e-9, "BL below TL");
        assert!((p[2][0] - p[1][0]).abs() < 1e-9 && (p[2][1] - p[3][1]).abs() < 1e-9);
        let cu = p.iter().map(|q| q[0]).sum::<f64>() / 4.0;
        assert!((cu - k.cx_px).abs() < 1e-9);
    }

    #[test]
    fn object_frame_maps_to_the_world_led_positions() {
        let (_, lm, goal) = setup();
        let r = lm.object_to_world();
        assert!(
            (r.matrix().determinant() - 1.0).abs() < 1e-12,
            "right-handed"
        );
        for (obj, w) in lm.led_points_object().iter().zip(lm.led_points_w()) {
            let p = r * Vector3::new(obj[0], obj[1], obj[2]);
            assert!((p - w.coords).norm() < 1e-12);
        }
        let g = Point3::new(goal.x_m, goal.y_m, 0.0);
        assert!((lm.plane_distance_m(&g) - 1.2).abs() < 1e-12);
        assert!(lm.viewing_angle_rad(&goal).abs() < 1e-12);
    }

    #[test]
    fn goal_image_pose_faces_the_landmark() {
        let (_, lm, _) = setup();
        let goal = Pose2 {
            x_m: -1.0,
            y_m: -1.0,
            psi_rad: 0.3,
        };
        let p = lm.goal_image_pose(&goal);
        assert!(crate::Polar::of(&p).phi_rad.abs() < 1e-12);
        assert_eq!((p.x_m, p.y_m), (goal.x_m, goal.y_m));
    }

    #[test]
    fn landmark_is_invisible_from_behind() {
        let (k, lm, _) = setup();
        let behind = Pose2 {
            x_m: 1.5,
            y_m: 0.0,
            psi_rad: core::f64::consts::PI,
        };
        let proj = LedProjection::of(&k, &lm, &behind);
        assert!(!proj.all_in_image);
        assert!(proj.pixels.iter().all(|p| p.is_none()));
    }

    #[test]
    fn turning_away_moves_the_landmark_out_of_the_image() {
        let (k, lm, mut pose) = setup();
        pose.psi_rad = 40f64.to_radians();
        assert!(!LedProjection::of(&k, &lm, &pose).all_in_image);
    }
}
