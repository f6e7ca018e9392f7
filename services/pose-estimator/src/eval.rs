//! Evaluation helpers shared by the accuracy test, the accuracy example and the bench: poses
//! spread over the visible annulus and error statistics.

use keepsight_geometry::{CameraIntrinsics, Landmark, LedProjection, Polar, wrap_angle};
use keepsight_msgs::Pose2;

/// Where test poses are drawn from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnnulusSpec {
    /// Smallest distance from the landmark, metres.
    pub r_min_m: f64,
    /// Largest distance from the landmark, metres.
    pub r_max_m: f64,
    /// Largest |angle| of the robot position from the landmark normal, radians.
    pub max_view_angle_rad: f64,
    /// Every LED at least this far inside the image, pixels.
    pub image_margin_px: f64,
}

/// The `i`-th element of the Halton sequence in `base` (a low-discrepancy point in [0, 1)).
pub fn halton(mut i: u64, base: u64) -> f64 {
    let (mut f, mut r) = (1.0, 0.0);
    while i > 0 {
        f /= base as f64;
        r += f * (i % base) as f64;
        i /= base;
    }
    r
}

/// `count` robot poses spread evenly (Halton in r, viewing angle and bearing) over the
/// annulus, each with every LED inside the image by the margin; `offset` selects another,
/// equally spread set (a seed).
pub fn annulus_poses(
    spec: &AnnulusSpec,
    intrinsics: &CameraIntrinsics,
    landmark: &Landmark,
    count: usize,
    offset: u64,
) -> Vec<Pose2> {
    let mut poses = Vec::with_capacity(count);
    let mut i = offset + 1;
    while poses.len() < count {
        let r = spec.r_min_m + (spec.r_max_m - spec.r_min_m) * halton(i, 2);
        let alpha = spec.max_view_angle_rad * (2.0 * halton(i, 3) - 1.0);
        let theta = landmark.facing_rad + alpha;
        // Bearing range that could keep the landmark in view; rejected below if it does not.
        let phi_max = intrinsics.half_hfov_rad();
        let phi = phi_max * (2.0 * halton(i, 5) - 1.0);
        i += 1;
        let pose = Polar::to_pose(r, theta, wrap_angle(core::f64::consts::PI + theta - phi));
        let proj = LedProjection::of(intrinsics, landmark, &pose);
        if proj.all_in_image
            && proj
                .pixels
                .iter()
                .all(|p| p.is_some_and(|p| intrinsics.contains(p, spec.image_margin_px)))
        {
            poses.push(pose);
        }
    }
    poses
}

/// Position and heading error of an estimate against the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseError {
    /// Euclidean position error, metres.
    pub position_m: f64,
    /// |heading error|, radians.
    pub heading_rad: f64,
}

impl PoseError {
    /// Error of `estimate` against `truth`.
    pub fn of(estimate: &Pose2, truth: &Pose2) -> Self {
        PoseError {
            position_m: (estimate.x_m - truth.x_m).hypot(estimate.y_m - truth.y_m),
            heading_rad: wrap_angle(estimate.psi_rad - truth.psi_rad).abs(),
        }
    }
}

/// The `q`-quantile (0..=1) of `values` (nearest rank); NaN when empty.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halton_is_a_van_der_corput_sequence() {
        assert_eq!(halton(1, 2), 0.5);
        assert_eq!(halton(2, 2), 0.25);
        assert_eq!(halton(3, 2), 0.75);
        assert!((halton(1, 3) - 1.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn quantiles_use_nearest_rank() {
        let v = [5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 0.95), 5.0);
        assert_eq!(quantile(&v, 0.0), 1.0);
    }

    #[test]
    fn sampled_poses_cover_the_annulus_with_all_leds_in_view() {
        let k = CameraIntrinsics::from_hfov(640, 480, 60.0, [0.0; 5]);
        let goal = Pose2 {
            x_m: -1.2,
            y_m: 0.0,
            psi_rad: 0.0,
        };
        let lm = Landmark::facing_goal(0.4, 85f64.to_radians(), &goal);
        let spec = AnnulusSpec {
            r_min_m: 1.2,
            r_max_m: 2.4,
            max_view_angle_rad: 70f64.to_radians(),
            image_margin_px: 10.0,
        };
        let poses = annulus_poses(&spec, &k, &lm, 200, 0);
        assert_eq!(poses.len(), 200);
        let r: Vec<f64> = poses.iter().map(|p| Polar::of(p).r_m).collect();
        assert!(quantile(&r, 0.05) < 1.35 && quantile(&r, 0.95) > 2.25);
        for p in &poses {
            assert!(lm.viewing_angle_rad(p).abs() <= spec.max_view_angle_rad + 1e-12);
            assert!(LedProjection::of(&k, &lm, p).all_in_image);
        }
    }
}
