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
