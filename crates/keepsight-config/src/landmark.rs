//! `[landmark]`: the LED square.

use crate::validate::Validator;
use serde::{Deserialize, Serialize};

/// `[landmark]` section. The landmark sits at the world origin, centred at camera height,
/// in the vertical plane that faces the goal position.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LandmarkConfig {
    /// Side of the LED square, metres.
    pub side_m: f64,
    /// Half angle of each LED's emission cone about the plane normal, degrees (< 90 means
    /// the landmark is seen only from the half plane in front of it).
    pub led_cone_half_angle_deg: f64,
}

impl Default for LandmarkConfig {
    fn default() -> Self {
        LandmarkConfig {
            // 0.4 m: at 640 px / 60 deg it spans 185 px at r* = 1.2 m and 92 px at 2 r*,
            // enough for millimetre-level median pose error there (measured:
            // `cargo run --release -p keepsight-pose-estimator --example accuracy`; the
            // angle around the landmark is the weak direction, its error grows as d³ / L²),
            // while half hfov - edge margin - atan((L/2)/r*) still leaves ~17.5 deg for the
            // T-curves. Smaller squares lose the weak direction first (docs/control.md
            // §5.7: 0.2 m at f = 300 px gives 4-17 cm).
            side_m: 0.4,
            led_cone_half_angle_deg: 85.0,
        }
    }
}

impl LandmarkConfig {
    pub(crate) fn validate(&self, v: &mut Validator) {
        v.in_range("landmark.side_m", self.side_m, 0.01, 10.0);
        v.check(
            self.led_cone_half_angle_deg > 0.0 && self.led_cone_half_angle_deg <= 90.0,
            "landmark.led_cone_half_angle_deg",
            || {
                format!(
                    "must be within (0, 90], got {}",
                    self.led_cone_half_angle_deg
                )
            },
        );
    }
}
