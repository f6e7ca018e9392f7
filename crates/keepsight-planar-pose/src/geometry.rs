//! The planar camera, the LED layout and the projection of an LED for a robot pose.
//!
//! World frame: x, y horizontal, z up, in any vertical datum (keepsight puts z = 0 at the
//! camera's height, so its camera height is 0). The robot pose is (x, y, psi), psi
//! counter-clockwise from world x. The camera is level, looks along the robot's heading and
//! sits `forward_offset_m` ahead of the robot's reference point at height `height_m`:
//!
//! ```text
//! c = (x + d cos psi, y + d sin psi, h_c)
//! ```
//!
//! With the camera axes of keepsight's camera model (x_c to the robot's right, y_c down,
//! z_c along the heading), an LED at P = (X, Y, Z) has, with Delta = P - c,
//!
//! ```text
//! depth   D = Delta_x cos psi + Delta_y sin psi      (along the optical axis)
//! left    S = -Delta_x sin psi + Delta_y cos psi     (to the robot's left)
//! height  dz = Z - h_c
//! u = c_x - f_x S / D,   v = c_y - f_y dz / D         (u - c_x = -f_x tan(phi))
//! ```

use nalgebra::{Matrix2x3, Vector2};

/// Number of LEDs on the landmark.
pub const LED_COUNT: usize = 4;

/// Depth below which an LED counts as not in front of the camera, metres.
pub const MIN_DEPTH_M: f64 = 1e-6;

/// A planar robot pose: position in metres, heading in radians counter-clockwise from x.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarPose {
    /// Position x, metres.
    pub x_m: f64,
    /// Position y, metres.
    pub y_m: f64,
    /// Heading psi, radians counter-clockwise from world x.
    pub psi_rad: f64,
}

impl PlanarPose {
    /// A pose from its three components.
    pub fn new(x_m: f64, y_m: f64, psi_rad: f64) -> Self {
        PlanarPose { x_m, y_m, psi_rad }
    }
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a_rad: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    let w = (a_rad + PI).rem_euclid(TAU) - PI;
    if w <= -PI { w + TAU } else { w }
}

/// A level pinhole camera on the robot (undistorted pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarCamera {
    /// Focal length along u, pixels.
    pub fx_px: f64,
    /// Focal length along v, pixels.
    pub fy_px: f64,
    /// Principal point u, pixels.
    pub cx_px: f64,
    /// Principal point v (the horizon row of a level camera), pixels.
    pub cy_px: f64,
    /// Height of the optical centre in the world's vertical datum, metres.
    pub height_m: f64,
    /// Distance of the optical centre ahead of the robot's reference point, metres.
    pub forward_offset_m: f64,
}

/// The landmark's LEDs at their known world positions, in the order TL, TR, BR, BL as seen
/// from the front.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LedLayout {
    /// World position (x, y, z) of each LED, metres.
    pub leds_m: [[f64; 3]; LED_COUNT],
}

impl LedLayout {
    /// A vertical square of side `side_m` centred at `centre_m`, facing the direction
    /// `facing_rad` (its normal n = (cos, sin, 0)); rows run along r = (-sin, cos, 0), to the
    /// right of a viewer facing it, as keepsight-geometry's `Landmark::led_points_w`:
    /// TL = c - r L/2 + z L/2, TR = c + r L/2 + z L/2, BR = c + r L/2 - z L/2,
    /// BL = c - r L/2 - z L/2.
    pub fn square(side_m: f64, centre_m: [f64; 3], facing_rad: f64) -> Self {
        let h = side_m / 2.0;
        let (rx, ry) = (-facing_rad.sin() * h, facing_rad.cos() * h);
        let [cx, cy, cz] = centre_m;
        LedLayout {
            leds_m: [
                [cx - rx, cy - ry, cz + h],
                [cx + rx, cy + ry, cz + h],
                [cx + rx, cy + ry, cz - h],
                [cx - rx, cy - ry, cz - h],
            ],
        }
    }

    /// Ground (x, y) of LED `id`, metres.
    pub fn ground_m(&self, id: usize) -> Vector2<f64> {
        Vector2::new(self.leds_m[id][0], self.leds_m[id][1])
    }

