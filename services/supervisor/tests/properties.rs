//! Property tests of the closed loop (ground-truth measurements) over random starts inside
//! and outside the visible half annulus, both laws, both directions.

mod common;

use common::{is_s_curve, run, with_start};
use keepsight_geometry::{Polar, wrap_angle};
use keepsight_msgs::Direction;
use proptest::prelude::*;
use std::f64::consts::PI;

const R_STAR: f64 = 1.2;
const R_MAX: f64 = 2.4;
/// Slack on the annulus during the S-curve phase, metres.
const ANNULUS_TOLERANCE_M: f64 = 0.01;

struct Tolerances {
    e_r_m: f64,
    e_theta_deg: f64,
    e_psi_deg: f64,
}

const IDEAL: Tolerances = Tolerances {
    e_r_m: 0.005,
    e_theta_deg: 0.2,
    e_psi_deg: 0.5,
};
const FIVE_MODE: Tolerances = Tolerances {
    e_r_m: 0.01,
    e_theta_deg: 0.5,
    e_psi_deg: 1.0,
};

fn check_run(law: &str, r: f64, e_theta_deg: f64, phi_deg: f64) -> Result<(), TestCaseError> {
    let theta = PI + e_theta_deg.to_radians();
    let pose = Polar::to_pose(r, theta, PI + theta - phi_deg.to_radians());
    let cfg = with_start(law, pose.x_m, pose.y_m, pose.psi_rad.to_degrees());
    let (sim, m) = run(&cfg);
    let tol = if law == "ideal" { IDEAL } else { FIVE_MODE };
    let last = sim.rows.last().unwrap();
    let ctx = format!("{law} r={r:.3} e_theta={e_theta_deg:.2} phi={phi_deg:.2}: {m:?}");
    prop_assert!(m.goal_reached, "{}", ctx);
    prop_assert!((last.r - R_STAR).abs() < tol.e_r_m, "e_r {}", ctx);
    prop_assert!(
        wrap_angle(last.theta - PI).abs().to_degrees() < tol.e_theta_deg,
        "e_theta {}",
        ctx
    );
    prop_assert!(
        wrap_angle(last.psi).abs().to_degrees() < tol.e_psi_deg,
        "e_psi {}",
        ctx
    );
    // The landmark starts in view here, so "after first acquisition" is the whole run.
    prop_assert!(sim.rows[0].leds_in_view, "{}", ctx);
    prop_assert_eq!(m.fov_violation_frames, 0, "{}", &ctx);
    prop_assert_eq!(sim.fov_violation_steps, 0, "{}", &ctx);
    let expected = if e_theta_deg > 0.0 {
        Direction::Clockwise
    } else {
        Direction::CounterClockwise
    };
    prop_assert!(
        sim.rows.iter().all(|row| row.direction == expected),
        "{}",
        ctx
    );
    // Once inside the annulus, the S-curve keeps r within [r_min, r_max] (+- tolerance).
    if let Some(inside) = sim
        .rows
        .iter()
        .position(|row| (R_STAR..=R_MAX).contains(&row.r))
    {
        for row in sim.rows[inside..].iter().filter(|row| is_s_curve(row.mode)) {
            prop_assert!(
                row.r >= R_STAR - ANNULUS_TOLERANCE_M && row.r <= R_MAX + ANNULUS_TOLERANCE_M,
                "r = {} at t = {} in {}: {}",
                row.r,
                row.t_s,
                row.mode,
                ctx
            );
        }
    }
    Ok(())
}

fn law() -> impl Strategy<Value = &'static str> {
    prop_oneof![Just("ideal"), Just("five-mode")]
}

/// e_theta(0) in +-[1, 75] degrees: both directions, inside the LEDs' emission cone.
fn e_theta_deg() -> impl Strategy<Value = f64> {
    (1.0f64..75.0, any::<bool>()).prop_map(|(a, cw)| if cw { a } else { -a })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn converges_from_the_visible_half_annulus(
        law in law(), r in R_STAR..R_MAX, e_theta in e_theta_deg(), phi in -10.0f64..10.0
    ) {
        check_run(law, r, e_theta, phi)?;
    }

    #[test]
    fn converges_from_outside_the_annulus(
        law in law(),
        r in prop_oneof![0.9f64..R_STAR, (R_MAX + 0.01)..3.2],
        e_theta in e_theta_deg(),
        phi in -10.0f64..10.0
    ) {
        check_run(law, r, e_theta, phi)?;
    }
}
