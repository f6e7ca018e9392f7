//! The closed-form start: LED ground points in the camera's horizontal frame, aligned with
//! the known LED ground positions.

use crate::error::PlanarError;
use crate::geometry::{LedLayout, PlanarCamera, PlanarPose};
use crate::observation::LedObservation;
use nalgebra::{Rotation2, Vector2};

/// Planar pose from two or more identified LEDs in at least two columns, in closed form.
///
/// Each LED i gives its ground point q_i = (D_i, S_i) in the camera's horizontal frame from
/// its bearing and its elevation with the known height dz_i
/// ([`PlanarCamera::ground_point_m`]). The LED's known world ground point is
/// p_i = c + R(psi) q_i with R(psi) the planar rotation. With centroids p̄, q̄ and
/// p'_i = p_i - p̄, q'_i = q_i - q̄, the least-squares heading (2-D Procrustes) is
///
/// ```text
/// psi = atan2(sum q'_i x p'_i, sum q'_i . p'_i)
/// ```
///
/// (for two LEDs in different columns: the angle between their world and camera ground
/// directions), then the camera centre c = p̄ - R(psi) q̄ and the robot position
/// c - d (cos psi, sin psi), d the camera's forward offset. Exact for exact pixels.
pub fn closed_form_pose(
    camera: &PlanarCamera,
    layout: &LedLayout,
    observations: &[LedObservation],
) -> Result<PlanarPose, PlanarError> {
    let ids: Vec<usize> = observations.iter().map(|o| o.id).collect();
    let columns = layout.column_count(&ids);
    if columns < 2 {
        return Err(PlanarError::Unobservable { columns });
    }
    let mut p = Vec::with_capacity(observations.len());
    let mut q = Vec::with_capacity(observations.len());
    for o in observations {
        let led = &layout.leds_m[o.id];
        let g = camera
            .ground_point_m(o.u_px, o.v_px, camera.led_height_m(led))
            .ok_or(PlanarError::NoRange(o.id))?;
        q.push(g);
        p.push(layout.ground_m(o.id));
    }
    let n = observations.len() as f64;
    let p_bar = p.iter().sum::<Vector2<f64>>() / n;
    let q_bar = q.iter().sum::<Vector2<f64>>() / n;
    let (mut cross, mut dot) = (0.0, 0.0);
    for (pi, qi) in p.iter().zip(&q) {
        let (a, b) = (qi - q_bar, pi - p_bar);
        cross += a.x * b.y - a.y * b.x;
        dot += a.dot(&b);
    }
    let psi = cross.atan2(dot);
    let centre = p_bar - Rotation2::new(psi) * q_bar;
    let d = camera.forward_offset_m;
    Ok(PlanarPose::new(
        centre.x - d * psi.cos(),
        centre.y - d * psi.sin(),
        psi,
    ))
}
