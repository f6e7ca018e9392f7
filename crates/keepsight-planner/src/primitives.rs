//! Closed forms of the primitives (docs/control.md, "Shortest paths that keep the landmark
//! in view"). D is the FOV half-angle, k = tan D; radii in metres, angles in radians.
//!
//! Every function here is for a point landmark at the origin and is scale invariant: the
//! angles depend only on ratios of radii, the lengths scale with them.

use std::f64::consts::FRAC_PI_2;

/// Bisection steps: enough to reach the resolution of an f64 on any bracket.
const BISECTION_STEPS: u32 = 200;

/// T between radii a and b: the angle covered, k |ln(b / a)|.
pub fn spiral_angle_rad(a_m: f64, b_m: f64, d_rad: f64) -> f64 {
    d_rad.tan() * (b_m / a_m).ln().abs()
}

/// T between radii a and b: the length, |b - a| / cos D.
pub fn spiral_length_m(a_m: f64, b_m: f64, d_rad: f64) -> f64 {
    (b_m - a_m).abs() / d_rad.cos()
}

/// S on a line at distance d from radius a to radius b (d <= a <= b, not crossing the
/// foot of the perpendicular): the angle covered, acos(d / b) - acos(d / a).
pub fn straight_angle_rad(dist_m: f64, a_m: f64, b_m: f64) -> f64 {
    acos_clamped(dist_m / b_m) - acos_clamped(dist_m / a_m)
}

/// S on a line at distance d from radius a to radius b: the length,
/// sqrt(b^2 - d^2) - sqrt(a^2 - d^2).
pub fn straight_length_m(dist_m: f64, a_m: f64, b_m: f64) -> f64 {
    leg(b_m, dist_m) - leg(a_m, dist_m)
}

/// Where a monotone piece with line distance d changes from S (outside) to T (inside):
/// r_j = d / sin D, the radius at which the line makes the angle D with the radial line.
pub fn monotone_join_m(dist_m: f64, d_rad: f64) -> f64 {
    dist_m / d_rad.sin()
}

/// Monotone piece from the inner radius a to the outer radius b with line distance d
/// (0 <= d <= b sin D): the angle covered. Pure T if r_j >= b, pure S if r_j <= a, else
/// k ln(r_j / a) + acos(d / b) - (pi/2 - D). Rises monotonically with d from 0 to k ln(b/a).
pub fn monotone_angle_rad(a_m: f64, b_m: f64, dist_m: f64, d_rad: f64) -> f64 {
    let r_j = monotone_join_m(dist_m, d_rad);
    if r_j >= b_m {
        spiral_angle_rad(a_m, b_m, d_rad)
    } else if r_j <= a_m {
        straight_angle_rad(dist_m, a_m, b_m)
    } else {
        spiral_angle_rad(a_m, r_j, d_rad) + acos_clamped(dist_m / b_m) - (FRAC_PI_2 - d_rad)
    }
}

/// Monotone piece a -> b with line distance d: the length,
/// (r_j - a) / cos D + sqrt(b^2 - d^2) - sqrt(r_j^2 - d^2) between the pure cases.
pub fn monotone_length_m(a_m: f64, b_m: f64, dist_m: f64, d_rad: f64) -> f64 {
    let r_j = monotone_join_m(dist_m, d_rad);
    if r_j >= b_m {
        spiral_length_m(a_m, b_m, d_rad)
    } else if r_j <= a_m {
        straight_length_m(dist_m, a_m, b_m)
    } else {
        spiral_length_m(a_m, r_j, d_rad) + straight_length_m(dist_m, r_j, b_m)
    }
}