    /// Whether LEDs `a` and `b` stand in one column (same ground point within 1 mm): a
    /// level camera images them at the same u, and together they fix no heading.
    pub fn same_column(&self, a: usize, b: usize) -> bool {
        (self.ground_m(a) - self.ground_m(b)).norm() < 1e-3
    }

    /// Number of distinct columns among the LEDs `ids`.
    pub fn column_count(&self, ids: &[usize]) -> usize {
        let mut n = 0;
        for (k, &a) in ids.iter().enumerate() {
            if ids[..k].iter().all(|&b| !self.same_column(a, b)) {
                n += 1;
            }
        }
        n
    }
}

/// Where LED at `led_m` lands for a robot at `pose`, with the derivatives of (u, v) with
/// respect to (x, y, psi).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Predicted undistorted pixel (u, v).
    pub px: Vector2<f64>,
    /// d(u, v) / d(x, y, psi).
    pub jacobian: Matrix2x3<f64>,
}

impl PlanarCamera {
    /// Projects the LED at `led_m` for a robot at `pose` (module equations); `None` when its
    /// depth D is below [`MIN_DEPTH_M`]. The Jacobian follows from dD/dx = -cos psi,
    /// dD/dy = -sin psi, dD/dpsi = S, dS/dx = sin psi, dS/dy = -cos psi, dS/dpsi = -(d + D):
    /// du = -f_x (D dS - S dD) / D², dv = f_y dz dD / D².
    pub fn project(&self, pose: &PlanarPose, led_m: &[f64; 3]) -> Option<Projection> {
        let (s, c) = pose.psi_rad.sin_cos();
        let dx = led_m[0] - (pose.x_m + self.forward_offset_m * c);
        let dy = led_m[1] - (pose.y_m + self.forward_offset_m * s);
        let dz = led_m[2] - self.height_m;
        let depth = dx * c + dy * s;
        if depth < MIN_DEPTH_M {
            return None;
        }
        let left = -dx * s + dy * c;
        let d_depth = [-c, -s, left];
        let d_left = [s, -c, -(self.forward_offset_m + depth)];
        let d2 = depth * depth;
        let mut jacobian = Matrix2x3::zeros();
        for k in 0..3 {
            jacobian[(0, k)] = -self.fx_px * (depth * d_left[k] - left * d_depth[k]) / d2;
            jacobian[(1, k)] = self.fy_px * dz * d_depth[k] / d2;
        }
        Some(Projection {
            px: Vector2::new(
                self.cx_px - self.fx_px * left / depth,
                self.cy_px - self.fy_px * dz / depth,
            ),
            jacobian,
        })
    }

    /// Bearing of pixel column `u_px` from the optical axis, positive to the left:
    /// phi = atan(-(u - c_x) / f_x).
    pub fn bearing_rad(&self, u_px: f64) -> f64 {
        (-(u_px - self.cx_px) / self.fx_px).atan()
    }

    /// Elevation of pixel (u, v) above the horizontal plane through the camera:
    /// tan(epsilon) = (c_y - v) cos(phi) / f_y, phi the bearing of u.
    pub fn elevation_rad(&self, u_px: f64, v_px: f64) -> f64 {
        ((self.cy_px - v_px) * self.bearing_rad(u_px).cos() / self.fy_px).atan()
    }

    /// The LED's position in the camera's horizontal frame (forward, left), metres, from its
    /// pixel and its known height `dz_m` above the camera: D = f_y dz / (c_y - v),
    /// S = D (c_x - u) / f_x. Its ground range is |(D, S)| = dz / tan(epsilon). `None` when
    /// the row does not put the LED in front of the camera (dz / (c_y - v) not positive,
    /// e.g. an LED at camera height or on the wrong side of the horizon).
    pub fn ground_point_m(&self, u_px: f64, v_px: f64, dz_m: f64) -> Option<Vector2<f64>> {
        let depth = self.fy_px * dz_m / (self.cy_px - v_px);
        (depth.is_finite() && depth >= MIN_DEPTH_M)
            .then(|| Vector2::new(depth, depth * (self.cx_px - u_px) / self.fx_px))
    }

    /// Height of LED `led_m` above the camera, metres.
    pub fn led_height_m(&self, led_m: &[f64; 3]) -> f64 {
        led_m[2] - self.height_m
    }
}
