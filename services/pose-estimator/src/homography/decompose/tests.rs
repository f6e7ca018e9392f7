use super::*;
use crate::camera_model::{mat_of, mat3, vec3};
use opencv::calib3d;
use opencv::core::{CV_64F, Mat, Point2d, Point2f, Vector, no_array};
use opencv::prelude::*;

fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Planar-ish motions like the robot's (about the vertical axis, a small roll), random scale.
fn cases() -> Vec<(Matrix3<f64>, f64)> {
    let mut v = Vec::new();
    for k in 0..40 {
        let a = -0.9 + 0.045 * k as f64;
        let r = crate::camera_model::roll_matrix(0.01) * rot_y(a);
        let t = Vector3::new(0.3 * (k as f64 * 0.7).sin(), 0.02, -0.4 + 0.02 * k as f64);
        let n = Vector3::new(0.1 * (k as f64).cos(), 0.01, 1.0).normalize();
        let scale = if k % 3 == 0 { 2.5 } else { 0.7 };
        v.push(((r + t * n.transpose()) * scale, scale));
    }
    v.push((rot_y(0.2) * 3.0, 3.0)); // pure rotation
    v
}

fn opencv_decompose(h: &Matrix3<f64>) -> Vec<Motion> {
    let (mut rs, mut ts, mut ns) = (
        Vector::<Mat>::new(),
        Vector::<Mat>::new(),
        Vector::<Mat>::new(),
    );
    let k = Mat::eye(3, 3, CV_64F).unwrap().to_mat().unwrap();
    let n = calib3d::decompose_homography_mat(&mat_of(h).unwrap(), &k, &mut rs, &mut ts, &mut ns)
        .unwrap();
    (0..n as usize)
        .map(|i| Motion {
            r: mat3(&rs.get(i).unwrap()).unwrap(),
            t: vec3(&ts.get(i).unwrap()).unwrap(),
            n: vec3(&ns.get(i).unwrap()).unwrap(),
        })
        .collect()
}

fn close(a: &Motion, b: &Motion) -> bool {
    (a.r - b.r).amax() < 1e-6 && (a.t - b.t).amax() < 1e-6 && (a.n - b.n).amax() < 1e-6
}

#[test]
fn decomposition_matches_opencv() {
    for (h, _) in cases() {
        let ours = decompose(&h);
        let theirs = opencv_decompose(&h);
        assert_eq!(ours.len(), theirs.len(), "{h}");
        for (a, b) in ours.iter().zip(&theirs) {
            assert!(close(a, b), "ours {a:?}\nopencv {b:?}");
        }
    }
    assert!(decompose(&Matrix3::zeros()).is_empty());
}

#[test]
fn the_four_point_homography_matches_find_homography() {
    let from = [[-0.2, -0.15], [0.18, -0.16], [0.19, 0.17], [-0.21, 0.14]];
    for (h, _) in cases() {
        let to = from.map(|p| {
            let q = h * Vector3::new(p[0], p[1], 1.0);
            [q.x / q.z, q.y / q.z]
        });
        let ours = homography_of_four(&from, &to).unwrap();
        let pts = |p: &[[f64; 2]; 4]| -> Vector<Point2d> {
            p.iter().map(|q| Point2d::new(q[0], q[1])).collect()
        };
        let cv = calib3d::find_homography(&pts(&from), &pts(&to), &mut no_array(), 0, 3.0).unwrap();
        let cv = mat3(&cv).unwrap();
        // OpenCV stops its refinement at about 1e-7; ours is exact (next line).
        assert!((ours - cv).amax() < 1e-5, "ours {ours}\nopencv {cv}");
        assert!((ours - h / h[(2, 2)]).amax() < 1e-9);
    }
    // Three collinear points determine no homography.
    let line = [[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, -0.1]];
    assert!(homography_of_four(&line, &line).is_none());
}

#[test]
fn visibility_filter_matches_opencv() {
    let before = [[-0.2, -0.15], [0.18, -0.16], [0.19, 0.17], [-0.21, 0.14]];
    for (h, _) in cases() {
        let motions = decompose(&h);
        if motions.len() < 4 {
            continue;
        }
        let after: Vec<[f64; 2]> = before
            .iter()
            .map(|p| {
                let q = h * Vector3::new(p[0], p[1], 1.0);
                [q.x / q.z, q.y / q.z]
            })
            .collect();
        let (mut rs, mut ns) = (Vector::<Mat>::new(), Vector::<Mat>::new());
        for m in &motions {
            rs.push(mat_of(&m.r).unwrap());
            ns.push(
                Mat::from_slice(&[m.n.x, m.n.y, m.n.z])
                    .unwrap()
                    .reshape(1, 3)
                    .unwrap()
                    .try_clone()
                    .unwrap(),
            );
        }
        let f = |p: &[[f64; 2]]| -> Vector<Point2f> {
            p.iter()
                .map(|q| Point2f::new(q[0] as f32, q[1] as f32))
                .collect()
        };
        let mut kept = Vector::<i32>::new();
        calib3d::filter_homography_decomp_by_visible_refpoints(
            &rs,
            &ns,
            &f(&before),
            &f(&after),
            &mut kept,
            &no_array(),
        )
        .unwrap();
        let theirs: Vec<usize> = kept.iter().map(|i| i as usize).collect();
        assert_eq!(visible(&motions, &before, &after), theirs);
    }
}
