//! One recorded row per frame of a run, and `trajectory.csv` (docs/design.md §6.1's columns first,
//! then extras).

use keepsight_msgs::{ControlMode, Direction};
use std::io::Write;

/// The fixed trajectory columns of docs/design.md §6.1, then this loop's extras.
pub const TRAJECTORY_HEADER: [&str; 22] = [
    "t_s",
    "x",
    "y",
    "psi",
    "r",
    "theta",
    "phi",
    "mode",
    "v",
    "omega",
    "direction",
    "v_cmd",
    "omega_cmd",
    "e_r",
    "e_theta",
    "e_psi",
    "measurement_valid",
    "leds_in_view",
    "leds_in_view_all_steps",
    "u_left",
    "u_right",
    "path_length_m",
];

/// The state at one frame (capture instant) and the command computed from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow {
    /// Scenario time, seconds.
    pub t_s: f64,
    /// True x, metres.
    pub x: f64,
    /// True y, metres.
    pub y: f64,
    /// True heading, radians.
    pub psi: f64,
    /// True r, metres.
    pub r: f64,
    /// True theta, radians.
    pub theta: f64,
    /// True phi, radians.
    pub phi: f64,
    /// Controller mode after this frame.
    pub mode: ControlMode,
    /// Actual plant forward velocity, m/s.
    pub v: f64,
    /// Actual plant angular velocity, rad/s.
    pub omega: f64,
    /// Direction of travel.
    pub direction: Direction,
    /// Commanded v, m/s.
    pub v_cmd: f64,
    /// Commanded omega, rad/s.
    pub omega_cmd: f64,
    /// Controller's e_r, metres.
    pub e_r: f64,
    /// Controller's e_theta, radians.
    pub e_theta: f64,
    /// Controller's e_psi, radians.
    pub e_psi: f64,
    /// Whether the measurement was valid.
    pub measurement_valid: bool,
    /// Whether every LED's true projection is inside the image at this frame.
    pub leds_in_view: bool,
    /// Whether every LED stayed inside the image on every plant step since the last frame.
    pub leds_in_view_all_steps: bool,
    /// Measured u of the leftmost LED (NaN when invalid), pixels.
    pub u_left: f64,
    /// Measured u of the rightmost LED (NaN when invalid), pixels.
    pub u_right: f64,
    /// Distance travelled so far, metres.
    pub path_length_m: f64,
}

/// Writes rows as `trajectory.csv`.
pub fn write_trajectory_csv<W: Write>(out: W, rows: &[TrajectoryRow]) -> csv::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    w.write_record(TRAJECTORY_HEADER)?;
    for r in rows {
        let f = |x: f64| x.to_string();
        w.write_record([
            f(r.t_s),
            f(r.x),
            f(r.y),
            f(r.psi),
            f(r.r),
            f(r.theta),
            f(r.phi),
            r.mode.name().to_owned(),
            f(r.v),
            f(r.omega),
            r.direction.name().to_owned(),
            f(r.v_cmd),
            f(r.omega_cmd),
            f(r.e_r),
            f(r.e_theta),
            f(r.e_psi),
            r.measurement_valid.to_string(),
            r.leds_in_view.to_string(),
            r.leds_in_view_all_steps.to_string(),
            f(r.u_left),
            f(r.u_right),
            f(r.path_length_m),
        ])?;
    }
    w.flush()?;
    Ok(())
}

/// Ends a run's record where the run logically ended, not where its recorder stopped: at
/// the first row whose applied command is `done`, and before any row past `time_limit_s`
/// (so a lockstep trajectory does not depend on wall-clock timing, and the in-process and
/// five-process runs end on the same row).
pub fn end_at_logical_stop(rows: &mut Vec<TrajectoryRow>, time_limit_s: f64) {
    if let Some(done) = rows.iter().position(|r| r.mode == ControlMode::Done) {
        rows.truncate(done + 1);
    }
    if let Some(over) = rows.iter().position(|r| r.t_s > time_limit_s) {
        rows.truncate(over);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_starts_with_the_design_columns_and_names_modes() {
        let row = TrajectoryRow {
            t_s: 0.5,
            x: -1.0,
            y: 0.25,
            psi: 0.1,
            r: 1.03,
            theta: 2.9,
            phi: -0.05,
            mode: ControlMode::DriveOut,
            v: -0.2,
            omega: 0.01,
            direction: Direction::Clockwise,
            v_cmd: -0.2,
            omega_cmd: 0.02,
            e_r: -0.17,
            e_theta: -0.24,
            e_psi: 0.1,
            measurement_valid: true,
            leds_in_view: true,
            leds_in_view_all_steps: true,
            u_left: 100.0,
            u_right: 140.0,
            path_length_m: 1.5,
        };
        let mut out = Vec::new();
        write_trajectory_csv(&mut out, &[row]).unwrap();
        let text = String::from_utf8(out).unwrap();
        let mut lines = text.lines();
        assert!(
            lines
                .next()
                .unwrap()
                .starts_with("t_s,x,y,psi,r,theta,phi,mode,v,omega,")
        );
        let cols: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(cols.len(), TRAJECTORY_HEADER.len());
        assert_eq!((cols[0], cols[7], cols[8]), ("0.5", "drive-out", "-0.2"));
        assert_eq!(cols[10], "clockwise");
    }
}
