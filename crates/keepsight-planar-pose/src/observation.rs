//! One detected, identified LED, and the checks every solver applies to a set of them.

use crate::error::PlanarError;
use crate::geometry::{LED_COUNT, LedLayout, PlanarCamera};

/// An identified LED in the image: its identity in the order TL, TR, BR, BL (0..4) and its
/// undistorted pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LedObservation {
    /// LED identity: 0 TL, 1 TR, 2 BR, 3 BL (as seen from the front).
    pub id: usize,
    /// Undistorted pixel column u.
    pub u_px: f64,
    /// Undistorted pixel row v.
    pub v_px: f64,
}

impl LedObservation {
    /// An observation of LED `id` at pixel (u, v).
    pub fn new(id: usize, u_px: f64, v_px: f64) -> Self {
        LedObservation { id, u_px, v_px }
    }
}

/// Checks the camera and layout values are finite.
pub fn check_model(camera: &PlanarCamera, layout: &LedLayout) -> Result<(), PlanarError> {
    let cam = [
        camera.fx_px,
        camera.fy_px,
        camera.cx_px,
        camera.cy_px,
        camera.height_m,
        camera.forward_offset_m,
    ];
    if !cam.iter().all(|v| v.is_finite()) || camera.fx_px <= 0.0 || camera.fy_px <= 0.0 {
        return Err(PlanarError::NotFinite(
            "camera (focal lengths must be positive)",
        ));
    }
    if !layout.leds_m.iter().flatten().all(|v| v.is_finite()) {
        return Err(PlanarError::NotFinite("LED position"));
    }
    Ok(())
}

/// Checks 1..=4 observations with distinct identities in 0..4 and finite pixels.
pub fn check_observations(observations: &[LedObservation]) -> Result<(), PlanarError> {
    if observations.is_empty() {
        return Err(PlanarError::NoLeds);
    }
    if observations.len() > LED_COUNT {
        return Err(PlanarError::TooManyPoints(observations.len()));
    }
    let mut seen = [false; LED_COUNT];
    for o in observations {
        if o.id >= LED_COUNT {
            return Err(PlanarError::BadIdentity(o.id));
        }
        if seen[o.id] {
            return Err(PlanarError::DuplicateIdentity(o.id));
        }
        seen[o.id] = true;
        if !(o.u_px.is_finite() && o.v_px.is_finite()) {
            return Err(PlanarError::NotFinite("LED pixel"));
        }
    }
    Ok(())
}
