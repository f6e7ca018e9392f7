//! The shared camera model (keepsight-geometry) in OpenCV form: K and distortion matrices and
//! undistortion of pixel coordinates.

use keepsight_geometry::CameraIntrinsics;
use nalgebra::{Matrix3, Vector3};
use opencv::core::{Mat, Point2d, TermCriteria, TermCriteria_Type, Vector, no_array};
use opencv::prelude::*;

/// K and distortion as OpenCV matrices, plus undistortion.
#[derive(Debug)]
pub struct CvCamera {
    /// The intrinsics these matrices describe.
    pub intrinsics: CameraIntrinsics,
    /// 3x3 camera matrix K, f64.
    pub k: Mat,
    /// 1x5 distortion coefficients (k1, k2, p1, p2, k3), f64.
    pub dist: Mat,
}

impl CvCamera {
    /// OpenCV matrices of `intrinsics`.
    pub fn new(intrinsics: CameraIntrinsics) -> opencv::Result<Self> {
        Ok(CvCamera {
            intrinsics,
            k: mat_of(&intrinsics.k_matrix())?,
            dist: Mat::from_slice(&intrinsics.distortion)?.try_clone()?,
        })
    }

    /// Removes lens distortion from pixel coordinates, keeping them in pixels (OpenCV
    /// `undistortPoints` with P = K). Identity without distortion.
    pub fn undistort_px(&self, px: &[[f64; 2]]) -> opencv::Result<Vec<[f64; 2]>> {
        if !self.intrinsics.is_distorted() {
            return Ok(px.to_vec());
        }
        self.undistort(px, &self.k)
    }

    /// Normalized image coordinates of pixel coordinates (undistorted, then K⁻¹).
    pub fn normalize_px(&self, px: &[[f64; 2]]) -> opencv::Result<Vec<[f64; 2]>> {
        if !self.intrinsics.is_distorted() {
            let k = &self.intrinsics;
            return Ok(px
                .iter()
                .map(|p| [(p[0] - k.cx_px) / k.fx_px, (p[1] - k.cy_px) / k.fy_px])
                .collect());
        }
        self.undistort(px, &no_array())
    }

    fn undistort(
        &self,
        px: &[[f64; 2]],
        p: &impl opencv::core::ToInputArray,
    ) -> opencv::Result<Vec<[f64; 2]>> {
        let src: Vector<Point2d> = px.iter().map(|q| Point2d::new(q[0], q[1])).collect();
        let mut dst = Vector::<Point2d>::new();
        // Iterate to convergence (the default 5 iterations leave ~1e-4 px at strong distortion).
        let criteria = TermCriteria::new(
            TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
            50,
            1e-12,
        )?;
        opencv::calib3d::undistort_points_iter(
            &src,
            &mut dst,
            &self.k,
            &self.dist,
            &no_array(),
            p,
            criteria,
        )?;
        Ok(dst.iter().map(|q| [q.x, q.y]).collect())
    }
}

/// A 3x3 f64 `Mat` as a nalgebra matrix.
pub fn mat3(m: &Mat) -> opencv::Result<Matrix3<f64>> {
    let mut out = Matrix3::zeros();
    for r in 0..3 {
        for c in 0..3 {
            out[(r, c)] = *m.at_2d::<f64>(r as i32, c as i32)?;
        }
    }
    Ok(out)
}

/// A 3-element f64 `Mat` as a nalgebra vector.
pub fn vec3(m: &Mat) -> opencv::Result<Vector3<f64>> {
    Ok(Vector3::new(
        *m.at::<f64>(0)?,
        *m.at::<f64>(1)?,
        *m.at::<f64>(2)?,
    ))
}

/// Roll of the virtual camera the solvers work in, radians.
///
/// OpenCV's `decomposeHomographyMat` takes square roots of minors of S = HᵀH - I. For planar
/// motion (R about the vertical axis, t and n horizontal) the null vector of S is exactly the
/// camera y axis, two of those minors are exactly zero, and rounding them to -1e-17 gives NaN
/// for noise-free points. Rolling the goal image about its optical axis by this angle
/// (H' = H R_zᵀ: R' = R R_zᵀ, t' = t, n' = R_z n) and undoing it on the result is exact
/// algebra and moves the null vector off the axis.
pub const VIRTUAL_ROLL_RAD: f64 = 0.01;

/// Rotation about the optical axis (camera z) by `angle_rad`.
pub fn roll_matrix(angle_rad: f64) -> Matrix3<f64> {
    let (s, c) = angle_rad.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Normalized image points rotated by `r` (applied to (x, y, 1), re-normalized).
pub fn rotate_normalized(r: &Matrix3<f64>, pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    pts.iter()
        .map(|p| {
            let q = r * Vector3::new(p[0], p[1], 1.0);
            [q.x / q.z, q.y / q.z]
        })
        .collect()
}

/// A nalgebra 3x3 matrix as an f64 `Mat`.
pub fn mat_of(m: &Matrix3<f64>) -> opencv::Result<Mat> {
    let rows: Vec<[f64; 3]> = (0..3).map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]]).collect();
    Mat::from_slice_2d(&rows)
}
