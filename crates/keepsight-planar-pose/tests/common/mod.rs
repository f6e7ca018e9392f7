//! Test geometry: the paper's camera and landmark (configs/paper.toml), a second geometry
//! with the camera below both LED rows and ahead of the robot's centre, and an independent
//! projection through keepsight's camera rotation (docs/design.md §3.3).

#![allow(dead_code)]

use keepsight_planar_pose::{LED_COUNT, LedLayout, LedObservation, PlanarCamera, PlanarPose};
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use std::f64::consts::PI;

/// Image size of the paper's camera, pixels.
pub const WIDTH_PX: f64 = 640.0;
/// Image height of the paper's camera, pixels.
pub const HEIGHT_PX: f64 = 480.0;
/// Half angle of each LED's emission cone (configs/paper.toml), degrees.
pub const CONE_HALF_ANGLE_DEG: f64 = 85.0;

/// A test geometry: the camera, the LEDs, and the direction the square faces.
#[derive(Debug, Clone, Copy)]
pub struct Scene {
    pub camera: PlanarCamera,
    pub layout: LedLayout,
    pub centre_m: [f64; 3],
    pub facing_rad: f64,
}

/// configs/paper.toml: 640x480 at 60 degrees, square of 0.4 m centred at camera height
/// (z = 0) at the origin, facing the goal (-1.2, 0): facing = pi.
pub fn paper() -> Scene {
    let f = (WIDTH_PX / 2.0) / 30f64.to_radians().tan();
    Scene {
        camera: PlanarCamera {
            fx_px: f,
            fy_px: f,
            cx_px: (WIDTH_PX - 1.0) / 2.0,
            cy_px: (HEIGHT_PX - 1.0) / 2.0,
            height_m: 0.0,
            forward_offset_m: 0.0,
        },
        layout: LedLayout::square(0.4, [0.0, 0.0, 0.0], PI),
        centre_m: [0.0, 0.0, 0.0],
        facing_rad: PI,
    }
}

/// A camera 0.3 m above the floor and 0.12 m ahead of the robot centre, non-square pixels,
/// an off-centre principal point, and a square of 0.4 m centred 0.6 m above the floor (both
/// rows above the camera) at (0.5, -0.3), facing 2.5 rad.
pub fn raised() -> Scene {
    let centre = [0.5, -0.3, 0.6];
    Scene {
        camera: PlanarCamera {
            fx_px: 540.0,
            fy_px: 548.0,
            cx_px: 322.0,
            cy_px: 236.0,
            height_m: 0.3,
            forward_offset_m: 0.12,
        },
        layout: LedLayout::square(0.4, centre, 2.5),
        centre_m: centre,
        facing_rad: 2.5,
    }
}

/// Pixel of LED `led` for a robot at `pose`, through the camera-to-world rotation with
/// columns x_c = (sin psi, -cos psi, 0), y_c = (0, 0, -1), z_c = (cos psi, sin psi, 0) and
/// the camera centre `forward_offset_m` ahead of the robot at `height_m`; `None` behind.
pub fn project(scene: &Scene, pose: &PlanarPose, led: usize) -> Option<[f64; 2]> {
    let cam = &scene.camera;
    let (s, c) = pose.psi_rad.sin_cos();
    let r_cw = Matrix3::new(s, 0.0, c, -c, 0.0, s, 0.0, -1.0, 0.0);
    let centre = Vector3::new(
        pose.x_m + cam.forward_offset_m * c,
        pose.y_m + cam.forward_offset_m * s,
        cam.height_m,
    );
    let p = r_cw.transpose() * (Vector3::from(scene.layout.leds_m[led]) - centre);
    (p.z > 1e-9).then(|| {
        [
            cam.fx_px * p.x / p.z + cam.cx_px,
            cam.fy_px * p.y / p.z + cam.cy_px,
        ]
    })
}

/// Whether every LED is inside the image (2 px from its border) and emits towards the
/// camera (within the emission cone about the square's normal).
pub fn all_visible(scene: &Scene, pose: &PlanarPose) -> bool {
    let n = [scene.facing_rad.cos(), scene.facing_rad.sin()];
    let cam = &scene.camera;
    let eye = [
        pose.x_m + cam.forward_offset_m * pose.psi_rad.cos(),
        pose.y_m + cam.forward_offset_m * pose.psi_rad.sin(),
        cam.height_m,
    ];
    (0..LED_COUNT).all(|i| {
        let led = scene.layout.leds_m[i];
        let d = [eye[0] - led[0], eye[1] - led[1], eye[2] - led[2]];
        let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let in_cone = (d[0] * n[0] + d[1] * n[1]) / norm > CONE_HALF_ANGLE_DEG.to_radians().cos();
        in_cone
            && project(scene, pose, i).is_some_and(|p| {
                p[0] >= 1.5 && p[1] >= 1.5 && p[0] <= WIDTH_PX - 2.5 && p[1] <= HEIGHT_PX - 2.5
            })
    })
}

/// A random pose in the workspace: range r in [r_lo, r_hi] from the square's centre,
/// viewing angle within `max_view_deg` of its normal, heading within 25 degrees of facing
/// the centre, every LED visible.
pub fn random_pose(
    scene: &Scene,
    rng: &mut impl Rng,
    r_lo: f64,
    r_hi: f64,
    max_view_deg: f64,
) -> PlanarPose {
    loop {
        let r = rng.random_range(r_lo..r_hi);
        let a = scene.facing_rad + rng.random_range(-max_view_deg..max_view_deg).to_radians();
        let x = scene.centre_m[0] + r * a.cos();
        let y = scene.centre_m[1] + r * a.sin();
        let psi = a + PI + rng.random_range(-25f64..25.0).to_radians();
        let pose = PlanarPose::new(x, y, keepsight_planar_pose::wrap_angle(psi));
        if all_visible(scene, &pose) {
            return pose;
        }
    }
}

/// Identified observations of LEDs `ids` from `pose`, each pixel coordinate plus `noise`.
pub fn observe(
    scene: &Scene,
    pose: &PlanarPose,
    ids: &[usize],
    mut noise: impl FnMut() -> f64,
) -> Vec<LedObservation> {
    ids.iter()
        .map(|&i| {
            let p = project(scene, pose, i).expect("LED in front of the camera");
            LedObservation::new(i, p[0] + noise(), p[1] + noise())
        })
        .collect()
}

/// Every subset of the four LEDs with `k` members, in increasing order.
pub fn subsets(k: usize) -> Vec<Vec<usize>> {
    (0u32..16)
        .filter(|m| m.count_ones() as usize == k)
        .map(|m| (0..LED_COUNT).filter(|i| m & (1 << i) != 0).collect())
        .collect()
}

/// Whether LEDs `ids` span both columns of the square (TL, BL left; TR, BR right).
pub fn two_columns(ids: &[usize]) -> bool {
    ids.iter().any(|&i| i == 0 || i == 3) && ids.iter().any(|&i| i == 1 || i == 2)
}

/// Position error, metres, and absolute heading error, radians.
pub fn errors(a: &PlanarPose, b: &PlanarPose) -> (f64, f64) {
    (
        (a.x_m - b.x_m).hypot(a.y_m - b.y_m),
        keepsight_planar_pose::wrap_angle(a.psi_rad - b.psi_rad).abs(),
    )
}

/// The `q`-quantile (0..=1) of `values` (sorted in place), nearest rank.
pub fn quantile(values: &mut [f64], q: f64) -> f64 {
    values.sort_by(|a, b| a.total_cmp(b));
    let k = ((values.len() as f64 - 1.0) * q).round() as usize;
    values[k]
}
