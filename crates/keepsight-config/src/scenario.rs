//! `[scenario]`: start, goal, timing and limits of a run.

use crate::validate::Validator;
use keepsight_msgs::Pose2;
use serde::{Deserialize, Serialize};

/// A planar pose as written in configs (degrees for the heading).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    /// World x, metres (landmark at the origin).
    pub x: f64,
    /// World y, metres.
    pub y: f64,
    /// Heading, degrees counter-clockwise from world x.
    pub psi_deg: f64,
}

impl PoseConfig {
    /// The pose in SI units.
    pub fn to_pose(&self) -> Pose2 {
        Pose2 {
            x_m: self.x,
            y_m: self.y,
            psi_rad: keepsight_geometry::wrap_angle(self.psi_deg.to_radians()),
        }
    }

    pub(crate) fn validate(&self, key: &str, v: &mut Validator) {
        v.finite(&format!("{key}.x"), self.x);
        v.finite(&format!("{key}.y"), self.y);
        v.finite(&format!("{key}.psi_deg"), self.psi_deg);
    }
}

/// How the pipeline's clocks advance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Timing {
    /// Camera at its frame rate on the wall clock, plant at its step on the wall clock.
    Realtime,
    /// Deterministic: the plant advances one camera period only after the command for the
    /// previous frame arrived; as fast as the machine allows.
    Lockstep,
}

/// `[scenario]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioConfig {
    /// Human-readable name for reports.
    pub name: String,
    /// Start pose of the robot.
    pub start: PoseConfig,
    /// Goal pose; the landmark faces the goal position.
    pub goal: PoseConfig,
    /// `realtime` or `lockstep`.
    pub timing: Timing,
    /// Give up after this much scenario time, seconds.
    pub time_limit_s: f64,
    /// Seed of every random process (noise, slip), so a run is reproducible.
    pub seed: u64,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        ScenarioConfig {
            name: "unnamed".into(),
            start: PoseConfig {
                x: -1.375,
                y: -2.382,
                psi_deg: 60.0,
            },
            goal: PoseConfig {
                x: -1.2,
                y: 0.0,
                psi_deg: 0.0,
            },
            timing: Timing::Lockstep,
            time_limit_s: 300.0,
            seed: 1,
        }
    }
}

impl ScenarioConfig {
    pub(crate) fn validate(&self, v: &mut Validator) {
        self.start.validate("scenario.start", v);
        self.goal.validate("scenario.goal", v);
        v.positive_at_most("scenario.time_limit_s", self.time_limit_s, 86_400.0, "s");
        let r_goal = self.goal.x.hypot(self.goal.y);
        v.check(r_goal > 0.05, "scenario.goal", || {
            format!(
                "goal must be at least 0.05 m from the landmark (origin), got r* = {r_goal:.3} m"
            )
        });
    }
}
