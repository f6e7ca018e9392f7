//! Optional temporal filter: an extended Kalman filter on the planar pose (x, y, psi),
//! predicted with the unicycle kinematics (paper eq. (3)) driven by the commanded velocities
//! and corrected with each frame's measurement of (r, theta, phi).
//!
//! The measurement is taken in polar form because its noise is: phi (the landmark centre's
//! bearing) comes straight from pixels and is precise; r comes from the image size of the
//! square; theta, the angle around the landmark, comes from perspective and foreshortening and
//! is the weakly observable one (docs/control.md §5.7). Their standard deviations follow
//! from a centroid noise `sigma_c` (f = focal length, L = side, d = distance, alpha = viewing
//! angle from the landmark normal):
//! - sigma_phi = sigma_c / f;
//! - sigma_r = sqrt(2) sigma_c d² / (f L) (height of the square h = f L / d);
//! - sigma_theta from two sources of information combined: perspective (the near side is
//!   taller by f L² sin(alpha) / d², read through 2 sigma_c) and foreshortening (the width
//!   f L cos(alpha) / d, read through sqrt(2) sigma_c).

use keepsight_config::EstimatorConfig;
use keepsight_geometry::unicycle::exact_arc;
use keepsight_geometry::{CameraIntrinsics, Polar, wrap_angle};
use keepsight_msgs::Pose2;
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};

/// Innovations beyond this squared Mahalanobis distance (chi², 3 dof, p = 0.999) are
/// rejected as outliers.
const GATE_CHI2: f64 = 16.27;
/// After this many consecutive rejected measurements the filter restarts from the next one.
const MAX_REJECTIONS: u32 = 5;
/// A gap longer than this without any measurement restarts the filter, seconds.
const MAX_GAP_S: f64 = 2.0;
/// Without a command this recent the motion is unknown and measurements pass through
/// unfiltered (the filter restarts from each), seconds. Keeps a caller that never calls
/// `on_command`, or a stopped controller, from dragging the pose along a stale command.
pub const COMMAND_TIMEOUT_S: f64 = 0.5;

/// Measurement noise model (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementModel {
    /// Centroid noise, pixels.
    pub centroid_sigma_px: f64,
    /// Focal length, pixels.
    pub focal_px: f64,
    /// Landmark side, metres.
    pub side_m: f64,
    /// Direction the landmark faces, radians (theta of its normal).
    pub facing_rad: f64,
}

impl MeasurementModel {
    /// Standard deviations of (r, theta, phi) for a robot at `r_m`, `theta_rad`.
    pub fn sigmas(&self, r_m: f64, theta_rad: f64) -> Vector3<f64> {
        let (f, l, s) = (self.focal_px, self.side_m, self.centroid_sigma_px);
        let alpha = wrap_angle(theta_rad - self.facing_rad);
        let d2 = r_m * r_m;
        let info_persp = (f * l * l * alpha.cos() / (2.0 * s * d2)).powi(2);
        let info_fore = (f * l * alpha.sin() / (2f64.sqrt() * s * r_m)).powi(2);
        Vector3::new(
            2f64.sqrt() * s * d2 / (f * l),
            1.0 / (info_persp + info_fore).sqrt(),
            s / f,
        )
    }
}

/// A measurement of the pose in polar form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolarMeasurement {
    /// Distance from the landmark, metres.
    pub r_m: f64,
    /// Polar angle, radians.
    pub theta_rad: f64,
    /// Landmark bearing from the optical axis, radians.
    pub phi_rad: f64,
}

/// The EKF state.
#[derive(Debug, Clone)]
pub struct PoseEkf {
    model: MeasurementModel,
    speed_sigma_mps: f64,
    turn_sigma_radps: f64,
    state: Option<(Vector3<f64>, Matrix3<f64>)>,
    time_ns: u64,
    command: (f64, f64),
    last_command_ns: Option<u64>,
    rejections: u32,
}

impl PoseEkf {
    /// A filter with the noise settings of `config`.
    pub fn new(
        config: &EstimatorConfig,
        intrinsics: &CameraIntrinsics,
        side_m: f64,
        facing_rad: f64,
    ) -> Self {
        PoseEkf {
            model: MeasurementModel {
                centroid_sigma_px: config.ekf_centroid_sigma_px,
                focal_px: 0.5 * (intrinsics.fx_px + intrinsics.fy_px),
                side_m,
                facing_rad,
            },
            speed_sigma_mps: config.ekf_speed_sigma_mps,
            turn_sigma_radps: config.ekf_turn_rate_sigma_radps,
            state: None,
            time_ns: 0,
            command: (0.0, 0.0),
            last_command_ns: None,
            rejections: 0,
        }
    }

