//! Which LED is which when only some are found: identities for 1..=4 unlabeled points.

use crate::error::PlanarError;
use crate::geometry::{LED_COUNT, LedLayout, PlanarCamera};
use crate::observation::{LedObservation, check_model};
use crate::refine::{Observability, PosePrior, RefineOptions, estimate_pose};
use nalgebra::{DMatrix, DVector};

/// Tolerances of the identification rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifyOptions {
    /// Two points within this many pixels in u may be one column; points of different
    /// columns may be this far out of their u order, pixels.
    pub column_tolerance_px: f64,
    /// An LED above the camera may image this far below the horizon row c_y (and one below
    /// the camera this far above it), pixels.
    pub horizon_tolerance_px: f64,
    /// Pixel noise sigma used to weigh residuals and the prior's prediction, pixels.
    pub pixel_sigma_px: f64,
    /// Without a prior, several fully observable assignments are told apart by their
    /// refined residuals only when the runner-up's chi² exceeds the best's by this much.
    pub min_chi2_gap: f64,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions {
            column_tolerance_px: 3.0,
            horizon_tolerance_px: 3.0,
            pixel_sigma_px: 0.3,
            min_chi2_gap: 25.0,
        }
    }
}

/// How the identities were decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IdentifiedBy {
    /// Only one assignment obeys the row and column rules.
    Geometry,
    /// Several obeyed them; the refined pose of one fit the pixels clearly best.
    Residual,
    /// Several obeyed them; the one nearest the prior's prediction was taken.
    Prior,
}

/// The identities of the points, in the order they were given.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// The points as identified observations, in input order.
    pub observations: Vec<LedObservation>,
    /// How the identities were decided.
    pub by: IdentifiedBy,
    /// Number of assignments that obeyed the row and column rules.
    pub candidates: usize,
}

/// Whether the assignment `ids` (one LED per point) obeys the rules derived from the
/// geometry, for a level camera in front of the landmark:
/// - row: an LED above the camera (dz > 0) images above the horizon row (v < c_y), one
///   below it below (v = c_y - f_y dz / D with depth D > 0), so where the rows straddle the
///   camera the sign of the elevation is the row;
/// - column: two LEDs in one column share u exactly (same D and S), the higher with the
///   smaller v; LEDs of the left column (TL, BL as seen from the front) image left of those
///   of the right column (TR, BR), as the square is not mirrored from its front.
fn consistent(
    camera: &PlanarCamera,
    layout: &LedLayout,
    points: &[[f64; 2]],
    ids: &[usize],
    o: &IdentifyOptions,
) -> bool {
    let left_column = |id: usize| id == 0 || id == 3;
    for (k, (&id, p)) in ids.iter().zip(points).enumerate() {
        let dz = camera.led_height_m(&layout.leds_m[id]);
        if (dz > 0.0 && p[1] > camera.cy_px + o.horizon_tolerance_px)
            || (dz < 0.0 && p[1] < camera.cy_px - o.horizon_tolerance_px)
        {
            return false;
        }
        for (&jd, q) in ids[..k].iter().zip(points) {
            if layout.same_column(id, jd) {
                let higher_first = layout.leds_m[id][2] > layout.leds_m[jd][2];
                let upper_first = p[1] < q[1];
                if (p[0] - q[0]).abs() > o.column_tolerance_px || higher_first != upper_first {
                    return false;
                }
            } else if left_column(id) != left_column(jd) {
                let (lu, ru) = if left_column(id) {
                    (p[0], q[0])
                } else {
                    (q[0], p[0])
                };
                if lu > ru + o.column_tolerance_px {
                    return false;
                }
            }
        }
    }
    true
}

/// Every injective assignment of `n` points to the four LEDs.
fn assignments(n: usize) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = vec![Vec::new()];
    for _ in 0..n {
        let mut next = Vec::new();
        for a in &out {
            for id in (0..LED_COUNT).filter(|id| !a.contains(id)) {
                next.push([a.as_slice(), &[id]].concat());
            }
        }
        out = next;
    }
    out
}

