//! The model's projection against the test's own (keepsight's camera rotation), its
//! Jacobian against finite differences, and bearing, elevation and ground range inverting it.

mod common;

use common::{Scene, paper, project, raised, random_pose};
use keepsight_planar_pose::{LED_COUNT, PlanarPose};
use rand::SeedableRng;
use rand::rngs::StdRng;

fn check_scene(scene: &Scene, r_lo: f64, r_hi: f64, seed: u64) {
    let mut rng = StdRng::seed_from_u64(seed);
    for _ in 0..200 {
        let pose = random_pose(scene, &mut rng, r_lo, r_hi, 70.0);
        for i in 0..LED_COUNT {
            let led = &scene.layout.leds_m[i];
            let truth = project(scene, &pose, i).unwrap();
            let p = scene.camera.project(&pose, led).unwrap();
            assert!((p.px.x - truth[0]).abs() < 1e-9 && (p.px.y - truth[1]).abs() < 1e-9);
            for k in 0..3 {
                let h = 1e-6;
                let shift = |s: f64| {
                    let mut q = [pose.x_m, pose.y_m, pose.psi_rad];
                    q[k] += s;
                    scene
                        .camera
                        .project(&PlanarPose::new(q[0], q[1], q[2]), led)
                        .unwrap()
                        .px
                };
                let fd = (shift(h) - shift(-h)) / (2.0 * h);
                let err = (fd - p.jacobian.column(k)).norm();
                assert!(err < 1e-5 * (1.0 + fd.norm()), "d/d{k}: {err}");
            }
            // Bearing and elevation are the direction to the LED; the ground point its
            // position in the camera's horizontal frame.
            let cam = &scene.camera;
            let (s, c) = pose.psi_rad.sin_cos();
            let dx = led[0] - (pose.x_m + cam.forward_offset_m * c);
            let dy = led[1] - (pose.y_m + cam.forward_offset_m * s);
            let dz = led[2] - cam.height_m;
            let bearing = (-dx * s + dy * c).atan2(dx * c + dy * s);
            assert!((cam.bearing_rad(truth[0]) - bearing).abs() < 1e-12);
            let elevation = dz.atan2(dx.hypot(dy));
            assert!((cam.elevation_rad(truth[0], truth[1]) - elevation).abs() < 1e-12);
            let g = cam.ground_point_m(truth[0], truth[1], dz).unwrap();
            assert!((g.x - (dx * c + dy * s)).abs() < 1e-9);
            assert!((g.y - (-dx * s + dy * c)).abs() < 1e-9);
            assert!((g.norm() - dx.hypot(dy)).abs() < 1e-9, "ground range");
            // The row on the wrong side of the horizon gives no range.
            assert!(cam.ground_point_m(truth[0], truth[1], -dz).is_none());
        }
    }
}

#[test]
fn projection_jacobian_and_ranges_in_the_paper_geometry() {
    check_scene(&paper(), 1.2, 2.75, 1);
}

#[test]
fn projection_jacobian_and_ranges_with_a_raised_offset_camera() {
    check_scene(&raised(), 1.5, 3.0, 2);
}

#[test]
fn led_order_is_tl_tr_br_bl_seen_from_the_front() {
    let scene = paper();
    // The goal (-1.2, 0) facing the landmark: TL is up-left, BR down-right.
    let goal = PlanarPose::new(-1.2, 0.0, 0.0);
    let px: Vec<[f64; 2]> = (0..4).map(|i| project(&scene, &goal, i).unwrap()).collect();
    assert!(
        px[0][0] < px[1][0] && px[3][0] < px[2][0],
        "left column first"
    );
    assert!(px[0][1] < px[3][1] && px[1][1] < px[2][1], "top row above");
    let side = scene.camera.fx_px * 0.4 / 1.2;
    assert!((px[1][0] - px[0][0] - side).abs() < 1e-9);
    assert!((px[0][0] - px[3][0]).abs() < 1e-9, "one column shares u");
}
