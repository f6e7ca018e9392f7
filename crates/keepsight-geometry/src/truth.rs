//! Ground truth as a pose source: the `vision/pose` sample an ideal sensor would publish for
//! a plant state (the true pose, and the LEDs projected through the pinhole camera with no
//! image rendered). The pose estimator publishes it in `controller.estimator =
//! "ground-truth"` mode and the in-process engine uses it in the same mode, so the
//! controller always consumes poses.

use crate::{CameraIntrinsics, LED_COUNT, Landmark, LedProjection, Polar};
use keepsight_msgs::{PlantState, PoseEstimate, PoseInvalidReason};

/// The ideal pose estimate of frame `frame_seq`, captured at `capture_time_ns` while the
/// plant was in `state`. Valid when every LED lands inside the image (pose fields exact,
/// `u_left_px` / `u_right_px` the projected extremes); otherwise invalid with reason
/// `too-few-blobs` and the LEDs that do land in the image in `leds_px` (so a search can
/// turn towards them). `publish_time_ns` is left 0 for the wiring to stamp.
pub fn true_pose_estimate(
    intrinsics: &CameraIntrinsics,
    landmark: &Landmark,
    state: &PlantState,
    frame_seq: u64,
    capture_time_ns: u64,
) -> PoseEstimate {
    let pose = state.pose;
    let projection = LedProjection::of(intrinsics, landmark, &pose);
    let mut out = PoseEstimate {
        frame_seq,
        capture_time_ns,
        truth: pose,
        truth_valid: true,
        ..PoseEstimate::default()
    };
    let seen = projection
        .pixels
        .iter()
        .flatten()
        .filter(|p| intrinsics.contains(**p, 0.0));
    for (slot, p) in out.leds_px.iter_mut().zip(seen).take(LED_COUNT) {
        *slot = [p[0] as f32, p[1] as f32];
        out.leds_found += 1;
    }
    match projection.u_extremes().filter(|_| projection.all_in_image) {
        Some((u_left_px, u_right_px)) => {
            let polar = Polar::of(&pose);
            out.valid = true;
            out.reason = PoseInvalidReason::Valid;
            out.pose = pose;
            out.r_m = polar.r_m;
            out.theta_rad = polar.theta_rad;
            out.phi_rad = polar.phi_rad;
            out.u_left_px = u_left_px;
            out.u_right_px = u_right_px;
            // All four seen: keep them in the landmark's TL, TR, BR, BL order.
            for (slot, p) in out
                .leds_px
                .iter_mut()
                .zip(projection.pixels.iter().flatten())
            {
                *slot = [p[0] as f32, p[1] as f32];
            }
        }
        None => out.reason = PoseInvalidReason::TooFewBlobs,
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use keepsight_msgs::Pose2;

    fn setup() -> (CameraIntrinsics, Landmark, Pose2) {
        let goal = Pose2 {
            x_m: -1.2,
            y_m: 0.0,
            psi_rad: 0.0,
        };
        let camera = CameraIntrinsics::from_hfov(640, 480, 60.0, [0.0; 5]);
        let landmark = Landmark::facing_goal(0.4, 85f64.to_radians(), &goal);
        (camera, landmark, goal)
    }

    #[test]
    fn the_goal_view_is_valid_with_exact_polar_fields() {
        let (camera, landmark, goal) = setup();
        let state = PlantState {
            pose: goal,
            ..PlantState::default()
        };
        let p = true_pose_estimate(&camera, &landmark, &state, 7, 99);
        assert!(p.valid && p.truth_valid);
        assert_eq!((p.frame_seq, p.capture_time_ns), (7, 99));
        assert_eq!(p.pose, goal);
        assert_eq!(p.leds_found, 4);
        let polar = Polar::of(&goal);
        assert_eq!(
            (p.r_m, p.theta_rad, p.phi_rad),
            (polar.r_m, polar.theta_rad, polar.phi_rad)
        );
        let (lo, hi) = LedProjection::of(&camera, &landmark, &goal)
            .u_extremes()
            .unwrap();
        assert_eq!((p.u_left_px, p.u_right_px), (lo, hi));
    }

    #[test]
    fn a_partial_view_is_invalid_and_keeps_the_seen_leds() {
        let (camera, landmark, goal) = setup();
        let state = PlantState {
            pose: Pose2 {
                psi_rad: -25f64.to_radians(),
                ..goal
            },
            ..PlantState::default()
        };
        let p = true_pose_estimate(&camera, &landmark, &state, 0, 0);
        assert!(!p.valid);
        assert_eq!(p.reason, PoseInvalidReason::TooFewBlobs);
        assert!(p.leds_found >= 1 && p.leds_found < 4);
        // The seen LEDs are left of the centre column: the landmark is to the left.
        assert!(p.leds_px[0][0] < camera.cx_px as f32);
    }
}
