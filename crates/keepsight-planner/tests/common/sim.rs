//! A pure kinematic simulation of the unicycle under the tracker: exact integration (arcs)
//! at 1 kHz, the tracker at 30 Hz with a zero-order hold, the measurement from the true
//! pose, optionally with seeded Gaussian noise.

use std::f64::consts::{PI, TAU};

use keepsight_planner::{
    ShortestPathTracker, TrackerGoal, TrackerMeasurement, TrackerParams, TrackerPhase,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Controller rate, Hz (the camera's).
pub const CONTROL_HZ: f64 = 30.0;
/// Integration substeps per control period (1 kHz as near as 30 Hz allows: 33).
pub const SUBSTEPS: u32 = 33;
/// Scenario time limit, seconds.
pub const TIME_LIMIT_S: f64 = 400.0;

/// A planar pose: landmark at the origin, heading CCW from x.
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    /// x, metres.
    pub x_m: f64,
    /// y, metres.
    pub y_m: f64,
    /// Heading, radians.
    pub psi_rad: f64,
}

impl Pose {
    /// Bearing of the landmark phi = wrap(pi + theta - psi), positive left.
    pub fn phi_rad(&self) -> f64 {
        wrap_rad(PI + self.y_m.atan2(self.x_m) - self.psi_rad)
    }

    /// Distance from the landmark.
    pub fn r_m(&self) -> f64 {
        self.x_m.hypot(self.y_m)
    }
}

/// Wraps to (-pi, pi].
pub fn wrap_rad(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI { w + TAU } else { w }
}

/// Measurement noise: standard deviations of r, of the position across the radial line
/// (so theta gets that over r) and of phi.
#[derive(Debug, Clone, Copy)]
pub struct Noise {
    /// Of r, metres.
    pub r_m: f64,
    /// Of the tangential position, metres.
    pub tangential_m: f64,
    /// Of phi, radians.
    pub phi_rad: f64,
    /// Seed.
    pub seed: u64,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct Run {
    /// Whether the tracker reached Done within the time limit.
    pub done: bool,
    /// Final distance to the goal position, metres.
    pub position_error_m: f64,
    /// Final |psi - psi_g|, radians.
    pub heading_error_rad: f64,
    /// Largest |phi| over the run (at every 1 ms substep), radians.
    pub max_abs_phi_rad: f64,
    /// Smallest r over the run, metres.
    pub min_r_m: f64,
    /// Path length driven (integral of |v|), metres.
    pub driven_m: f64,
    /// Sign changes of the commanded v.
    pub reversals: u32,
    /// Scenario time, seconds.
    pub time_s: f64,
    /// The tracker's count of its own direction reversals.
    pub tracker_reversals: u32,
}

fn gaussian(rng: &mut StdRng) -> f64 {
    // Box-Muller.
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
}

/// Exact unicycle motion over `dt_s` with constant (v, omega).
fn advance(pose: &mut Pose, v_mps: f64, omega_radps: f64, dt_s: f64) {
    let dpsi = omega_radps * dt_s;
    if dpsi.abs() < 1e-9 {
        let psi = pose.psi_rad + 0.5 * dpsi;
        pose.x_m += v_mps * dt_s * psi.cos();
        pose.y_m += v_mps * dt_s * psi.sin();
    } else {
        let rho = v_mps / omega_radps;
        pose.x_m += rho * ((pose.psi_rad + dpsi).sin() - pose.psi_rad.sin());
        pose.y_m -= rho * ((pose.psi_rad + dpsi).cos() - pose.psi_rad.cos());
    }
    pose.psi_rad += dpsi;
}

/// Runs the tracker with `params` from `start` to `goal` (polar goal with heading).
pub fn run(params: TrackerParams, start: Pose, goal: TrackerGoal, noise: Option<Noise>) -> Run {
    let mut tracker = ShortestPathTracker::new(params).expect("valid parameters");
    let mut rng = StdRng::seed_from_u64(noise.map_or(0, |n| n.seed));
    let dt_s = 1.0 / CONTROL_HZ;
    let sub_s = dt_s / f64::from(SUBSTEPS);
    let mut pose = start;
    let mut out = Run {
        done: false,
        position_error_m: f64::NAN,
        heading_error_rad: f64::NAN,
        max_abs_phi_rad: pose.phi_rad().abs(),
        min_r_m: pose.r_m(),
        driven_m: 0.0,
        reversals: 0,
        time_s: 0.0,
        tracker_reversals: 0,
    };
    let mut last_sign = 0.0;
    let steps = (TIME_LIMIT_S * CONTROL_HZ) as u64;
    for _ in 0..steps {
        let (r_m, theta_rad, phi_rad) = (pose.r_m(), pose.y_m.atan2(pose.x_m), pose.phi_rad());
        let m = match noise {
            None => TrackerMeasurement {
                r_m,
                theta_rad,
                phi_rad,
            },
            Some(n) => TrackerMeasurement {
                r_m: r_m + n.r_m * gaussian(&mut rng),
                theta_rad: theta_rad + n.tangential_m * gaussian(&mut rng) / r_m,
                phi_rad: phi_rad + n.phi_rad * gaussian(&mut rng),
            },
        };
        let c = tracker.step(&m, &goal).expect("a command");
        if c.phase == TrackerPhase::Done {
            out.done = true;
            break;
        }
        if c.v_mps != 0.0 {
            let sign = c.v_mps.signum();
            if last_sign != 0.0 && sign != last_sign {
                out.reversals += 1;
            }
            last_sign = sign;
        }
        for _ in 0..SUBSTEPS {
            advance(&mut pose, c.v_mps, c.omega_radps, sub_s);
            out.max_abs_phi_rad = out.max_abs_phi_rad.max(pose.phi_rad().abs());
            out.min_r_m = out.min_r_m.min(pose.r_m());
        }
        out.driven_m += c.v_mps.abs() * dt_s;
        out.time_s += dt_s;
    }
    let (gx, gy) = (
        goal.r_m * goal.theta_rad.cos(),
        goal.r_m * goal.theta_rad.sin(),
    );
    out.tracker_reversals = tracker.reversals();
    out.position_error_m = (pose.x_m - gx).hypot(pose.y_m - gy);
    out.heading_error_rad = wrap_rad(pose.psi_rad - goal.psi_rad).abs();
    out
}
