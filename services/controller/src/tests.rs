//! Unit tests of the controller's decisions on single measurements (the closed loop is
//! tested in the supervisor crate).

use super::*;
use keepsight_config::{Config, parse};
use keepsight_geometry::Polar;
use keepsight_msgs::{ControlMode, ControllerFault, Direction, Pose2};
use std::f64::consts::PI;

const LAWS: [&str; 2] = ["ideal", "five-mode"];

fn config(law: &str, extra: &[&str]) -> Config {
    let mut ov = vec![format!("controller.law=\"{law}\"")];
    ov.extend(extra.iter().map(|s| s.to_string()));
    parse("t.toml", "", &ov).unwrap()
}

fn measure(cfg: &Config, pose: &Pose2) -> Measurement {
    Measurement::from_true_pose(pose, &cfg.camera.intrinsics(), &cfg.landmark())
}

/// Pose at (r, theta) with the landmark at bearing phi.
fn pose(r: f64, theta_deg: f64, phi_deg: f64) -> Pose2 {
    let theta = theta_deg.to_radians();
    Polar::to_pose(r, theta, PI + theta - phi_deg.to_radians())
}

#[test]
fn clockwise_mode_1_turns_right_toward_the_left_edge() {
    for law in LAWS {
        let cfg = config(law, &[]);
        let mut c = Controller::new(&cfg);
        // theta = theta* + 30 deg: e_theta > 0, clockwise; landmark centred.
        let out = c.update(&measure(&cfg, &pose(1.8, 210.0, 0.0)), 0.0);
        assert_eq!(out.mode, ControlMode::RotateToEdge, "{law}");
        assert_eq!(out.direction, Direction::Clockwise);
        assert_eq!(out.v_mps, 0.0);
        assert!(out.omega_radps < -0.3, "{law}: {}", out.omega_radps);
    }
}

#[test]
fn counter_clockwise_mode_1_turns_left_toward_the_right_edge() {
    for law in LAWS {
        let cfg = config(law, &[]);
        let mut c = Controller::new(&cfg);
        let out = c.update(&measure(&cfg, &pose(1.8, 150.0, 0.0)), 0.0);
        assert_eq!(out.mode, ControlMode::RotateToEdge);
        assert_eq!(out.direction, Direction::CounterClockwise);
        assert!(out.omega_radps > 0.3, "{law}: {}", out.omega_radps);
    }
}

#[test]
fn beyond_r_max_starts_in_mode_3_toward_the_other_edge() {
    for law in LAWS {
        let cfg = config(law, &[]);
        let mut c = Controller::new(&cfg);
        let out = c.update(&measure(&cfg, &pose(2.75, 240.0, 0.0)), 0.0);
        assert_eq!(out.mode, ControlMode::RotateToOtherEdge);
        // Clockwise mode 3 puts the landmark on the right edge (phi -> -phi~): turn left.
        assert!(out.omega_radps > 0.3, "{law}");
    }
}

#[test]
fn on_the_goal_line_starts_radial_and_drives_in() {
    for law in LAWS {
        let cfg = config(law, &[]);
        let mut c = Controller::new(&cfg);
        let m = measure(&cfg, &pose(2.0, 180.0, 0.0));
        let out = c.update(&m, 0.0);
        assert_eq!(out.mode, ControlMode::Radial);
        assert!(
            out.v_mps > 0.0 && out.v_mps <= 2.0 * 0.034 + 1e-9,
            "{law}: ramped start"
        );
        let out = c.update(&m, 1.0 / 30.0);
        assert!(out.v_mps > 0.1);
    }
}

