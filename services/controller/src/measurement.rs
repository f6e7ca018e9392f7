//! What the controller is told about each frame: a validity flag, the planar state
//! (r, theta, psi, phi) and the image features of Sec. V (u of the leftmost and rightmost
//! LED).

use keepsight_geometry::{CameraIntrinsics, Landmark, true_pose_estimate};
use keepsight_msgs::{PlantState, Pose2, PoseEstimate};

/// One measurement, as the controller consumes it (maps from
/// [`keepsight_msgs::PoseEstimate`] with [`Measurement::from_pose_estimate`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// Whether every LED was seen and the pose fields are meaningful.
    pub valid: bool,
    /// Distance from the landmark centre r, metres.
    pub r_m: f64,
    /// Polar angle theta = atan2(y, x), radians.
    pub theta_rad: f64,
    /// Heading psi, radians, counter-clockwise from world x.
    pub psi_rad: f64,
    /// Bearing of the landmark centre phi = wrap(pi + theta - psi) (eq. (1)), radians,
    /// positive to the robot's left.
    pub phi_rad: f64,
    /// Pixel u of the leftmost LED (the paper's u_2), pixels.
    pub u_left_px: f64,
    /// Pixel u of the rightmost LED (the paper's u_1), pixels.
    pub u_right_px: f64,
    /// When not valid: the landmark's bearing (phi convention) if part of it is still seen,
    /// so a search can turn the short way.
    pub bearing_hint_rad: Option<f64>,
}

impl Measurement {
    /// An invalid measurement carrying no information.
    pub fn invalid() -> Self {
        Measurement::default()
    }

    /// Whether the measurement can be acted on: valid, every field finite and r > 1 mm (an
    /// estimator glitch is treated like a lost landmark rather than divided by).
    pub fn is_usable(&self) -> bool {
        self.valid
            && self.r_m.is_finite()
            && self.r_m > 1e-3
            && [
                self.theta_rad,
                self.psi_rad,
                self.phi_rad,
                self.u_left_px,
                self.u_right_px,
            ]
            .iter()
            .all(|x| x.is_finite())
    }

    /// Maps a `vision/pose` sample. When it is invalid but some LEDs were found, their mean
    /// u gives the bearing hint (`intrinsics` converts pixels to angles).
    pub fn from_pose_estimate(pose: &PoseEstimate, intrinsics: &CameraIntrinsics) -> Self {
        if pose.valid {
            return Measurement {
                valid: true,
                r_m: pose.r_m,
                theta_rad: pose.theta_rad,
                psi_rad: pose.pose.psi_rad,
                phi_rad: pose.phi_rad,
                u_left_px: pose.u_left_px,
                u_right_px: pose.u_right_px,
                bearing_hint_rad: None,
            };
        }
        let found: Vec<f64> = pose
            .leds_px
            .iter()
            .take(pose.leds_found as usize)
            .filter(|p| p[0] != 0.0 || p[1] != 0.0)
            .map(|p| p[0] as f64)
            .collect();
        let bearing_hint_rad = (!found.is_empty()).then(|| {
            let u = found.iter().sum::<f64>() / found.len() as f64;
            bearing_of_u(u, intrinsics)
        });
        Measurement {
            bearing_hint_rad,
            ..Measurement::invalid()
        }
    }

    /// The ideal measurement of a robot at `pose`: the LEDs projected through the pinhole
    /// camera (no image rendering), i.e. the ground-truth pose source's estimate
    /// ([`keepsight_geometry::true_pose_estimate`]) as the controller reads it. Valid when
    /// every LED lands inside the image; otherwise the LEDs that do give the bearing hint.
    pub fn from_true_pose(
        pose: &Pose2,
        intrinsics: &CameraIntrinsics,
        landmark: &Landmark,
    ) -> Self {
        let state = PlantState {
            pose: *pose,
            ..PlantState::default()
        };
        let estimate = true_pose_estimate(intrinsics, landmark, &state, 0, 0);
        Self::from_pose_estimate(&estimate, intrinsics)
    }
}

/// Bearing (phi convention: positive to the left) of an image column u, radians:
/// u - c_x = -f tan(phi) (docs/control.md §1.1), ignoring distortion.
pub fn bearing_of_u(u_px: f64, intrinsics: &CameraIntrinsics) -> f64 {
    -((u_px - intrinsics.cx_px) / intrinsics.fx_px).atan()
}

#[cfg(test)]
mod tests {
    use super::*;
    use keepsight_msgs::PoseInvalidReason;

    fn camera() -> CameraIntrinsics {
        CameraIntrinsics::from_hfov(640, 480, 60.0, [0.0; 5])
    }

    #[test]
    fn valid_pose_estimate_maps_field_by_field() {
        let est = PoseEstimate {
            valid: true,
            pose: Pose2 {
                x_m: -1.0,
                y_m: 0.5,
                psi_rad: 0.2,
            },
            r_m: 1.118,
            theta_rad: 2.68,
            phi_rad: -0.1,
            u_left_px: 300.0,
            u_right_px: 350.0,
            ..PoseEstimate::default()
        };
        let m = Measurement::from_pose_estimate(&est, &camera());
        assert!(m.valid);
        assert_eq!(
            (m.r_m, m.theta_rad, m.psi_rad, m.phi_rad),
            (1.118, 2.68, 0.2, -0.1)
        );
        assert_eq!((m.u_left_px, m.u_right_px), (300.0, 350.0));
    }

    #[test]
    fn invalid_estimate_with_leds_on_the_left_hints_left() {
        let est = PoseEstimate {
            valid: false,
            reason: PoseInvalidReason::TooFewBlobs,
            leds_found: 2,
            leds_px: [[10.0, 200.0], [20.0, 260.0], [0.0, 0.0], [0.0, 0.0]],
            ..PoseEstimate::default()
        };
        let m = Measurement::from_pose_estimate(&est, &camera());
        assert!(!m.valid);
        assert!(m.bearing_hint_rad.unwrap() > 0.4);
        let none = Measurement::from_pose_estimate(&PoseEstimate::default(), &camera());
        assert_eq!(none.bearing_hint_rad, None);
    }

    #[test]
    fn true_pose_measurement_matches_geometry() {
        let goal = Pose2 {
            x_m: -1.2,
            y_m: 0.0,
            psi_rad: 0.0,
        };
        let lm = Landmark::facing_goal(0.4, 85f64.to_radians(), &goal);
        let m = Measurement::from_true_pose(&goal, &camera(), &lm);
        assert!(m.valid);
        let half_px = camera().fx_px * 0.2 / 1.2;
        assert!((m.u_left_px - (camera().cx_px - half_px)).abs() < 1e-9);
        assert!((m.u_right_px - (camera().cx_px + half_px)).abs() < 1e-9);
        // Turned 25 deg to the right: the landmark is on the left and partly out of the image.
        let turned = Pose2 {
            psi_rad: -25f64.to_radians(),
            ..goal
        };
        let m = Measurement::from_true_pose(&turned, &camera(), &lm);
        assert!(!m.valid);
        assert!(m.bearing_hint_rad.unwrap() > 0.2);
        // Facing away: nothing seen, no hint.
        let away = Pose2 {
            psi_rad: 3.0,
            ..goal
        };
        assert_eq!(
            Measurement::from_true_pose(&away, &camera(), &lm).bearing_hint_rad,
            None
        );
    }
}
