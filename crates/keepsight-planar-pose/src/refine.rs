//! Levenberg-Marquardt refinement of (x, y, psi) on the pixel residuals, with an optional
//! Gaussian prior, and the covariance and observability of the result.

use crate::circle::ColumnCircle;
use crate::closed_form::closed_form_pose;
use crate::error::PlanarError;
use crate::geometry::{LedLayout, PlanarCamera, PlanarPose, wrap_angle};
use crate::observation::{LedObservation, check_model, check_observations};
use nalgebra::{Matrix3, Vector3};

/// A Gaussian prior on the pose (from odometry or the previous pose).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosePrior {
    /// Mean pose.
    pub mean: PlanarPose,
    /// Covariance of (x, y, psi), m² and rad², symmetric positive definite.
    pub covariance: Matrix3<f64>,
}

impl PosePrior {
    /// A prior with independent standard deviations in position (both axes) and heading.
    pub fn isotropic(mean: PlanarPose, position_sigma_m: f64, heading_sigma_rad: f64) -> Self {
        let p = position_sigma_m * position_sigma_m;
        PosePrior {
            mean,
            covariance: Matrix3::from_diagonal(&Vector3::new(p, p, heading_sigma_rad.powi(2))),
        }
    }

    /// The information matrix Omega = covariance⁻¹, if the covariance is symmetric
    /// positive definite.
    fn information(&self) -> Result<Matrix3<f64>, PlanarError> {
        let c = &self.covariance;
        let m = &self.mean;
        let mean_finite = m.x_m.is_finite() && m.y_m.is_finite() && m.psi_rad.is_finite();
        if !(mean_finite && c.iter().all(|v| v.is_finite())) {
            return Err(PlanarError::NotFinite("prior"));
        }
        if (c - c.transpose()).amax() > 1e-9 * c.amax().max(f64::MIN_POSITIVE) {
            return Err(PlanarError::BadPriorCovariance);
        }
        c.cholesky()
            .map(|ch| ch.inverse())
            .ok_or(PlanarError::BadPriorCovariance)
    }
}

/// Whether the observed LEDs fix the pose on their own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Observability {
    /// LEDs in both columns: (x, y, psi) follows from the pixels alone.
    Full,
    /// One column (two LEDs one above the other, or a single LED): the pixels fix only the
    /// bearing and the ground range, a circle of poses around the column; the prior chose
    /// the pose on it.
    OneColumn,
}

/// Settings of the refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineOptions {
    /// Standard deviation of each pixel coordinate, pixels (weights the pixels against the
    /// prior and scales the covariance).
    pub pixel_sigma_px: f64,
    /// Largest number of Levenberg-Marquardt iterations.
    pub max_iterations: usize,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            pixel_sigma_px: 0.3,
            max_iterations: 50,
        }
    }
}

/// A planar pose with its uncertainty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarEstimate {
    /// The pose.
    pub pose: PlanarPose,
    /// Covariance of (x, y, psi): (Jᵀ J / sigma² + Omega_prior)⁻¹ at the pose.
    pub covariance: Matrix3<f64>,
    /// RMS over the LEDs of the distance between detected and predicted pixels, pixels.
    pub residual_rms_px: f64,
    /// Whether the pixels alone fix the pose.
    pub observability: Observability,
    /// Number of LEDs used.
    pub leds_used: usize,
    /// Levenberg-Marquardt iterations taken.
    pub iterations: usize,
}

/// The normal equations at one pose: A = Jᵀ J / sigma² + Omega, g = Jᵀ r / sigma² + Omega e
/// (r = predicted - detected pixels, e = pose - prior mean with the heading wrapped), the
/// cost r·r / sigma² + eᵀ Omega e and the sum of squared pixel residuals.
struct Normal {
    a: Matrix3<f64>,
    g: Vector3<f64>,
    cost: f64,
    sq_px: f64,
}

fn normal_equations(
    camera: &PlanarCamera,
    layout: &LedLayout,
    observations: &[LedObservation],
    prior: Option<(&PlanarPose, &Matrix3<f64>)>,
    sigma_px: f64,
    pose: &PlanarPose,
) -> Option<Normal> {
    let w = 1.0 / (sigma_px * sigma_px);
    let mut n = Normal {
        a: Matrix3::zeros(),
        g: Vector3::zeros(),
        cost: 0.0,
        sq_px: 0.0,
    };
    for o in observations {
        let p = camera.project(pose, &layout.leds_m[o.id])?;
        let r = p.px - nalgebra::Vector2::new(o.u_px, o.v_px);
        n.a += p.jacobian.transpose() * p.jacobian * w;
        n.g += p.jacobian.transpose() * r * w;
        n.sq_px += r.norm_squared();
    }
    n.cost = n.sq_px * w;
    if let Some((mean, omega)) = prior {
        let e = Vector3::new(
            pose.x_m - mean.x_m,
            pose.y_m - mean.y_m,
            wrap_angle(pose.psi_rad - mean.psi_rad),
        );
        n.a += omega;
        n.g += omega * e;
        n.cost += e.dot(&(omega * e));
    }
    n.cost.is_finite().then_some(n)
}