#[test]
fn on_the_left_edge_clockwise_drives_backward_and_steers_with_theta_dot() {
    for law in LAWS {
        let cfg = config(law, &[]);
        let mut c = Controller::new(&cfg);
        let phi_edge = c.phi_edge_rad().to_degrees();
        // Ideal law: the centre on phi~; five-mode: the leftmost LED on its target.
        let phi_deg = if law == "ideal" {
            phi_edge
        } else {
            let p = c.params();
            (p.edge_bearing_rad - p.landmark_half_angle_rad(1.6)).to_degrees()
        };
        let mut m = measure(&cfg, &pose(1.6, 200.0, phi_deg));
        if law == "five-mode" {
            // Put the leftmost LED exactly on the target column.
            let k = cfg.camera.intrinsics();
            let shift = (k.cx_px - k.fx_px * c.params().edge_bearing_rad.tan()) - m.u_left_px;
            m.u_left_px += shift;
            m.u_right_px += shift;
        }
        let out = c.update(&m, 0.0);
        assert_eq!(out.mode, ControlMode::DriveOut, "{law}");
        assert!(out.v_mps < 0.0, "{law}: backward");
        // theta' = v sin(phi) / r < 0 and psi' = theta': turning right.
        assert!(out.omega_radps < 0.0, "{law}: {}", out.omega_radps);
    }
}

#[test]
fn invalid_poses_hold_then_search_the_short_way_then_resume() {
    for law in LAWS {
        let cfg = config(law, &["controller.invalid_poses_before_search=3"]);
        let mut c = Controller::new(&cfg);
        let out = c.update(&measure(&cfg, &pose(1.8, 210.0, 0.0)), 0.0);
        assert_eq!(out.mode, ControlMode::RotateToEdge);
        let lost_right = Measurement {
            bearing_hint_rad: Some(-0.6),
            ..Measurement::invalid()
        };
        let t = |k: u32| k as f64 / 30.0;
        for k in 1..3 {
            let out = c.update(&lost_right, t(k));
            assert_eq!(out.mode, ControlMode::Hold);
            assert_eq!((out.v_mps, out.omega_radps), (0.0, 0.0));
            assert_eq!(out.fault, ControllerFault::PoseInvalid);
        }
        let out = c.update(&lost_right, t(3));
        assert_eq!(out.mode, ControlMode::Search);
        assert!(out.omega_radps < 0.0, "landmark to the right: turn right");
        let out = c.update(&measure(&cfg, &pose(1.8, 210.0, 0.0)), t(4));
        assert_eq!(out.mode, ControlMode::RotateToEdge, "resumed");
        assert_eq!(out.fault, ControllerFault::None);
    }
}

#[test]
fn first_search_turns_toward_the_configured_start_bearing() {
    let cfg = config(
        "five-mode",
        &["scenario.start={x=-1.379,y=1.157,psi_deg=-110}"],
    );
    let mut c = Controller::new(&cfg);
    let mut out = ControlOutput::default();
    for k in 0..6 {
        out = c.update(&Measurement::invalid(), k as f64 / 30.0);
    }
    assert_eq!(out.mode, ControlMode::Search);
    assert!(out.omega_radps > 0.0, "phi(start) = +70 deg: turn left");
}

#[test]
fn search_gives_up_after_the_configured_turns() {
    let cfg = config("five-mode", &["controller.search_max_turns=0.25"]);
    let mut c = Controller::new(&cfg);
    let mut out = ControlOutput::default();
    for k in 0..400 {
        out = c.update(&Measurement::invalid(), k as f64 / 30.0);
    }
    assert_eq!(out.mode, ControlMode::Hold);
    assert_eq!(out.fault, ControllerFault::Unreachable);
    assert_eq!(out.omega_radps, 0.0);
}

#[test]
fn stale_pose_holds_without_counting_toward_the_search() {
    let cfg = config("ideal", &["controller.invalid_poses_before_search=1"]);
    let mut c = Controller::new(&cfg);
    let m = measure(&cfg, &pose(2.0, 160.0, 0.0));
    c.update(&m, 0.0);
    for k in 1..10 {
        let out = c.hold(k as f64 / 30.0);
        assert_eq!(out.mode, ControlMode::Hold);
        assert_eq!(out.fault, ControllerFault::PoseStale);
        assert_eq!((out.v_mps, out.omega_radps), (0.0, 0.0));
    }
    let out = c.update(&m, 0.5);
    assert_eq!(out.mode, ControlMode::RotateToEdge);
}

