//! The homography of four point pairs and its Euclidean decomposition, in closed form with
//! nalgebra on the stack (no OpenCV matrices):
//!
//! - [`homography_of_four`]: the exact homography through four correspondences (direct
//!   linear transform with h₃₃ = 1, an 8×8 solve). With four points OpenCV's
//!   `findHomography` (least squares, then Levenberg–Marquardt) arrives at the same matrix,
//!   scaled to h₃₃ = 1.
//! - [`decompose`]: the analytic decomposition of Malis & Vargas ("Deeper understanding of
//!   the homography decomposition for vision-based control", INRIA RR-6303, 2007), as OpenCV's
//!   `decomposeHomographyMat` computes it: H = R + t nᵀ (K = I), up to four (R, t, n), or
//!   one pure rotation when HᵀH = I.
//! - [`visible`]: the candidates that put every reference point in front of both cameras
//!   (OpenCV's `filterHomographyDecompByVisibleRefpoints`).
//!
//! `tests.rs` checks all three against OpenCV.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// One decomposition candidate: H = R + t nᵀ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Rotation reference → current (R_1to2).
    pub r: Matrix3<f64>,
    /// Translation divided by the reference plane distance.
    pub t: Vector3<f64>,
    /// Plane normal in the reference frame (zero for the pure rotation).
    pub n: Vector3<f64>,
}

/// HᵀH − I below this (largest element) is a pure rotation, as in OpenCV.
const ROTATION_EPSILON: f64 = 0.001;

/// The homography mapping each `from[i]` to `to[i]` (inhomogeneous points), scaled to
/// h₃₃ = 1; `None` if the points are degenerate (three collinear) or h₃₃ would be 0.
pub fn homography_of_four(from: &[[f64; 2]; 4], to: &[[f64; 2]; 4]) -> Option<Matrix3<f64>> {
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for (i, (p, q)) in from.iter().zip(to).enumerate() {
        let ([x, y], [u, v]) = (*p, *q);
        let (r0, r1) = (2 * i, 2 * i + 1);
        a.fixed_view_mut::<1, 8>(r0, 0).copy_from_slice(&[
            x,
            y,
            1.0,
            0.0,
            0.0,
            0.0,
            -u * x,
            -u * y,
        ]);
        a.fixed_view_mut::<1, 8>(r1, 0).copy_from_slice(&[
            0.0,
            0.0,
            0.0,
            x,
            y,
            1.0,
            -v * x,
            -v * y,
        ]);
        b[r0] = u;
        b[r1] = v;
    }
    let h = a.lu().solve(&b)?;
    let m = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
    m.iter().all(|x| x.is_finite()).then_some(m)
}

/// −(the minor of `s` without `row` and `col`), OpenCV's `oppositeOfMinor`.
fn opposite_of_minor(s: &Matrix3<f64>, row: usize, col: usize) -> f64 {
    let (x1, x2) = (usize::from(col == 0), if col == 2 { 1 } else { 2 });
    let (y1, y2) = (usize::from(row == 0), if row == 2 { 1 } else { 2 });
    s[(y1, x2)] * s[(y2, x1)] - s[(y1, x1)] * s[(y2, x2)]
}

fn signd(x: f64) -> f64 {
    if x >= 0.0 { 1.0 } else { -1.0 }
}