    /// The commanded velocities from `time_ns` on (piecewise constant between commands).
    pub fn on_command(&mut self, v_mps: f64, omega_radps: f64, time_ns: u64) {
        if time_ns > self.time_ns {
            self.predict_to(time_ns);
        }
        self.command = (v_mps, omega_radps);
        self.last_command_ns = Some(self.last_command_ns.map_or(time_ns, |t| t.max(time_ns)));
    }

    /// Corrects the state with a measurement taken at `time_ns`; returns the filtered pose.
    pub fn update(&mut self, z: &PolarMeasurement, time_ns: u64) -> Pose2 {
        let gap_s = time_ns.abs_diff(self.time_ns) as f64 * 1e-9;
        let commanded = self
            .last_command_ns
            .is_some_and(|t| time_ns.saturating_sub(t) as f64 * 1e-9 <= COMMAND_TIMEOUT_S);
        if !commanded
            || self.state.is_none()
            || gap_s > MAX_GAP_S
            || self.rejections >= MAX_REJECTIONS
        {
            self.initialise(z, time_ns);
            return self.pose().expect("initialised");
        }
        self.predict_to(time_ns);
        let (x, p) = self.state.expect("checked");
        let (r, th) = (x[0].hypot(x[1]), x[1].atan2(x[0]));
        let predicted = Vector3::new(r, th, wrap_angle(core::f64::consts::PI + th - x[2]));
        let innovation = Vector3::new(
            z.r_m - predicted[0],
            wrap_angle(z.theta_rad - predicted[1]),
            wrap_angle(z.phi_rad - predicted[2]),
        );
        let h = Matrix3::new(
            x[0] / r,
            x[1] / r,
            0.0,
            -x[1] / (r * r),
            x[0] / (r * r),
            0.0,
            -x[1] / (r * r),
            x[0] / (r * r),
            -1.0,
        );
        let sig = self.model.sigmas(z.r_m, z.theta_rad);
        let rm = Matrix3::from_diagonal(&sig.component_mul(&sig));
        let s = h * p * h.transpose() + rm;
        let Some(s_inv) = s.try_inverse() else {
            return self.pose().expect("state");
        };
        if (innovation.transpose() * s_inv * innovation)[0] > GATE_CHI2 {
            self.rejections += 1;
            return self.pose().expect("state");
        }
        self.rejections = 0;
        let k = p * h.transpose() * s_inv;
        let mut xn = x + k * innovation;
        xn[2] = wrap_angle(xn[2]);
        let i_kh = Matrix3::identity() - k * h;
        // Joseph form keeps P symmetric positive definite.
        let pn = i_kh * p * i_kh.transpose() + k * rm * k.transpose();
        self.state = Some((xn, pn));
        self.pose().expect("state")
    }

    /// The current filtered pose, if initialised.
    pub fn pose(&self) -> Option<Pose2> {
        self.state.map(|(x, _)| Pose2 {
            x_m: x[0],
            y_m: x[1],
            psi_rad: x[2],
        })
    }

    /// Forgets the state and the commands; the next measurement restarts the filter.
    pub fn reset(&mut self) {
        self.state = None;
        self.rejections = 0;
        self.last_command_ns = None;
        self.command = (0.0, 0.0);
    }

    fn initialise(&mut self, z: &PolarMeasurement, time_ns: u64) {
        let psi = wrap_angle(core::f64::consts::PI + z.theta_rad - z.phi_rad);
        let sig = self.model.sigmas(z.r_m, z.theta_rad);
        let (c, s) = (z.theta_rad.cos(), z.theta_rad.sin());
        // Covariance of (x, y, psi) = J diag(sig²) Jᵀ for (r, theta, phi) -> (x, y, psi).
        let j = Matrix3::new(c, -z.r_m * s, 0.0, s, z.r_m * c, 0.0, 0.0, 1.0, -1.0);
        let p = j * Matrix3::from_diagonal(&sig.component_mul(&sig)) * j.transpose();
        self.state = Some((Vector3::new(z.r_m * c, z.r_m * s, psi), p));
        self.time_ns = time_ns;
        self.rejections = 0;
    }

