use std::f64::consts::{FRAC_PI_3, PI};

use super::*;

const D_DEG: f64 = 25.0;

fn params() -> TrackerParams {
    TrackerParams::new(D_DEG.to_radians(), 0.1)
}

fn goal() -> TrackerGoal {
    TrackerGoal {
        r_m: 1.2,
        theta_rad: 0.0,
        psi_rad: PI,
    }
}

fn at(r_m: f64, theta_rad: f64, phi_rad: f64) -> TrackerMeasurement {
    TrackerMeasurement {
        r_m,
        theta_rad,
        phi_rad,
    }
}

#[test]
fn at_rest_omega_moves_phi_towards_phi_des() {
    // Start 60 deg round with the landmark dead ahead: the T*T goes in clockwise (theta
    // falls to 0) driving forward, so theta' = v sin(phi) / r < 0 wants phi_des = -D.
    let mut t = ShortestPathTracker::new(params()).expect("valid");
    let m = at(2.0, FRAC_PI_3, 0.0);
    let c = t.step(&m, &goal()).expect("a command");
    assert_eq!(t.word(), "T*T");
    assert_eq!(c.phase, TrackerPhase::Rotating);
    assert_eq!(c.v_mps, 0.0);
    assert!((t.phi_des_rad() + D_DEG.to_radians()).abs() < 1e-12);
    // phi' = -omega at rest: the error phi - phi_des must shrink.
    let e = m.phi_rad - t.phi_des_rad();
    assert!(e * -c.omega_radps < 0.0, "{c:?}");
}

#[test]
fn on_the_spiral_it_accelerates_and_turns_at_the_holds_mid_radius_rate() {
    let p = params();
    let mut t = ShortestPathTracker::new(p).expect("valid");
    let d = p.d_rad;
    let m = at(2.0, FRAC_PI_3, -d);
    let mut last_v = 0.0;
    for _ in 0..30 {
        let c = t.step(&m, &goal()).expect("a command");
        assert_eq!(c.phase, TrackerPhase::Driving);
        // |v| grows by at most accel_max T per period, up to v_max.
        assert!(
            c.v_mps - last_v <= p.accel_max_mps2 * p.period_s + 1e-12,
            "{c:?}"
        );
        last_v = c.v_mps;
        // On the T (phi = phi_des): omega = v sin(phi) / r_mid, r_mid = r - v cos(phi) T / 2.
        let r_mid = 2.0 - 0.5 * c.v_mps * d.cos() * p.period_s;
        assert!(
            (c.omega_radps - c.v_mps * (-d).sin() / r_mid).abs() < 1e-12,
            "{c:?}"
        );
    }
    assert!((last_v - p.v_max_mps).abs() < 1e-12);
}

/// The unicycle (x, y, psi) under (v, omega) for one period T, in 10 Euler substeps.
fn advance(pose: &mut (f64, f64, f64), v_mps: f64, omega_radps: f64, period_s: f64) {
    let dt = period_s / 10.0;
    for _ in 0..10 {
        pose.0 += v_mps * pose.2.cos() * dt;
        pose.1 += v_mps * pose.2.sin() * dt;
        pose.2 += omega_radps * dt;
    }
}

/// The measurement of `pose`, its polar angle biased by `bias_rad`.
fn measure(pose: (f64, f64, f64), bias_rad: f64) -> TrackerMeasurement {
    let theta_rad = pose.1.atan2(pose.0);
    let phi_rad = crate::tracking::law::wrap_rad(PI + theta_rad - pose.2);
    at(pose.0.hypot(pose.1), theta_rad + bias_rad, phi_rad)
}