/// The decomposition candidates of `h` (normalized coordinates, K = I): four, or one pure
/// rotation (t = n = 0); empty when `h` is singular.
pub fn decompose(h: &Matrix3<f64>) -> Vec<Motion> {
    let sv = h.singular_values();
    let mut sorted = [sv[0], sv[1], sv[2]];
    sorted.sort_by(|a, b| b.total_cmp(a));
    if sorted[1].is_nan() || sorted[1] <= 0.0 {
        return Vec::new();
    }
    let hn = h / sorted[1];
    let s = hn.transpose() * hn - Matrix3::identity();
    if s.amax() < ROTATION_EPSILON {
        return vec![Motion {
            r: hn,
            t: Vector3::zeros(),
            n: Vector3::zeros(),
        }];
    }
    let (m00, m11, m22) = (
        opposite_of_minor(&s, 0, 0),
        opposite_of_minor(&s, 1, 1),
        opposite_of_minor(&s, 2, 2),
    );
    let (rt_m00, rt_m11, rt_m22) = (m00.sqrt(), m11.sqrt(), m22.sqrt());
    let e01 = signd(opposite_of_minor(&s, 0, 1));
    let e12 = signd(opposite_of_minor(&s, 1, 2));
    let e02 = signd(opposite_of_minor(&s, 0, 2));
    let (n00, n11, n22) = (s[(0, 0)].abs(), s[(1, 1)].abs(), s[(2, 2)].abs());
    let index = if n00 < n11 {
        if n11 < n22 { 2 } else { 1 }
    } else if n00 < n22 {
        2
    } else {
        0
    };
    let (npa, npb) = match index {
        0 => (
            Vector3::new(s[(0, 0)], s[(0, 1)] + rt_m22, s[(0, 2)] + e12 * rt_m11),
            Vector3::new(s[(0, 0)], s[(0, 1)] - rt_m22, s[(0, 2)] - e12 * rt_m11),
        ),
        1 => (
            Vector3::new(s[(0, 1)] + rt_m22, s[(1, 1)], s[(1, 2)] - e02 * rt_m00),
            Vector3::new(s[(0, 1)] - rt_m22, s[(1, 1)], s[(1, 2)] + e02 * rt_m00),
        ),
        _ => (
            Vector3::new(s[(0, 2)] + e01 * rt_m11, s[(1, 2)] + rt_m00, s[(2, 2)]),
            Vector3::new(s[(0, 2)] - e01 * rt_m11, s[(1, 2)] - rt_m00, s[(2, 2)]),
        ),
    };
    let trace = s.trace();
    let v = 2.0 * (1.0 + trace - m00 - m11 - m22).sqrt();
    let es = signd(s[(index, index)]);
    let r = (2.0 + trace + v).sqrt();
    let n_t = (2.0 + trace - v).sqrt();
    let (na, nb) = (npa / npa.norm(), npb / npb.norm());
    let half_nt = 0.5 * n_t;
    let ta_star = half_nt * (es * r * nb - n_t * na);
    let tb_star = half_nt * (es * r * na - n_t * nb);
    let rotation = |t_star: &Vector3<f64>, n: &Vector3<f64>| {
        hn * (Matrix3::identity() - (2.0 / v) * t_star * n.transpose())
    };
    let (ra, rb) = (rotation(&ta_star, &na), rotation(&tb_star, &nb));
    let (ta, tb) = (ra * ta_star, rb * tb_star);
    vec![
        Motion {
            r: ra,
            t: ta,
            n: na,
        },
        Motion {
            r: ra,
            t: -ta,
            n: -na,
        },
        Motion {
            r: rb,
            t: tb,
            n: nb,
        },
        Motion {
            r: rb,
            t: -tb,
            n: -nb,
        },
    ]
}

/// Indices of the `motions` for which every reference point `before[j]` and its image
/// `after[j]` (normalized coordinates) lie in front of the plane in both views:
/// n · (x, y, 1) > 0 and (R n) · (x', y', 1) > 0. The points are rounded to `f32` first, as
/// OpenCV takes them.
pub fn visible(motions: &[Motion], before: &[[f64; 2]], after: &[[f64; 2]]) -> Vec<usize> {
    let h = |p: &[f64; 2]| Vector3::new(f64::from(p[0] as f32), f64::from(p[1] as f32), 1.0);
    (0..motions.len())
        .filter(|&i| {
            let m = &motions[i];
            let rn = m.r * m.n;
            before
                .iter()
                .zip(after)
                .all(|(b, a)| m.n.dot(&h(b)) > 0.0 && rn.dot(&h(a)) > 0.0)
        })
        .collect()
}

#[cfg(test)]
mod tests;