/// Squared Mahalanobis distance between the points and the prior's prediction of LEDs
/// `ids`: r = z - h(mu) stacked over the LEDs, S = J P Jᵀ + sigma² I, d² = rᵀ S⁻¹ r
/// (the nearest prediction, weighed by the prior's uncertainty). Infinite when an LED does
/// not project.
fn prior_distance(
    camera: &PlanarCamera,
    layout: &LedLayout,
    points: &[[f64; 2]],
    ids: &[usize],
    prior: &PosePrior,
    sigma_px: f64,
) -> f64 {
    let n = 2 * ids.len();
    let mut r = DVector::zeros(n);
    let mut j = DMatrix::zeros(n, 3);
    for (k, (&id, p)) in ids.iter().zip(points).enumerate() {
        let Some(pr) = camera.project(&prior.mean, &layout.leds_m[id]) else {
            return f64::INFINITY;
        };
        r[2 * k] = p[0] - pr.px.x;
        r[2 * k + 1] = p[1] - pr.px.y;
        j.view_mut((2 * k, 0), (2, 3)).copy_from(&pr.jacobian);
    }
    let s = &j * prior.covariance * j.transpose() + DMatrix::identity(n, n) * sigma_px.powi(2);
    s.cholesky().map_or(f64::INFINITY, |c| r.dot(&c.solve(&r)))
}

/// Identities for 1..=4 unlabeled undistorted points: every assignment that obeys the row
/// and column rules (see `consistent`); if several do, the one nearest the prior's
/// prediction (smallest `prior_distance`) when a prior is given, otherwise the one whose
/// refined pose fits clearly best when all are fully observable, else
/// [`PlanarError::Ambiguous`].
pub fn identify_leds(
    camera: &PlanarCamera,
    layout: &LedLayout,
    points: &[[f64; 2]],
    prior: Option<&PosePrior>,
    options: &IdentifyOptions,
) -> Result<Identification, PlanarError> {
    check_model(camera, layout)?;
    match points.len() {
        0 => return Err(PlanarError::NoLeds),
        n if n > LED_COUNT => return Err(PlanarError::TooManyPoints(n)),
        _ => {}
    }
    if !points.iter().flatten().all(|v| v.is_finite()) {
        return Err(PlanarError::NotFinite("LED pixel"));
    }
    let candidates: Vec<Vec<usize>> = assignments(points.len())
        .into_iter()
        .filter(|ids| consistent(camera, layout, points, ids, options))
        .collect();
    let observations = |ids: &[usize]| -> Vec<LedObservation> {
        ids.iter()
            .zip(points)
            .map(|(&id, p)| LedObservation::new(id, p[0], p[1]))
            .collect()
    };
    let done = |ids: &[usize], by| Identification {
        observations: observations(ids),
        by,
        candidates: candidates.len(),
    };
    let count = candidates.len();
    match (count, prior) {
        (0, _) => Err(PlanarError::NoConsistentAssignment),
        (1, _) => Ok(done(&candidates[0], IdentifiedBy::Geometry)),
        (_, Some(prior)) => {
            prior
                .covariance
                .cholesky()
                .ok_or(PlanarError::BadPriorCovariance)?;
            let sigma = options.pixel_sigma_px;
            let best = candidates
                .iter()
                .map(|ids| {
                    (
                        prior_distance(camera, layout, points, ids, prior, sigma),
                        ids,
                    )
                })
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .filter(|(d, _)| d.is_finite())
                .ok_or(PlanarError::NoConsistentAssignment)?;
            Ok(done(best.1, IdentifiedBy::Prior))
        }
        (_, None) => {
            let refine = RefineOptions {
                pixel_sigma_px: options.pixel_sigma_px,
                ..RefineOptions::default()
            };
            let mut fits = Vec::with_capacity(count);
            for ids in &candidates {
                match estimate_pose(camera, layout, &observations(ids), None, &refine) {
                    Ok(e) if e.observability == Observability::Full => {
                        let chi2 = e.residual_rms_px.powi(2) * ids.len() as f64
                            / options.pixel_sigma_px.powi(2);
                        fits.push((chi2, ids));
                    }
                    Ok(_) | Err(PlanarError::Unobservable { .. }) => {
                        return Err(PlanarError::Ambiguous { candidates: count });
                    }
                    Err(_) => {}
                }
            }
            fits.sort_by(|a, b| a.0.total_cmp(&b.0));
            match fits.as_slice() {
                [(_, ids)] => Ok(done(ids, IdentifiedBy::Residual)),
                [(best, ids), (second, _), ..] if second - best > options.min_chi2_gap => {
                    Ok(done(ids, IdentifiedBy::Residual))
                }
                [] => Err(PlanarError::NoConsistentAssignment),
                _ => Err(PlanarError::Ambiguous { candidates: count }),
            }
        }
    }
}
