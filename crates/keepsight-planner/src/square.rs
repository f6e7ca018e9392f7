//! A real landmark: the whole LED square, not its centre, must stay in the image.
//!
//! At radius r a square of side s subtends about atan(s / (2r)) on each side of its
//! centre, so the centre may use only half_hfov - atan(s / (2r)). Planning with the
//! constant D_eff = half_hfov - atan(s / (2 r_min)) - margin and the inner radius r_min
//! keeps the whole square in view everywhere on the path (r >= r_min there). A small r_min
//! allows tight turns but narrows the cone; [`plan_for_square`] picks the r_min whose plan
//! is shortest.

use serde::{Deserialize, Serialize};

use crate::synthesis::plan;
use crate::types::{Plan, PlanError, PlanInput, Point};

/// Grid points of the scan over r_min before the golden-section refinement.
const SCAN_POINTS: usize = 240;
/// Golden-section steps on the best grid bracket.
const REFINE_STEPS: u32 = 80;
/// Narrowest cone the scan considers, radians (1 deg).
const MIN_D_EFF_RAD: f64 = 0.017_453_292_519_943_295;

/// D_eff = half_hfov - atan(side / (2 r_min)) - margin: a FOV half-angle for the square's
/// centre that keeps the whole square (side `side_m`) in the image at every r >= r_min.
pub fn d_eff_rad(half_hfov_rad: f64, side_m: f64, r_min_m: f64, margin_rad: f64) -> f64 {
    half_hfov_rad - (side_m / (2.0 * r_min_m)).atan() - margin_rad
}

/// What to plan for a square landmark seen by a camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SquareInput {
    /// Start position, metres (landmark at the origin).
    pub start: Point,
    /// Goal position, metres.
    pub goal: Point,
    /// Half the camera's horizontal FOV, radians.
    pub half_hfov_rad: f64,
    /// Side of the square, metres.
    pub side_m: f64,
    /// Extra margin inside the image border, radians.
    pub margin_rad: f64,
    /// Largest zigzag ratio of a boundary arc (see [`PlanInput::zigzag_q`]).
    pub zigzag_q: f64,
}

/// The shortest plan over the inner radius, with the radius and cone it used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SquarePlan {
    /// The chosen inner radius r_min, metres.
    pub r_min_m: f64,
    /// D_eff at that r_min, radians.
    pub d_eff_rad: f64,
    /// The plan for (start, goal, D_eff, r_min).
    pub plan: Plan,
}

/// The plan with D_eff(r_min) and r_min that minimises L* over r_min, from the radius where
/// D_eff is 1 deg up to min(r_start, r_goal): a scan of 240 radii, then a golden-section
/// search on the best one's bracket.
pub fn plan_for_square(input: &SquareInput) -> Result<SquarePlan, PlanError> {
    let usable_rad = input.half_hfov_rad - input.margin_rad - MIN_D_EFF_RAD;
    let r_hi_m = input.start.r_m().min(input.goal.r_m());
    if !(usable_rad > 0.0 && input.side_m >= 0.0) {
        return Err(PlanError::NoHalfAngle {
            taken_deg: (input.margin_rad + MIN_D_EFF_RAD).to_degrees(),
            half_hfov_deg: input.half_hfov_rad.to_degrees(),
        });
    }
    let r_lo_m = input.side_m / (2.0 * usable_rad.tan());
    if r_lo_m.is_nan() || r_lo_m >= r_hi_m {
        return Err(PlanError::NoHalfAngle {
            taken_deg: ((input.side_m / (2.0 * r_hi_m)).atan() + input.margin_rad).to_degrees(),
            half_hfov_deg: input.half_hfov_rad.to_degrees(),
        });
    }
    let at = |r_min_m: f64| -> Result<SquarePlan, PlanError> {
        let d_eff_rad = d_eff_rad(input.half_hfov_rad, input.side_m, r_min_m, input.margin_rad);
        let plan = plan(&PlanInput {
            start: input.start,
            goal: input.goal,
            d_rad: d_eff_rad,
            r_min_m,
            zigzag_q: input.zigzag_q,
        })?;
        Ok(SquarePlan {
            r_min_m,
            d_eff_rad,
            plan,
        })
    };
    let radius =
        |i: usize| (r_lo_m + (r_hi_m - r_lo_m) * i as f64 / (SCAN_POINTS - 1) as f64).min(r_hi_m);
    let mut best = (0, at(radius(0))?);
    for i in 1..SCAN_POINTS {
        let here = at(radius(i))?;
        if here.plan.length_m < best.1.plan.length_m {
            best = (i, here);
        }
    }
    let (i, grid_best) = best;
    let (mut lo, mut hi) = (
        radius(i.saturating_sub(1)),
        radius((i + 1).min(SCAN_POINTS - 1)),
    );
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (at(x1)?.plan.length_m, at(x2)?.plan.length_m);
    for _ in 0..REFINE_STEPS {
        if f1 < f2 {
            (hi, x2, f2) = (x2, x1, f1);
            x1 = hi - g * (hi - lo);
            f1 = at(x1)?.plan.length_m;
        } else {
            (lo, x1, f1) = (x1, x2, f2);
            x2 = lo + g * (hi - lo);
            f2 = at(x2)?.plan.length_m;
        }
    }
    let refined = at(0.5 * (lo + hi))?;
    Ok(if refined.plan.length_m < grid_best.plan.length_m {
        refined
    } else {
        grid_best
    })
}