/// The planar pose from 1..=4 identified LEDs: the closed-form start
/// ([`closed_form_pose`]; for one column the pose on its circle nearest the prior,
/// [`ColumnCircle::nearest_to_prior`]), then Levenberg-Marquardt on
///
/// ```text
/// C(s) = sum_i |h_i(s) - z_i|² / sigma² + (s - mu)ᵀ Omega (s - mu)
/// ```
///
/// with s = (x, y, psi), h_i the projection of LED i ([`PlanarCamera::project`]), z_i its
/// detected pixel and (mu, Omega⁻¹) the prior when one is given: the step solves
/// (A + lambda diag(A)) delta = -g (see the normal equations above), lambda shrinking tenfold
/// after a step that lowers C and growing tenfold otherwise. The covariance is A⁻¹ at the
/// result. One column without a prior is [`PlanarError::Unobservable`].
pub fn estimate_pose(
    camera: &PlanarCamera,
    layout: &LedLayout,
    observations: &[LedObservation],
    prior: Option<&PosePrior>,
    options: &RefineOptions,
) -> Result<PlanarEstimate, PlanarError> {
    check_model(camera, layout)?;
    check_observations(observations)?;
    let sigma = options.pixel_sigma_px;
    if !(sigma.is_finite() && sigma > 0.0) {
        return Err(PlanarError::BadSigma(sigma));
    }
    let omega = prior.map(PosePrior::information).transpose()?;
    let prior_terms = prior.zip(omega.as_ref()).map(|(p, o)| (&p.mean, o));
    let ids: Vec<usize> = observations.iter().map(|o| o.id).collect();
    let columns = layout.column_count(&ids);
    let observability = if columns >= 2 {
        Observability::Full
    } else {
        Observability::OneColumn
    };
    let start = match (observability, prior) {
        (Observability::Full, _) => closed_form_pose(camera, layout, observations)
            .or_else(|e| prior.map(|p| p.mean).ok_or(e))?,
        (Observability::OneColumn, Some(p)) => {
            let omega = omega.as_ref().ok_or(PlanarError::BadPriorCovariance)?;
            ColumnCircle::of(camera, layout, observations)
                .map_or(p.mean, |c| c.nearest_to_prior(&p.mean, omega))
        }
        (Observability::OneColumn, None) => return Err(PlanarError::Unobservable { columns }),
    };
    let eval = |pose: &PlanarPose| {
        normal_equations(camera, layout, observations, prior_terms, sigma, pose)
    };
    let mut pose = start;
    let mut current = eval(&pose).ok_or(PlanarError::Diverged)?;
    let mut lambda = 1e-3;
    let mut iterations = 0;
    while iterations < options.max_iterations {
        iterations += 1;
        let damped = current.a + Matrix3::from_diagonal(&current.a.diagonal()) * lambda;
        let Some(delta) = damped.cholesky().map(|c| c.solve(&(-current.g))) else {
            lambda *= 10.0;
            continue;
        };
        let next_pose = PlanarPose::new(
            pose.x_m + delta.x,
            pose.y_m + delta.y,
            wrap_angle(pose.psi_rad + delta.z),
        );
        match eval(&next_pose) {
            Some(next) if next.cost <= current.cost => {
                let gain = current.cost - next.cost;
                pose = next_pose;
                current = next;
                lambda = (lambda / 10.0).max(1e-12);
                let small = delta.fixed_rows::<2>(0).norm() < 1e-13 && delta.z.abs() < 1e-13;
                if small || gain <= 1e-15 * current.cost.max(1e-300) {
                    break;
                }
            }
            _ => {
                lambda *= 10.0;
                if lambda > 1e12 {
                    break;
                }
            }
        }
    }
    let covariance = current
        .a
        .cholesky()
        .map(|c| c.inverse())
        .ok_or(PlanarError::Unobservable { columns })?;
    Ok(PlanarEstimate {
        pose,
        covariance,
        residual_rms_px: (current.sq_px / observations.len() as f64).sqrt(),
        observability,
        leds_used: observations.len(),
        iterations,
    })
}
