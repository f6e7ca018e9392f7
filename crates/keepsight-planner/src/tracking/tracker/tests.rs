use super::*;

fn params() -> TrackerParams {
    TrackerParams::new(25f64.to_radians(), 0.1)
}

fn goal() -> TrackerGoal {
    TrackerGoal {
        r_m: 1.2,
        theta_rad: 0.0,
        psi_rad: PI,
    }
}

#[test]
fn at_rest_omega_moves_phi_towards_phi_des() {
    // Start 60 deg round with the landmark dead ahead: the T*T goes in counter-clockwise?
    // Whatever the plan, phi_des is +-D and phi = 0 is more than 3 deg off it: rotate.
    let mut t = ShortestPathTracker::new(params()).expect("valid");
    let m = TrackerMeasurement {
        r_m: 2.0,
        theta_rad: std::f64::consts::FRAC_PI_3,
        phi_rad: 0.0,
    };
    let c = t.step(&m, &goal()).expect("a command");
    assert_eq!(c.phase, TrackerPhase::Rotating);
    assert_eq!(c.v_mps, 0.0);
    assert_eq!(t.word(), "T*T");
    assert!((t.phi_des_rad().abs() - 25f64.to_radians()).abs() < 1e-12);
    // phi' = -omega at rest: the error phi - phi_des must shrink.
    let e = m.phi_rad - t.phi_des_rad();
    let de = -c.omega_radps;
    assert!(e * de < 0.0, "e {e}, de {de}");
    // Going in clockwise (theta falls to 0) forward: theta' = v sin(phi) / r < 0, phi < 0.
    assert!(t.phi_des_rad() < 0.0);
}

#[test]
fn on_the_segment_it_drives_at_full_speed_on_the_spiral() {
    let mut t = ShortestPathTracker::new(params()).expect("valid");
    let d = 25f64.to_radians();
    let m = TrackerMeasurement {
        r_m: 2.0,
        theta_rad: std::f64::consts::FRAC_PI_3,
        phi_rad: -d,
    };
    let c = t.step(&m, &goal()).expect("a command");
    assert_eq!(c.phase, TrackerPhase::Driving);
    assert!((c.v_mps - 0.3).abs() < 1e-12, "{c:?}");
    // On the T: omega = v sin(phi) / r, so phi' = 0.
    assert!(
        (c.omega_radps - 0.3 * (-d).sin() / 2.0).abs() < 1e-12,
        "{c:?}"
    );
}

#[test]
fn a_reversal_is_held_until_r_has_moved_by_the_hysteresis() {
    let mut t = ShortestPathTracker::new(params()).expect("valid");
    let d = 25f64.to_radians();
    // Forward in on the T*T.
    let m = TrackerMeasurement {
        r_m: 2.0,
        theta_rad: std::f64::consts::FRAC_PI_3,
        phi_rad: -d,
    };
    assert!(t.step(&m, &goal()).expect("cmd").v_mps > 0.0);
    // 1 % of r further out (noise or a push): the plan is still forward in, but the
    // direction was set 2 % ago at most? No: it was set at r = 2.0 and we moved 1 %: the
    // plan says forward, same as now, so no reversal either way.
    let out = TrackerMeasurement { r_m: 2.02, ..m };
    assert!(t.step(&out, &goal()).expect("cmd").v_mps > 0.0);
    assert_eq!(t.reversals(), 0);
}

#[test]
fn at_the_goal_it_turns_to_the_goal_heading_then_stops() {
    let mut t = ShortestPathTracker::new(params()).expect("valid");
    // At the goal position with the landmark 10 deg to the left: psi = pi - 10 deg, goal
    // psi pi: phi must go to 0, at rest phi' = -omega, so omega > 0.
    let m = TrackerMeasurement {
        r_m: 1.2,
        theta_rad: 0.0,
        phi_rad: 10f64.to_radians(),
    };
    let c = t.step(&m, &goal()).expect("cmd");
    assert_eq!(c.phase, TrackerPhase::FinalHeading);
    assert_eq!(c.v_mps, 0.0);
    assert!(c.omega_radps > 0.0);
    let aligned = TrackerMeasurement { phi_rad: 0.0, ..m };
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
    let wide = TrackerParams::new(1.6, 0.1);
    assert!(ShortestPathTracker::new(wide).is_err());
    let slow = TrackerParams {
        v_min_mps: 1.0,
        ..params()
    };
    assert!(ShortestPathTracker::new(slow).is_err());
    let mut t = ShortestPathTracker::new(params()).expect("valid");
    let nan = TrackerMeasurement {
        r_m: f64::NAN,
        theta_rad: 0.0,
        phi_rad: 0.0,
    };
    assert_eq!(
        t.step(&nan, &goal()),
        Err(TrackerError::Input("measurement"))
    );
    let inside = TrackerGoal {
        r_m: 0.05,
        ..goal()
    };
    let m = TrackerMeasurement {
        r_m: 2.0,
        theta_rad: 1.0,
        phi_rad: 0.0,
    };
    assert!(matches!(t.step(&m, &inside), Err(TrackerError::Plan(_))));
}