#[test]
fn radial_mode_rejects_a_small_theta_error_and_steers_back() {
    for law in LAWS {
        let cfg = config(law, &[]);
        let mut c = Controller::new(&cfg);
        // Enter mode 5 on the line, then measure 1 deg off it (below the 3 deg re-acquire).
        c.update(&measure(&cfg, &pose(2.0, 180.0, 0.0)), 0.0);
        let e_theta = 1f64.to_radians();
        let phi_ref = -(2.0 * e_theta.sin() / cfg.controller.radial_lookahead_m).atan();
        let m = measure(&cfg, &pose(2.0, 181.0, phi_ref.to_degrees()));
        let mut out = c.update(&m, 1.0 / 30.0);
        for k in 2..10 {
            out = c.update(&m, k as f64 / 30.0);
        }
        assert_eq!(out.mode, ControlMode::Radial, "{law}");
        // Forward with phi < 0 gives theta' = v sin(phi) / r < 0: back toward theta*.
        assert!(out.v_mps > 0.05, "{law}");
        // Far off the line the S-curve restarts instead.
        let off = measure(&cfg, &pose(2.0, 185.0, 0.0));
        assert_eq!(c.update(&off, 0.5).mode, ControlMode::RotateToEdge, "{law}");
    }
}

#[test]
fn final_rotation_dead_reckons_when_the_goal_heading_hides_the_landmark() {
    let mut cfg = config("ideal", &["scenario.start={x=-1.2,y=0.0,psi_deg=0}"]);
    // A config may not ask for such a goal (validation keeps the landmark in view at the
    // goal), but the landmark can still be lost during the final rotation (an occlusion, a
    // dead LED): the controller must then finish the turn by dead reckoning.
    cfg.scenario.goal.psi_deg = 90.0;
    let mut c = Controller::new(&cfg);
    let out = c.update(&measure(&cfg, &pose(1.2, 180.0, 0.0)), 0.0);
    assert_eq!(out.mode, ControlMode::FinalRotation);
    assert!(out.omega_radps > 0.0, "psi* = 90 deg is to the left");
    let mut t = 0.0;
    let mut out = out;
    while out.mode == ControlMode::FinalRotation && t < 20.0 {
        t += 1.0 / 30.0;
        out = c.update(&Measurement::invalid(), t);
    }
    assert_eq!(out.mode, ControlMode::Done);
    assert!(out.e_psi_rad.abs() <= cfg.controller.goal_heading_tolerance_deg.to_radians());
    // Done ignores the invisible landmark instead of searching for it.
    assert_eq!(
        c.update(&Measurement::invalid(), t + 1.0).mode,
        ControlMode::Done
    );
}

#[test]
fn ideal_phi_edge_keeps_every_led_inside_the_margin() {
    let cfg = config("ideal", &[]);
    let c = Controller::new(&cfg);
    let p = c.params();
    let margin_px = 0.0;
    for r in [1.2, 1.6, 2.4] {
        for theta_deg in [110.0, 150.0, 180.0, 210.0, 250.0] {
            for side in [-1.0, 1.0] {
                let phi = side * p.phi_edge_at_rad(r);
                let m = measure(&cfg, &pose(r, theta_deg, phi.to_degrees()));
                assert!(m.valid, "r {r} theta {theta_deg} side {side}");
                let k = &p.intrinsics;
                let edge_u = k.fx_px * p.edge_bearing_rad.tan();
                assert!(m.u_left_px >= k.cx_px - edge_u - margin_px - 1e-6);
                assert!(m.u_right_px <= k.cx_px + edge_u + margin_px + 1e-6);
            }
        }
    }
}

#[test]
fn non_finite_or_degenerate_measurements_are_treated_as_invalid() {
    let cfg = config("five-mode", &[]);
    let mut c = Controller::new(&cfg);
    let good = measure(&cfg, &pose(1.8, 210.0, 0.0));
    c.update(&good, 0.0);
    for bad in [
        Measurement { r_m: 0.0, ..good },
        Measurement {
            u_left_px: f64::NAN,
            ..good
        },
        Measurement {
            theta_rad: f64::INFINITY,
            ..good
        },
    ] {
        let out = c.update(&bad, 0.1);
        assert_eq!(out.mode, ControlMode::Hold);
        assert!(out.v_mps.is_finite() && out.omega_radps == 0.0);
    }
}

