//! The kinematic unicycle, paper eq. (3): x' = v cos psi, y' = v sin psi, psi' = omega, with
//! (v, omega) held constant over one step. One implementation for the plant's integration
//! ([`exact_arc`] or [`rk4`], `plant.integrator`) and the synthetic camera's motion blur.

use crate::wrap_angle;
use keepsight_msgs::Pose2;

/// Exact solution of eq. (3) for constant inputs: a circular arc (a straight line when
/// omega = 0). `dt_s` may be negative (the pose that long before).
pub fn exact_arc(pose: &Pose2, v_mps: f64, omega_radps: f64, dt_s: f64) -> Pose2 {
    let psi0 = pose.psi_rad;
    let dpsi = omega_radps * dt_s;
    let (dx, dy) = if dpsi.abs() < 1e-9 {
        // Second-order expansion avoids 0/0 for (nearly) straight motion.
        let mid = psi0 + dpsi / 2.0;
        (v_mps * dt_s * mid.cos(), v_mps * dt_s * mid.sin())
    } else {
        let radius = v_mps / omega_radps;
        (
            radius * ((psi0 + dpsi).sin() - psi0.sin()),
            -radius * ((psi0 + dpsi).cos() - psi0.cos()),
        )
    };
    Pose2 {
        x_m: pose.x_m + dx,
        y_m: pose.y_m + dy,
        psi_rad: wrap_angle(psi0 + dpsi),
    }
}

/// Classic fourth-order Runge-Kutta step of eq. (3).
pub fn rk4(pose: &Pose2, v_mps: f64, omega_radps: f64, dt_s: f64) -> Pose2 {
    let f = |psi: f64| (v_mps * psi.cos(), v_mps * psi.sin(), omega_radps);
    let psi0 = pose.psi_rad;
    let k1 = f(psi0);
    let k2 = f(psi0 + 0.5 * dt_s * k1.2);
    let k3 = f(psi0 + 0.5 * dt_s * k2.2);
    let k4 = f(psi0 + dt_s * k3.2);
    let w = dt_s / 6.0;
    Pose2 {
        x_m: pose.x_m + w * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
        y_m: pose.y_m + w * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
        psi_rad: wrap_angle(psi0 + w * (k1.2 + 2.0 * k2.2 + 2.0 * k3.2 + k4.2)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;
    use proptest::prelude::*;

    #[test]
    fn quarter_circle_ends_where_geometry_says() {
        // v = 1, omega = 1: a unit circle; after pi/2 from (0,0) heading +x we are at (1,1).
        let p = exact_arc(&Pose2::default(), 1.0, 1.0, PI / 2.0);
        assert!((p.x_m - 1.0).abs() < 1e-12 && (p.y_m - 1.0).abs() < 1e-12);
        assert!((p.psi_rad - PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn straight_line_without_rotation() {
        let start = Pose2 {
            x_m: 1.0,
            y_m: 2.0,
            psi_rad: 0.3,
        };
        let p = exact_arc(&start, -0.5, 0.0, 2.0);
        assert!((p.x_m - (1.0 - 0.3f64.cos())).abs() < 1e-12);
        assert!((p.y_m - (2.0 - 0.3f64.sin())).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn rk4_agrees_with_the_exact_arc(
            v in -0.5f64..0.5, w in -2.0f64..2.0, psi in -3.0f64..3.0, dt in 0.0001f64..0.01
        ) {
            let start = Pose2 { x_m: 0.4, y_m: -1.0, psi_rad: psi };
            let a = exact_arc(&start, v, w, dt);
            let b = rk4(&start, v, w, dt);
            prop_assert!((a.x_m - b.x_m).abs() < 1e-10);
            prop_assert!((a.y_m - b.y_m).abs() < 1e-10);
            prop_assert!(wrap_angle(a.psi_rad - b.psi_rad).abs() < 1e-12);
        }
    }
}