    fn predict_to(&mut self, time_ns: u64) {
        let Some((x, p)) = self.state else {
            self.time_ns = time_ns;
            return;
        };
        if time_ns <= self.time_ns {
            return;
        }
        let dt = (time_ns - self.time_ns) as f64 * 1e-9;
        let (v, w) = self.command;
        // The mean moves along the unicycle's exact arc (the plant's own kinematics); the
        // Jacobians are those of the midpoint step, its first-order expansion.
        let moved = exact_arc(
            &Pose2 {
                x_m: x[0],
                y_m: x[1],
                psi_rad: x[2],
            },
            v,
            w,
            dt,
        );
        let xn = Vector3::new(moved.x_m, moved.y_m, moved.psi_rad);
        let mid = x[2] + 0.5 * w * dt;
        let f = Matrix3::new(
            1.0,
            0.0,
            -v * dt * mid.sin(),
            0.0,
            1.0,
            v * dt * mid.cos(),
            0.0,
            0.0,
            1.0,
        );
        let g = Matrix3x2::new(dt * mid.cos(), 0.0, dt * mid.sin(), 0.0, 0.0, dt);
        let q_cmd = Matrix2::from_diagonal(&Vector2::new(
            self.speed_sigma_mps.powi(2),
            self.turn_sigma_radps.powi(2),
        ));
        let pn = f * p * f.transpose() + g * q_cmd * g.transpose();
        self.state = Some((xn, pn));
        self.time_ns = time_ns;
    }
}

/// The polar measurement of a pose whose bearing was measured in the image.
pub fn polar_measurement(pose: &Pose2, phi_rad: f64) -> PolarMeasurement {
    let p = Polar::of(pose);
    PolarMeasurement {
        r_m: p.r_m,
        theta_rad: p.theta_rad,
        phi_rad,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ekf() -> PoseEkf {
        let k = CameraIntrinsics::from_hfov(640, 480, 60.0, [0.0; 5]);
        PoseEkf::new(&EstimatorConfig::default(), &k, 0.4, core::f64::consts::PI)
    }

    #[test]
    fn theta_is_the_weak_direction_and_grows_with_distance() {
        let m = ekf().model;
        let near = m.sigmas(1.2, core::f64::consts::PI);
        let far = m.sigmas(2.4, core::f64::consts::PI);
        assert!(near[1] * 1.2 > near[0], "tangential worse than radial");
        assert!(
            (far[1] / near[1] - 4.0).abs() < 1e-9,
            "frontal: grows as d²"
        );
        assert!(near[2] < near[1] / 10.0, "bearing is precise");
    }

    #[test]
    fn prediction_follows_the_commanded_motion() {
        let mut f = ekf();
        let z = PolarMeasurement {
            r_m: 2.0,
            theta_rad: core::f64::consts::PI,
            phi_rad: 0.0,
        };
        f.update(&z, 0);
        f.on_command(0.2, 0.0, 0);
        f.on_command(0.0, 0.0, 1_000_000_000);
        let p = f.pose().unwrap();
        assert!((p.x_m - (-1.8)).abs() < 1e-9 && p.y_m.abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn repeated_measurements_of_a_still_robot_shrink_the_error() {
        let mut f = ekf();
        let truth = PolarMeasurement {
            r_m: 2.4,
            theta_rad: 2.8,
            phi_rad: 0.1,
        };
        let sig = f.model.sigmas(truth.r_m, truth.theta_rad);
        // A deterministic zero-mean sequence of +-1 sigma errors in theta, robot commanded
        // to stand still.
        for k in 0..200u64 {
            f.on_command(0.0, 0.0, k * 33_000_000);
            let s = if k % 2 == 0 { 1.0 } else { -1.0 };
            let z = PolarMeasurement {
                theta_rad: truth.theta_rad + s * sig[1],
                ..truth
            };
            f.update(&z, k * 33_000_000);
        }
        let p = Polar::of(&f.pose().unwrap());
        assert!((p.theta_rad - truth.theta_rad).abs() < 0.1 * sig[1]);
        assert!((p.r_m - truth.r_m).abs() < 1e-3);
    }

    #[test]
    fn without_recent_commands_measurements_pass_through() {
        let mut f = ekf();
        let a = PolarMeasurement {
            r_m: 2.0,
            theta_rad: 3.0,
            phi_rad: 0.1,
        };
        let b = PolarMeasurement { r_m: 2.1, ..a };
        f.update(&a, 0);
        let p = Polar::of(&f.update(&b, 33_000_000));
        assert!((p.r_m - 2.1).abs() < 1e-12, "never commanded: unfiltered");
        f.on_command(0.0, 0.0, 33_000_000);
        let p = Polar::of(&f.update(&a, 66_000_000));
        assert!(p.r_m > 2.0 + 1e-6, "commanded: filtered");
        let p = Polar::of(&f.update(&b, 2_000_000_000));
        assert!(
            (p.r_m - 2.1).abs() < 1e-12,
            "command stale: unfiltered again"
        );
    }

    #[test]
    fn an_outlier_is_gated() {
        let mut f = ekf();
        let z = PolarMeasurement {
            r_m: 2.0,
            theta_rad: 3.0,
            phi_rad: 0.0,
        };
        f.on_command(0.0, 0.0, 0);
        f.update(&z, 0);
        let before = f.pose().unwrap();
        let wild = PolarMeasurement { r_m: 3.0, ..z };
        let after = f.update(&wild, 33_000_000);
        assert_eq!(before, after);
    }
}
