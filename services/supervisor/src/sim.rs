//! The in-process closed loop (no IPC): plant + controller + a [`Sensor`], for tests,
//! `keepsight sweep` and reports. The controller runs once per camera period
//! (`camera.fps`), the plant at `plant.step_ms` in between with a zero-order hold of the
//! command; the measurement of frame k is of the plant state at t = k T.

use crate::sensor::Sensor;
use crate::trajectory::TrajectoryRow;
use keepsight_config::Config;
use keepsight_controller::Controller;
use keepsight_geometry::{LedProjection, Polar};
use keepsight_msgs::ControlMode;
use keepsight_plant_sim::Plant;
use std::time::Instant;

/// The result of one simulated run.
#[derive(Debug, Clone)]
pub struct SimRun {
    /// One row per frame.
    pub rows: Vec<TrajectoryRow>,
    /// Whether the controller reported the goal reached before `scenario.time_limit_s`.
    pub goal_reached: bool,
    /// Plant steps, after the first frame with every LED in view, on which some LED's true
    /// projection was outside the image (a finer check than per-frame).
    pub fov_violation_steps: u64,
    /// Wall-clock time of the run, seconds.
    pub wall_time_s: f64,
}

/// Runs `config`'s scenario from `scenario.start` until the goal is reached or
/// `scenario.time_limit_s` passes.
pub fn simulate(config: &Config, sensor: &mut dyn Sensor) -> SimRun {
    let wall = Instant::now();
    let start = config.scenario.start.to_pose();
    let mut plant = Plant::new(&config.plant, start, config.scenario.seed);
    let mut controller = Controller::new(config);
    let intrinsics = config.camera.intrinsics();
    let landmark = config.landmark();
    let period_ns = config.camera.period_ns();
    let max_frames = (config.scenario.time_limit_s * config.camera.fps).ceil() as u64;
    let mut rows = Vec::with_capacity(max_frames.min(100_000) as usize + 1);
    let mut acquired = false;
    let mut fov_violation_steps = 0u64;
    let mut all_steps_in_view = true;
    let mut goal_reached = false;
    for frame in 0..=max_frames {
        let t_ns = frame * period_ns;
        let t_s = t_ns as f64 * 1e-9;
        plant.advance_to(t_ns);
        let state = plant.state();
        let m = sensor.measure(&state, t_s);
        let out = controller.update(&m, t_s);
        let in_view = LedProjection::of(&intrinsics, &landmark, &state.pose).all_in_image;
        acquired |= in_view;
        let polar = Polar::of(&state.pose);
        rows.push(TrajectoryRow {
            t_s,
            x: state.pose.x_m,
            y: state.pose.y_m,
            psi: state.pose.psi_rad,
            r: polar.r_m,
            theta: polar.theta_rad,
            phi: polar.phi_rad,
            mode: out.mode,
            v: state.v_mps,
            omega: state.omega_radps,
            direction: out.direction,
            v_cmd: out.v_mps,
            omega_cmd: out.omega_radps,
            e_r: out.e_r_m,
            e_theta: out.e_theta_rad,
            e_psi: out.e_psi_rad,
            measurement_valid: m.valid,
            leds_in_view: in_view,
            leds_in_view_all_steps: all_steps_in_view && in_view,
            u_left: if m.valid { m.u_left_px } else { f64::NAN },
            u_right: if m.valid { m.u_right_px } else { f64::NAN },
            path_length_m: state.path_length_m,
        });
        if out.mode == ControlMode::Done {
            goal_reached = true;
            break;
        }
        plant.apply_command(out.v_mps, out.omega_radps, t_ns);
        sensor.on_command(out.v_mps, out.omega_radps, t_ns);
        all_steps_in_view = true;
        while plant.time_ns() < t_ns + period_ns {
            plant.step();
            if acquired && !LedProjection::of(&intrinsics, &landmark, &plant.pose()).all_in_image {
                fov_violation_steps += 1;
                all_steps_in_view = false;
            }
        }
    }
    SimRun {
        rows,
        goal_reached,
        fov_violation_steps,
        wall_time_s: wall.elapsed().as_secs_f64(),
    }
}