#[test]
fn a_reversal_is_held_against_the_plan_until_r_has_moved_by_the_hysteresis() {
    let p = params();
    let mut t = ShortestPathTracker::new(p).expect("valid");
    // From (2, pi/3) facing along the T*T's first spiral (winding -1, phi = -D).
    let theta0 = FRAC_PI_3;
    let mut pose = (
        2.0 * theta0.cos(),
        2.0 * theta0.sin(),
        PI + theta0 + p.d_rad,
    );
    let mut steps = 0;
    while t.reversals() == 0 {
        let c = t.step(&measure(pose, 0.0), &goal()).expect("cmd");
        advance(&mut pose, c.v_mps, c.omega_radps, p.period_s);
        steps += 1;
        assert!(steps < 3000, "no cusp");
    }
    assert!(t.phi_des_rad() > 0.0, "out after the cusp: phi_des = +D");
    let r_rev = pose.0.hypot(pose.1);
    // From now on theta is measured 0.03 rad short (against the winding -1): the plan
    // says "in again" at once, but the new direction is held until r has moved by 2 %
    // (at least 5 mm); then the plan is followed.
    let bias = 0.03;
    let m = measure(pose, bias);
    let input = PlanInput {
        start: Point::from_polar(m.r_m, m.theta_rad),
        goal: Point::new(1.2, 0.0),
        d_rad: p.d_rad,
        r_min_m: p.r_min_m,
        zigzag_q: p.zigzag_q,
    };
    let full = plan(&input).expect("a plan");
    let in_again = current_segment(&full, m.r_m, p.stop_tolerance_m).expect("a segment");
    assert_eq!(in_again.s_v, 1.0, "{full:?}");
    let band = (p.direction_hysteresis * r_rev).max(p.hysteresis_min_m);
    while t.reversals() == 1 {
        let m = measure(pose, bias);
        let c = t.step(&m, &goal()).expect("cmd");
        if t.reversals() == 1 {
            assert!(c.v_mps <= 0.0, "{c:?}");
            assert!(t.phi_des_rad() > 0.0);
            assert!((m.r_m - r_rev).abs() < band + 0.01, "held too long: {m:?}");
        } else {
            assert!((m.r_m - r_rev).abs() >= band, "released early: {m:?}");
        }
        advance(&mut pose, c.v_mps, c.omega_radps, p.period_s);
        steps += 1;
        assert!(steps < 6000, "never released");
    }
    assert!(t.phi_des_rad() < 0.0, "in again: phi_des = -D");
}

#[test]
fn at_the_goal_it_turns_to_the_goal_heading_then_stops() {
    let p = params();
    let mut t = ShortestPathTracker::new(p).expect("valid");
    // At the goal position with the landmark 10 deg to the left: psi = pi - 10 deg, goal
    // psi = pi: phi must go to 0; at rest phi' = -omega, so omega > 0.
    let m = at(1.2, 0.0, 10f64.to_radians());
    let c = t.step(&m, &goal()).expect("cmd");
    assert_eq!((c.v_mps, c.phase), (0.0, TrackerPhase::FinalHeading));
    assert!(c.omega_radps > 0.0);
    // Within the tolerance for settle_periods periods in a row: Done.
    let aligned = at(1.2, 0.0, 0.05f64.to_radians());
    for _ in 1..p.settle_periods {
        assert_eq!(
            t.step(&aligned, &goal()).expect("cmd").phase,
            TrackerPhase::FinalHeading
        );
    }
    assert_eq!(
        t.step(&aligned, &goal()).expect("cmd").phase,
        TrackerPhase::Done
    );
    // Done stays Done.
    let c = t.step(&m, &goal()).expect("cmd");
    assert_eq!(
        (c.v_mps, c.omega_radps, c.phase),
        (0.0, 0.0, TrackerPhase::Done)
    );
}

#[test]
fn bad_parameters_and_inputs_are_errors() {
    let zero_rmin = TrackerParams::new(0.4, 0.0);
    assert!(matches!(
        ShortestPathTracker::new(zero_rmin),
        Err(TrackerError::Parameter {
            name: "r_min_m",
            ..
        })
    ));
    assert!(ShortestPathTracker::new(TrackerParams::new(1.6, 0.1)).is_err());
    let slow = TrackerParams {
        v_min_mps: 1.0,
        ..params()
    };
    assert!(ShortestPathTracker::new(slow).is_err());
    let slack = TrackerParams {
        plan_slack_rad: 1.0,
        ..params()
    };
    assert!(ShortestPathTracker::new(slack).is_err());
    let mut t = ShortestPathTracker::new(params()).expect("valid");
    assert_eq!(
        t.step(&at(f64::NAN, 0.0, 0.0), &goal()),
        Err(TrackerError::Input("measurement"))
    );
    let inside = TrackerGoal {
        r_m: 0.05,
        ..goal()
    };
    assert!(matches!(
        t.step(&at(2.0, 1.0, 0.0), &inside),
        Err(TrackerError::Plan(_))
    ));
}