/// The line distance d of the monotone piece a -> b covering `angle_rad`, by bisection on
/// d in [0, b sin D]; None unless 0 <= angle <= k ln(b / a).
pub fn monotone_distance_m(a_m: f64, b_m: f64, angle_rad: f64, d_rad: f64) -> Option<f64> {
    let max = spiral_angle_rad(a_m, b_m, d_rad);
    if !(0.0..=max * (1.0 + 1e-12) + 1e-15).contains(&angle_rad) {
        return None;
    }
    let (mut lo, mut hi) = (0.0, b_m * d_rad.sin());
    for _ in 0..BISECTION_STEPS {
        let mid = 0.5 * (lo + hi);
        if monotone_angle_rad(a_m, b_m, mid, d_rad) < angle_rad {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Where a cusp half from r_m changes from T (inside) to S (outside): r_m / sin^2 D.
pub fn cusp_join_m(r_cusp_m: f64, d_rad: f64) -> f64 {
    r_cusp_m / d_rad.sin().powi(2)
}

/// Half of a cusp path, from the cusp at r_m out to R: the angle covered. k ln(R / r_m) if
/// R <= r_m / sin^2 D, else 2k ln(1 / sin D) + acos(r_m / (R sin D)) - (pi/2 - D).
pub fn cusp_half_angle_rad(r_cusp_m: f64, r_m: f64, d_rad: f64) -> f64 {
    let r_j = cusp_join_m(r_cusp_m, d_rad);
    if r_m <= r_j {
        spiral_angle_rad(r_cusp_m, r_m, d_rad)
    } else {
        spiral_angle_rad(r_cusp_m, r_j, d_rad) + acos_clamped(r_cusp_m / (r_m * d_rad.sin()))
            - (FRAC_PI_2 - d_rad)
    }
}

/// Half of a cusp path from r_m out to R: the length, (R - r_m) / cos D on the pure T, else
/// (r_m / sin^2 D - r_m) / cos D + sqrt(R^2 - r_m^2 / sin^2 D) - (r_m / sin^2 D) cos D.
pub fn cusp_half_length_m(r_cusp_m: f64, r_m: f64, d_rad: f64) -> f64 {
    let r_j = cusp_join_m(r_cusp_m, d_rad);
    if r_m <= r_j {
        spiral_length_m(r_cusp_m, r_m, d_rad)
    } else {
        spiral_length_m(r_cusp_m, r_j, d_rad) + straight_length_m(r_cusp_m / d_rad.sin(), r_j, r_m)
    }
}

/// Angle of the whole cusp path P -> r_m -> G: the two halves' sum, falling monotonically
/// with r_m on (0, min(r_P, r_G)].
pub fn cusp_angle_rad(r_cusp_m: f64, r_start_m: f64, r_goal_m: f64, d_rad: f64) -> f64 {
    cusp_half_angle_rad(r_cusp_m, r_start_m, d_rad) + cusp_half_angle_rad(r_cusp_m, r_goal_m, d_rad)
}

/// Length of the whole cusp path P -> r_m -> G.
pub fn cusp_length_m(r_cusp_m: f64, r_start_m: f64, r_goal_m: f64, d_rad: f64) -> f64 {
    cusp_half_length_m(r_cusp_m, r_start_m, d_rad) + cusp_half_length_m(r_cusp_m, r_goal_m, d_rad)
}

/// The cusp radius r_m in [lo, min(r_P, r_G)] whose path covers `angle_rad`, by bisection;
/// None if the angle is outside what that range covers. A `lo_m` below 1e-12 min(r_P, r_G)
/// counts as that (the angle there is Theta(D) to 1e-11).
pub fn cusp_radius_m(
    angle_rad: f64,
    r_start_m: f64,
    r_goal_m: f64,
    lo_m: f64,
    d_rad: f64,
) -> Option<f64> {
    let top = r_start_m.min(r_goal_m);
    let lo_m = lo_m.max(top * 1e-12);
    let f = |r| cusp_angle_rad(r, r_start_m, r_goal_m, d_rad);
    if lo_m > top || angle_rad < f(top) || angle_rad > f(lo_m) {
        return None;
    }
    let (mut lo, mut hi) = (lo_m, top);
    for _ in 0..BISECTION_STEPS {
        let mid = 0.5 * (lo + hi);
        if f(mid) > angle_rad {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Theta(D) = 4 tan D ln(1 / sin D) + 2D: the cusp path's angle as r_m -> 0. From
/// |Delta theta| >= Theta(D) on no path with r > 0 exists and the infimum r_P + r_G goes
/// through the landmark. Theta(25 deg) = 2.479 rad, Theta(30 deg) = 2.648 rad.
pub fn through_angle_rad(d_rad: f64) -> f64 {
    4.0 * d_rad.tan() * (1.0 / d_rad.sin()).ln() + 2.0 * d_rad
}

/// Infimum cost of an arc along r = r_min: r_min / sin D per radian (zigzags between
/// r_min and q r_min approach it, at (q - 1) / ln q times it).
pub fn boundary_arc_length_m(r_min_m: f64, angle_rad: f64, d_rad: f64) -> f64 {
    r_min_m * angle_rad.abs() / d_rad.sin()
}

fn acos_clamped(x: f64) -> f64 {
    x.clamp(-1.0, 1.0).acos()
}

fn leg(hyp: f64, side: f64) -> f64 {
    (hyp * hyp - side * side).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    const D: f64 = 0.5; // rad

    #[test]
    fn monotone_angle_is_continuous_and_spans_zero_to_the_pure_spiral() {
        let (a, b) = (0.7, 2.3);
        assert!(monotone_angle_rad(a, b, 0.0, D).abs() < 1e-15);
        let top = monotone_angle_rad(a, b, b * D.sin(), D);
        assert!((top - spiral_angle_rad(a, b, D)).abs() < 1e-12);
        let mut last = -1.0;
        for i in 0..=1000 {
            let d = b * D.sin() * i as f64 / 1000.0;
            let angle = monotone_angle_rad(a, b, d, D);
            assert!(angle >= last - 1e-13, "not monotone at d = {d}");
            last = angle;
        }
        // Continuous across both joins (r_j = a and r_j = b).
        for join in [a, b] {
            let d = join * D.sin();
            let below = monotone_angle_rad(a, b, d * (1.0 - 1e-9), D);
            let above = monotone_angle_rad(a, b, d * (1.0 + 1e-9), D);
            assert!((below - above).abs() < 1e-7, "jump at r_j = {join}");
            let lb = monotone_length_m(a, b, d * (1.0 - 1e-9), D);
            let la = monotone_length_m(a, b, d * (1.0 + 1e-9), D);
            assert!((lb - la).abs() < 1e-7, "length jump at r_j = {join}");
        }
    }

    #[test]
    fn cusp_angle_falls_with_the_cusp_radius_towards_theta() {
        let (p, g) = (2.0, 1.2);
        let mut last = f64::INFINITY;
        for i in 1..=1000 {
            let rm = g * i as f64 / 1000.0;
            let angle = cusp_angle_rad(rm, p, g, D);
            assert!(angle <= last + 1e-13, "not falling at r_m = {rm}");
            last = angle;
        }
        let near_zero = cusp_angle_rad(1e-12, p, g, D);
        assert!((near_zero - through_angle_rad(D)).abs() < 1e-5);
        assert!((cusp_length_m(1e-12, p, g, D) - (p + g)).abs() < 1e-9);
    }

    #[test]
    fn bisections_invert_their_angles() {
        let (a, b) = (0.9, 3.1);
        let want = 0.6 * spiral_angle_rad(a, b, D);
        let d = monotone_distance_m(a, b, want, D).expect("in range");
        assert!((monotone_angle_rad(a, b, d, D) - want).abs() < 1e-12);
        assert!(monotone_distance_m(a, b, 1.01 * spiral_angle_rad(a, b, D), D).is_none());
        let rm = cusp_radius_m(2.0, 3.1, 0.9, 0.0, D).expect("in range");
        assert!((cusp_angle_rad(rm, 3.1, 0.9, D) - 2.0).abs() < 1e-12);
        assert!(cusp_radius_m(through_angle_rad(D) + 0.01, 3.1, 0.9, 0.0, D).is_none());
    }

    #[test]
    fn theta_matches_the_reference_values() {
        assert!((through_angle_rad(25f64.to_radians()) - 2.479).abs() < 5e-4);
        assert!((through_angle_rad(30f64.to_radians()) - 2.648).abs() < 5e-4);
    }
}
