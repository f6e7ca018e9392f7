//! The shipped scenarios, closed loop with ground-truth measurements.

mod common;

use common::{load, run};
use keepsight_msgs::{ControlMode, Direction};

const LAWS: [&str; 2] = ["ideal", "five-mode"];

/// Mode order of Fig. 5 from mode 3: 3, 4, 1, 2, 3, 4, ... then 5, (final rotation), done.
fn assert_s_curve_order(seq: &[ControlMode], first: ControlMode) {
    use ControlMode::*;
    let cycle = [RotateToEdge, DriveOut, RotateToOtherEdge, DriveIn];
    let radial = seq
        .iter()
        .position(|m| *m == Radial)
        .expect("reaches mode 5");
    let s_curve = &seq[..radial];
    assert_eq!(s_curve[0], first, "{seq:?}");
    let offset = cycle.iter().position(|m| *m == first).unwrap();
    for (i, m) in s_curve.iter().enumerate() {
        assert_eq!(*m, cycle[(offset + i) % 4], "mode {i} of {seq:?}");
    }
    assert!(
        matches!(*s_curve.last().unwrap(), DriveOut | DriveIn),
        "mode 5 is entered from a drive mode: {seq:?}"
    );
    let tail = &seq[radial..];
    assert!(
        tail == [Radial, Done] || tail == [Radial, FinalRotation, Done],
        "{seq:?}"
    );
}

#[test]
fn paper_scenario_runs_the_expected_modes_and_converges() {
    for law in LAWS {
        let cfg = load("paper.toml", law, &[]);
        let (sim, m) = run(&cfg);
        assert!(m.converged, "{law}: {m:?}");
        assert_eq!(m.fov_violation_frames, 0, "{law}");
        assert_eq!(sim.fov_violation_steps, 0, "{law}");
        // r(0) = 2.75 > r_max = 2.4: the paper starts at step 3.
        assert_s_curve_order(&m.mode_sequence, ControlMode::RotateToOtherEdge);
        // e_theta(0) = +60 deg: clockwise, and e_theta decreases monotonically (eq. (18)/(19)).
        assert!(sim.rows.iter().all(|r| r.direction == Direction::Clockwise));
        let mut last = f64::INFINITY;
        for r in &sim.rows {
            assert!(
                r.e_theta <= last + 1e-4,
                "{law}: e_theta rose at t = {}",
                r.t_s
            );
            last = r.e_theta;
        }
        // At least two full S-curve cycles (the paper's Fig. 6 shows several).
        assert!(m.mode_switches >= 8, "{law}: {:?}", m.mode_sequence);
    }
}

#[test]
fn counter_clockwise_scenario_converges_moving_counter_clockwise() {
    for law in LAWS {
        let cfg = load("ccw.toml", law, &[]);
        let (sim, m) = run(&cfg);
        assert!(m.converged, "{law}: {m:?}");
        assert_eq!(m.fov_violation_frames + sim.fov_violation_steps, 0);
        assert_s_curve_order(&m.mode_sequence, ControlMode::RotateToOtherEdge);
        assert!(
            sim.rows
                .iter()
                .all(|r| r.direction == Direction::CounterClockwise)
        );
        // Counter-clockwise: e_theta = wrap(theta - 180 deg) rises from -60 deg toward 0.
        let e = |t: f64| keepsight_geometry::wrap_angle(t - std::f64::consts::PI);
        assert!((e(sim.rows[0].theta).to_degrees() + 60.0).abs() < 0.1);
        assert!(
            sim.rows
                .windows(2)
                .all(|w| e(w[1].theta) >= e(w[0].theta) - 1e-4)
        );
    }
}

#[test]
fn start_inside_r_min_drives_out_and_reaches_the_goal_heading() {
    for law in LAWS {
        let cfg = load("outside-annulus.toml", law, &[]);
        let (sim, m) = run(&cfg);
        assert!(m.converged, "{law}: {m:?}");
        assert_eq!(m.fov_violation_frames + sim.fov_violation_steps, 0);
        assert_s_curve_order(&m.mode_sequence, ControlMode::RotateToEdge);
        assert!(m.mode_sequence.contains(&ControlMode::FinalRotation));
        let last = sim.rows.last().unwrap();
        assert!((last.psi.to_degrees() - 20.0).abs() < 0.5, "{law}");
        // It leaves the inner disc and never returns inside r_min once there.
        let entered = sim.rows.iter().position(|r| r.r >= 1.2).unwrap();
        assert!(sim.rows[entered..].iter().all(|r| r.r >= 1.2 - 0.01));
    }
}

#[test]
fn landmark_out_of_view_at_start_is_found_by_turning_the_short_way() {
    for law in LAWS {
        let cfg = load("landmark-out-of-view.toml", law, &[]);
        let (sim, m) = run(&cfg);
        assert!(m.converged, "{law}: {m:?}");
        use ControlMode::*;
        assert_eq!(&m.mode_sequence[..3], &[Hold, Search, RotateToEdge]);
        let search: Vec<_> = sim.rows.iter().filter(|r| r.mode == Search).collect();
        assert!(
            search.iter().all(|r| r.omega_cmd > 0.0),
            "phi(0) = +70 deg: left"
        );
        // The short way: about 70 - 30 + landmark half size = ~45 deg, far less than 290 deg.
        let turned = search.last().unwrap().psi - sim.rows[0].psi;
        assert!(
            turned.to_degrees() < 60.0,
            "{law}: turned {}",
            turned.to_degrees()
        );
        assert_eq!(m.fov_violation_frames + sim.fov_violation_steps, 0);
    }
}
