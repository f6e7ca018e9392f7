//! Which four blobs are the LED square, and in which order.
//!
//! Ordering (docs/control.md §6.2): split by v into the top two
//! and the bottom two, then order each pair by u, giving TL, TR, BR, BL (the IPPE_SQUARE
//! order). This is valid because the square's centre is at camera height, so the camera sits
//! between the LED rows.
//!
//! Plausibility: with an upright camera (no roll or pitch, docs/design.md §3.3), no distortion, a
//! vertical side of the square projects to a vertical segment whose midpoint lies on the
//! horizon row (the image row of the camera height, v = c_y at the goal). So TL and BL share
//! u, TR and BR share u, and both sides are centred on the horizon. These hold for every
//! pose and reject nearly every distractor combination.

/// Index of a corner in TL, TR, BR, BL order.
pub type Corners = [usize; 4];

/// Relative and absolute tolerances of the plausibility test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SquareTolerance {
    /// Row of the horizon (camera height) in undistorted pixels: c_y for a level camera, or
    /// the midline measured in the goal image.
    pub horizon_v_px: f64,
    /// Allowed misalignment of a vertical side / its midpoint, pixels.
    pub abs_px: f64,
    /// Allowed misalignment per pixel of side height.
    pub rel: f64,
}

impl SquareTolerance {
    /// Default tolerances around the horizon row `horizon_v_px`: 1.5 px + 4 % of the side.
    pub fn around(horizon_v_px: f64) -> Self {
        SquareTolerance {
            horizon_v_px,
            abs_px: 1.5,
            rel: 0.04,
        }
    }
}

/// Largest ratio of the two vertical sides (perspective at the widest viewing angle).
const MAX_SIDE_RATIO: f64 = 3.0;
/// Narrowest width relative to the height (cos of the most oblique viewing angle).
const MIN_WIDTH_RATIO: f64 = 0.04;
/// Widest width relative to the height.
const MAX_WIDTH_RATIO: f64 = 1.5;

/// Orders four points TL, TR, BR, BL (returns indices into `pts`).
pub fn order_corners(pts: &[[f64; 2]; 4]) -> Corners {
    let mut by_v = [0, 1, 2, 3];
    by_v.sort_by(|&a, &b| pts[a][1].total_cmp(&pts[b][1]));
    let (mut top, mut bottom) = ([by_v[0], by_v[1]], [by_v[2], by_v[3]]);
    top.sort_by(|&a, &b| pts[a][0].total_cmp(&pts[b][0]));
    bottom.sort_by(|&a, &b| pts[a][0].total_cmp(&pts[b][0]));
    [top[0], top[1], bottom[1], bottom[0]]
}

/// How far an ordered quadrilateral (TL, TR, BR, BL, undistorted pixels) is from the image of
/// the LED square, in units of the tolerance (≤ 1 passes); `None` if it is not even shaped
/// like one (non-positive sides, implausible proportions).
pub fn square_residual(q: &[[f64; 2]; 4], tol: &SquareTolerance) -> Option<f64> {
    let [tl, tr, br, bl] = *q;
    let (h_left, h_right) = (bl[1] - tl[1], br[1] - tr[1]);
    let (w_top, w_bottom) = (tr[0] - tl[0], br[0] - bl[0]);
    if h_left <= 0.0 || h_right <= 0.0 || w_top <= 0.0 || w_bottom <= 0.0 {
        return None;
    }
    let h = 0.5 * (h_left + h_right);
    let w = 0.5 * (w_top + w_bottom);
    if h_left.max(h_right) / h_left.min(h_right) > MAX_SIDE_RATIO
        || !(MIN_WIDTH_RATIO * h..=MAX_WIDTH_RATIO * h).contains(&w)
    {
        return None;
    }
    let allowed = tol.abs_px + tol.rel * h;
    let residuals = [
        (tl[0] - bl[0]).abs(),
        (tr[0] - br[0]).abs(),
        (0.5 * (tl[1] + bl[1]) - tol.horizon_v_px).abs(),
        (0.5 * (tr[1] + br[1]) - tol.horizon_v_px).abs(),
    ];
    Some(residuals.into_iter().fold(0.0, f64::max) / allowed)
}

/// Outcome of looking for the LED square among candidate points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SquareSelection {
    /// Exactly one plausible square: candidate indices in TL, TR, BR, BL order.
    Unique(Corners),
    /// No four candidates form a plausible square.
    NotFound,
    /// More than one set of four candidates forms a plausible square.
    Ambiguous,
}

/// Finds the unique plausible LED square among `pts` (undistorted pixels).
pub fn select_square(pts: &[[f64; 2]], tol: &SquareTolerance) -> SquareSelection {
    let n = pts.len();
    let mut found = None;
    for a in 0..n {
        for b in a + 1..n {
            for c in b + 1..n {
                for d in c + 1..n {
                    let idx = [a, b, c, d];
                    let quad = idx.map(|i| pts[i]);
                    let order = order_corners(&quad);
                    let ordered = order.map(|i| quad[i]);
                    if square_residual(&ordered, tol).is_some_and(|r| r <= 1.0) {
                        if found.is_some() {
                            return SquareSelection::Ambiguous;
                        }
                        found = Some(order.map(|i| idx[i]));
                    }
                }
            }
        }
    }
    found.map_or(SquareSelection::NotFound, SquareSelection::Unique)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An oblique view: right side nearer (taller), both centred on v = 240.
    fn square() -> [[f64; 2]; 4] {
        [
            [300.0, 200.0],
            [380.0, 190.0],
            [380.0, 290.0],
            [300.0, 280.0],
        ]
    }

    #[test]
    fn shuffled_corners_are_ordered_tl_tr_br_bl() {
        let s = square();
        let shuffled = [s[2], s[0], s[3], s[1]];
        let order = order_corners(&shuffled);
        assert_eq!(order.map(|i| shuffled[i]), s);
    }

    #[test]
    fn the_true_square_passes_and_a_moved_corner_fails() {
        let tol = SquareTolerance::around(240.0);
        assert!(square_residual(&square(), &tol).unwrap() < 0.1);
        let mut bent = square();
        bent[1][0] += 8.0; // TR no longer above BR
        assert!(square_residual(&bent, &tol).unwrap() > 1.0);
        let mut flat = square();
        flat[0][1] = 279.0; // side ratio beyond perspective
        assert!(square_residual(&flat, &tol).is_none());
    }

    #[test]
    fn a_distractor_is_rejected_unless_it_mimics_an_led() {
        let tol = SquareTolerance::around(240.0);
        let mut pts = square().to_vec();
        pts.insert(2, [500.0, 120.0]);
        assert_eq!(
            select_square(&pts, &tol),
            SquareSelection::Unique([0, 1, 3, 4])
        );
        // A light exactly where a second square's corner would be: ambiguous.
        let mut twin = square().to_vec();
        twin.push([460.0, 180.0]);
        twin.push([460.0, 300.0]);
        assert_eq!(select_square(&twin, &tol), SquareSelection::Ambiguous);
        assert_eq!(
            select_square(&square()[..3], &tol),
            SquareSelection::NotFound
        );
    }
}
