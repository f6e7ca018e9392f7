//! The servo law on one segment and the final rotation (docs/control.md §9.3, §9.6).

use std::f64::consts::{PI, TAU};

use crate::tracking::params::{TrackerMeasurement, TrackerParams};
use crate::tracking::segment::Segment;

/// Wraps an angle to (-pi, pi].
pub(crate) fn wrap_rad(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI { w + TAU } else { w }
}

/// A command of the servo law, before the phase is decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Servo {
    /// v, m/s.
    pub v_mps: f64,
    /// omega, rad/s.
    pub omega_radps: f64,
    /// The bearing servoed to, radians.
    pub phi_des_rad: f64,
    /// Whether the bearing is still too far off to drive (rotate first).
    pub rotating: bool,
}

/// The servo law on segment `seg` of a path winding `winding` about the landmark, planned
/// with the cone `d_plan_rad`, for the measurement `m`; `v_prev_mps` is the last command's
/// v (for the acceleration limit).
///
/// phi' = v sin(phi) / r - omega (docs/control.md §1.2). phi_des = winding s_v beta.
/// On a T: omega = v sin(phi) / r_mid + k_phi (phi - phi_des), r_mid = r + r' T / 2 the
/// radius at the middle of the hold T (so the T's turn rate is right on average over the
/// hold, not only at its start). On an S: omega = v (sin phi - sin phi_des) / r +
/// k_phi (phi - phi_des) (phi_des' = v sin(phi_des) / r along the line is fed forward; on
/// the line omega = 0); an S that would reach its join with the T (d / r = sin D_plan)
/// within the hold holds the T's bearing D already. Both give
/// (phi - phi_des)' = -k_phi (phi - phi_des).
/// |v| = max(v_min, v_max min(1, s / slow_radius)) (1 - |phi - phi_des| / rotate_first),
/// zero above rotate_first, s the path length to the next stop, growing by at most
/// accel_max T per period; omega saturates at omega_max with v scaled alike.
pub(crate) fn servo(
    p: &TrackerParams,
    mut seg: Segment,
    winding: f64,
    d_plan_rad: f64,
    m: &TrackerMeasurement,
    v_prev_mps: f64,
) -> Servo {
    let slow = (seg.to_stop_m / p.slow_radius_m).min(1.0);
    let mut speed_mps = (p.v_max_mps * slow).max(p.v_min_mps);
    if v_prev_mps * seg.s_v >= 0.0 {
        speed_mps = speed_mps.min(v_prev_mps.abs() + p.accel_max_mps2 * p.period_s);
    } else {
        speed_mps = speed_mps.min(p.accel_max_mps2 * p.period_s);
    }
    // r' = -v cos(phi) over the hold.
    let dr_hold_m = seg.s_v * speed_mps * m.phi_rad.cos() * p.period_s;
    if seg.straight && seg.s_v > 0.0 {
        let r_end_m = (m.r_m - dr_hold_m).max(f64::MIN_POSITIVE);
        if seg.d_m >= r_end_m * d_plan_rad.sin() {
            seg.beta_rad = p.d_rad;
            seg.straight = false;
        }
    }
    let phi_des_rad = winding * seg.s_v * seg.beta_rad;
    let e_rad = wrap_rad(m.phi_rad - phi_des_rad);
    let align = (1.0 - e_rad.abs() / p.rotate_first_rad).max(0.0);
    let v_mps = seg.s_v * speed_mps * align;
    let omega_radps = if seg.straight {
        v_mps * (m.phi_rad.sin() - phi_des_rad.sin()) / m.r_m
    } else {
        let r_mid_m = (m.r_m - 0.5 * align * dr_hold_m).max(0.5 * m.r_m);
        v_mps * m.phi_rad.sin() / r_mid_m
    } + p.k_phi_per_s * e_rad;
    // Saturate omega, scaling v with it (the curvature stays).
    let scale = (p.omega_max_radps / omega_radps.abs()).min(1.0);
    Servo {
        v_mps: v_mps * scale,
        omega_radps: omega_radps * scale,
        phi_des_rad,
        rotating: align == 0.0,
    }
}

/// The final rotation in place: psi = pi + theta - phi, so psi - psi_g = phi_t - phi with
/// phi_t = wrap(pi + theta - psi_g), and at rest phi' = -omega:
/// omega = k_psi (phi - phi_t), at most omega_max in magnitude and, outside the heading
/// tolerance, at least omega_min (inside it the robot comes to rest as the error does).
/// Returns (omega, phi_t, the error phi - phi_t).
pub(crate) fn final_rotation(
    p: &TrackerParams,
    m: &TrackerMeasurement,
    psi_goal_rad: f64,
) -> (f64, f64, f64) {
    let phi_target_rad = wrap_rad(PI + m.theta_rad - psi_goal_rad);
    let e_rad = wrap_rad(m.phi_rad - phi_target_rad);
    let floor = if e_rad.abs() > p.heading_tolerance_rad {
        p.omega_min_radps
    } else {
        0.0
    };
    let omega_radps = e_rad.signum()
        * (p.k_psi_per_s * e_rad.abs())
            .max(floor)
            .min(p.omega_max_radps);
    (omega_radps, phi_target_rad, e_rad)
}
