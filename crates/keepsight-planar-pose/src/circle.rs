//! One column (two LEDs one above the other, or a single LED): the circle of poses its
//! pixels allow, and the pose on it a prior prefers.

use crate::error::PlanarError;
use crate::geometry::{LedLayout, PlanarCamera, PlanarPose, wrap_angle};
use crate::observation::LedObservation;
use nalgebra::{Matrix3, Vector2, Vector3};

/// The poses that image one column exactly.
///
/// The column's known ground point p, the mean ground point q̄ = (D, S) of its LEDs in the
/// camera's horizontal frame ([`PlanarCamera::ground_point_m`]), its range rho = |q̄| and
/// bearing beta = atan2(S, D) fix only the camera centre on a circle of radius rho about p:
/// at the angle gamma about p,
///
/// ```text
/// c = p + rho (cos gamma, sin gamma),   psi = gamma + pi - beta,
/// robot = c - d (cos psi, sin psi)     (d: the camera's forward offset).
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnCircle {
    /// The column's ground point p, metres.
    pub centre_m: Vector2<f64>,
    /// Ground range rho from the camera to the column, metres.
    pub radius_m: f64,
    /// Bearing beta of the column from the optical axis, positive to the left, radians.
    pub bearing_rad: f64,
    /// The camera's forward offset d, metres.
    pub forward_offset_m: f64,
}

impl ColumnCircle {
    /// The circle of LEDs `observations` (all in one column; the first one's ground point
    /// is taken as the column's).
    pub fn of(
        camera: &PlanarCamera,
        layout: &LedLayout,
        observations: &[LedObservation],
    ) -> Result<Self, PlanarError> {
        let first = observations.first().ok_or(PlanarError::NoLeds)?;
        let mut q_bar = Vector2::zeros();
        for o in observations {
            let led = &layout.leds_m[o.id];
            q_bar += camera
                .ground_point_m(o.u_px, o.v_px, camera.led_height_m(led))
                .ok_or(PlanarError::NoRange(o.id))?;
        }
        q_bar /= observations.len() as f64;
        Ok(ColumnCircle {
            centre_m: layout.ground_m(first.id),
            radius_m: q_bar.norm(),
            bearing_rad: q_bar.y.atan2(q_bar.x),
            forward_offset_m: camera.forward_offset_m,
        })
    }

    /// The robot pose whose camera is at angle `gamma_rad` about the column.
    pub fn pose_at(&self, gamma_rad: f64) -> PlanarPose {
        let psi = wrap_angle(gamma_rad + core::f64::consts::PI - self.bearing_rad);
        let c = self.centre_m + Vector2::new(gamma_rad.cos(), gamma_rad.sin()) * self.radius_m;
        let d = self.forward_offset_m;
        PlanarPose::new(c.x - d * psi.cos(), c.y - d * psi.sin(), psi)
    }

    /// The angle about the column of the camera of a robot at `pose`: gamma = atan2(c - p).
    pub fn angle_of(&self, pose: &PlanarPose) -> f64 {
        let d = self.forward_offset_m;
        let c = Vector2::new(
            pose.x_m + d * pose.psi_rad.cos(),
            pose.y_m + d * pose.psi_rad.sin(),
        );
        let v = c - self.centre_m;
        v.y.atan2(v.x)
    }

    /// The pose on the circle nearest the prior (mean mu, information Omega) in its
    /// Mahalanobis distance (s(gamma) - mu)ᵀ Omega (s(gamma) - mu): a golden-section search
    /// on gamma within 0.5 rad of the prior camera's angle, to 1e-12 rad. This is where the
    /// refinement converges as the pixel noise goes to zero.
    pub fn nearest_to_prior(&self, mean: &PlanarPose, information: &Matrix3<f64>) -> PlanarPose {
        let cost = |g: f64| {
            let p = self.pose_at(g);
            let e = Vector3::new(
                p.x_m - mean.x_m,
                p.y_m - mean.y_m,
                wrap_angle(p.psi_rad - mean.psi_rad),
            );
            e.dot(&(information * e))
        };
        let g0 = self.angle_of(mean);
        let ratio = (5f64.sqrt() - 1.0) / 2.0;
        let (mut a, mut b) = (g0 - 0.5, g0 + 0.5);
        let (mut c, mut d) = (b - ratio * (b - a), a + ratio * (b - a));
        let (mut fc, mut fd) = (cost(c), cost(d));
        while b - a > 1e-12 {
            if fc < fd {
                (b, d, fd) = (d, c, fc);
                c = b - ratio * (b - a);
                fc = cost(c);
            } else {
                (a, c, fc) = (c, d, fd);
                d = a + ratio * (b - a);
                fd = cost(d);
            }
        }
        self.pose_at((a + b) / 2.0)
    }
}