#[test]
fn a_rehearsal_leaves_the_node_and_every_later_command_unchanged() {
    use keepsight_geometry::truth::true_pose_estimate;
    use keepsight_msgs::PlantState;
    for law in LAWS {
        let cfg = config(law, &[]);
        let (k, landmark) = (cfg.camera.intrinsics(), cfg.landmark());
        let mut plain = ControllerNode::new(&cfg);
        let mut rehearsing = ControllerNode::new(&cfg);
        // Rehearsing before the first pose (nothing seen yet) is harmless too.
        let _ = rehearsing.rehearse();
        for i in 0..60u64 {
            // A drive along the annulus, with frames 20-24 out of view (a search).
            let theta = 20.0 - 0.3 * i as f64;
            let phi = if (20..25).contains(&i) { 90.0 } else { 5.0 };
            let state = PlantState {
                seq: i,
                pose: pose(1.6 - 0.005 * i as f64, theta, phi),
                ..Default::default()
            };
            let estimate = true_pose_estimate(&k, &landmark, &state, i, i * 33_333_333);
            let rehearsal = rehearsing.rehearse();
            assert!(rehearsal.command.v_mps.is_finite());
            let a = plain.step(&estimate, false);
            let b = rehearsing.step(&estimate, false);
            assert_eq!(a, b, "{law} frame {i}: a rehearsal changed the command");
        }
    }
}

#[test]
fn the_shortest_path_law_rotates_onto_its_spiral_first_then_drives() {
    let cfg = config("shortest-path", &[]);
    let mut c = Controller::new(&cfg);
    // The paper start (r 2.75 m, theta 240 deg) with the landmark centred: the plan is
    // T*A*T, the first T at the FOV edge, so the law first turns in place.
    let start = cfg.scenario.start.to_pose();
    let out = c.update(&measure(&cfg, &start), 0.0);
    assert_eq!(out.mode, ControlMode::RotateToEdge, "{out:?}");
    assert_eq!(out.v_mps, 0.0);
    assert_eq!(out.fault, ControllerFault::None);
    // D_eff: the cone the whole square stays inside, below the five-mode law's phi~.
    let d_eff = c.phi_edge_rad();
    assert!(
        d_eff > 10f64.to_radians() && d_eff < 20f64.to_radians(),
        "{d_eff}"
    );
    // Standing on the spiral's bearing, it drives.
    let polar = Polar::of(&start);
    for sign in [1.0, -1.0] {
        let mut c = Controller::new(&cfg);
        let on_edge = pose(
            polar.r_m,
            polar.theta_rad.to_degrees(),
            sign * d_eff.to_degrees(),
        );
        let mut out = c.update(&measure(&cfg, &on_edge), 0.0);
        for k in 1..5 {
            out = c.update(&measure(&cfg, &on_edge), k as f64 / 30.0);
        }
        if matches!(out.mode, ControlMode::DriveIn | ControlMode::DriveOut) {
            assert!(out.v_mps != 0.0, "{out:?}");
            return;
        }
    }
    panic!("the law never drove from the spiral's bearing");
}

#[test]
fn a_start_the_planner_refuses_holds_with_fault_unreachable() {
    // A margin of the whole half FOV leaves no cone to plan in; validation keeps a config
    // from asking for it, so set the parameter.
    let cfg = config("shortest-path", &[]);
    let mut p = Params::from_config(&cfg);
    p.shortest_path.edge_margin_deg = 30.0;
    let mut c = Controller::from_params(p);
    let out = c.update(&measure(&cfg, &cfg.scenario.start.to_pose()), 0.0);
    assert_eq!((out.v_mps, out.omega_radps), (0.0, 0.0));
    assert_eq!(out.mode, ControlMode::Hold);
    assert_eq!(out.fault, ControllerFault::Unreachable);
}
