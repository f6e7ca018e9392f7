//! Without noise every subset of two LEDs in different columns, every three and all four
//! give the pose back to 1e-9, in closed form and after refinement.

mod common;

use common::{Scene, all_visible, errors, observe, paper, raised, subsets, two_columns};
use keepsight_planar_pose::{
    Observability, PlanarPose, RefineOptions, closed_form_pose, estimate_pose,
};

/// Poses on a grid of ranges, viewing angles and bearings in front of the square.
fn grid(scene: &Scene, ranges_m: &[f64]) -> Vec<PlanarPose> {
    let mut out = Vec::new();
    for &r in ranges_m {
        for view_deg in [-70.0, -45.0, -20.0, 0.0, 15.0, 40.0, 70.0] {
            for phi_deg in [-20.0, -8.0, 0.0, 10.0, 20.0] {
                let a = scene.facing_rad + f64::to_radians(view_deg);
                let (x, y) = (
                    scene.centre_m[0] + r * a.cos(),
                    scene.centre_m[1] + r * a.sin(),
                );
                let psi = a + std::f64::consts::PI - f64::to_radians(phi_deg);
                let pose = PlanarPose::new(x, y, keepsight_planar_pose::wrap_angle(psi));
                if all_visible(scene, &pose) {
                    out.push(pose);
                }
            }
        }
    }
    out
}

fn check(scene: &Scene, ranges_m: &[f64]) {
    let poses = grid(scene, ranges_m);
    assert!(poses.len() > 60, "grid too sparse: {}", poses.len());
    let mut cases = 0;
    for pose in &poses {
        for k in 2..=4 {
            for ids in subsets(k).iter().filter(|ids| two_columns(ids)) {
                let obs = observe(scene, pose, ids, || 0.0);
                let start = closed_form_pose(&scene.camera, &scene.layout, &obs).unwrap();
                let (dp, dpsi) = errors(&start, pose);
                assert!(
                    dp < 1e-9 && dpsi < 1e-9,
                    "closed form {ids:?} {pose:?}: {dp} {dpsi}"
                );
                let est = estimate_pose(
                    &scene.camera,
                    &scene.layout,
                    &obs,
                    None,
                    &RefineOptions::default(),
                )
                .unwrap();
                let (dp, dpsi) = errors(&est.pose, pose);
                assert!(
                    dp < 1e-9 && dpsi < 1e-9,
                    "refined {ids:?} {pose:?}: {dp} {dpsi}"
                );
                assert_eq!(est.observability, Observability::Full);
                assert_eq!(est.leds_used, ids.len());
                assert!(est.residual_rms_px < 1e-7);
                cases += 1;
            }
        }
    }
    // Per pose: 4 pairs in different columns, 4 triples, 1 quadruple.
    assert_eq!(cases, poses.len() * 9);
}

#[test]
fn exact_recovery_in_the_paper_geometry() {
    check(&paper(), &[1.2, 1.6, 2.0, 2.4, 2.75]);
}

#[test]
fn exact_recovery_with_a_raised_offset_camera() {
    check(&raised(), &[1.5, 2.0, 2.5, 3.0]);
}
