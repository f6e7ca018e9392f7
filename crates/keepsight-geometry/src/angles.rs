//! Angle helpers and the planar polar conventions of docs/design.md §3.

use core::f64::consts::PI;
use keepsight_msgs::Pose2;

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(angle_rad: f64) -> f64 {
    let mut a = angle_rad % (2.0 * PI);
    if a <= -PI {
        a += 2.0 * PI;
    } else if a > PI {
        a -= 2.0 * PI;
    }
    a
}

/// Polar coordinates of a robot pose about the landmark (paper eq. (1)):
/// r = |(x, y)|, theta = atan2(y, x), phi = wrap(pi + theta - psi).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polar {
    /// Distance from the landmark centre, metres.
    pub r_m: f64,
    /// Polar angle about the landmark, radians.
    pub theta_rad: f64,
    /// Heading, radians (copied from the pose).
    pub psi_rad: f64,
    /// Bearing of the landmark centre from the optical axis, radians, positive to the left
    /// (eq. (1): psi + phi = pi + theta).
    pub phi_rad: f64,
}

impl Polar {
    /// Polar coordinates of `pose`.
    pub fn of(pose: &Pose2) -> Self {
        let r_m = pose.x_m.hypot(pose.y_m);
        let theta_rad = pose.y_m.atan2(pose.x_m);
        Polar {
            r_m,
            theta_rad,
            psi_rad: pose.psi_rad,
            phi_rad: wrap_angle(PI + theta_rad - pose.psi_rad),
        }
    }

    /// The Cartesian pose with these polar coordinates (phi is implied by psi).
    pub fn to_pose(r_m: f64, theta_rad: f64, psi_rad: f64) -> Pose2 {
        Pose2 {
            x_m: r_m * theta_rad.cos(),
            y_m: r_m * theta_rad.sin(),
            psi_rad: wrap_angle(psi_rad),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn wrap_is_in_range_and_congruent(a in -100.0f64..100.0) {
            let w = wrap_angle(a);
            prop_assert!(w > -PI - 1e-12 && w <= PI + 1e-12);
            let k = (a - w) / (2.0 * PI);
            prop_assert!((k - k.round()).abs() < 1e-9);
        }
    }

    #[test]
    fn facing_the_landmark_gives_zero_phi() {
        let p = Polar::of(&Pose2 {
            x_m: -1.2,
            y_m: 0.0,
            psi_rad: 0.0,
        });
        assert!((p.r_m - 1.2).abs() < 1e-12);
        assert!((p.theta_rad - PI).abs() < 1e-12);
        assert!(p.phi_rad.abs() < 1e-12);
    }

    #[test]
    fn landmark_to_the_left_gives_positive_phi() {
        // Robot at (-1, 0) heading slightly right of the landmark (psi < 0): landmark on its left.
        let p = Polar::of(&Pose2 {
            x_m: -1.0,
            y_m: 0.0,
            psi_rad: -0.2,
        });
        assert!((p.phi_rad - 0.2).abs() < 1e-12);
    }
}
