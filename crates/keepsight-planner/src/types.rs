//! The planner's inputs, its answer and its errors.

use serde::{Deserialize, Serialize};

/// A planar position in metres, landmark at the origin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x, metres.
    pub x_m: f64,
    /// y, metres.
    pub y_m: f64,
}

impl Point {
    /// The point (x, y), metres.
    pub fn new(x_m: f64, y_m: f64) -> Self {
        Self { x_m, y_m }
    }

    /// The point at radius `r_m` and polar angle `theta_rad` (counter-clockwise from x).
    pub fn from_polar(r_m: f64, theta_rad: f64) -> Self {
        Self::new(r_m * theta_rad.cos(), r_m * theta_rad.sin())
    }

    /// Distance from the landmark, metres.
    pub fn r_m(&self) -> f64 {
        self.x_m.hypot(self.y_m)
    }

    /// Polar angle, radians in (-pi, pi].
    pub fn theta_rad(&self) -> f64 {
        self.y_m.atan2(self.x_m)
    }
}

/// Zigzag ratio used by [`PlanInput::new`]: the boundary arc at r_min is realised by
/// zigzags between r_min and at most 1.15 r_min (length factor (q - 1) / ln q = 1.073).
pub const DEFAULT_ZIGZAG_Q: f64 = 1.15;

/// What to plan: start and goal relative to the landmark, the FOV half-angle the landmark's
/// centre must stay within, and the inner radius the path may not cross.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlanInput {
    /// Start position, metres.
    pub start: Point,
    /// Goal position, metres.
    pub goal: Point,
    /// FOV half-angle D, radians in (0, pi/2): at every point the path's tangent line makes
    /// at most D with the line to the landmark.
    pub d_rad: f64,
    /// Inner radius r_min, metres (0 = none): the path stays at r >= r_min.
    pub r_min_m: f64,
    /// Largest zigzag ratio q > 1 realising an arc along r = r_min (see [`Piece::BoundaryArc`]).
    pub zigzag_q: f64,
}

impl PlanInput {
    /// An input with the default zigzag ratio [`DEFAULT_ZIGZAG_Q`].
    pub fn new(start: Point, goal: Point, d_rad: f64, r_min_m: f64) -> Self {
        Self {
            start,
            goal,
            d_rad,
            r_min_m,
            zigzag_q: DEFAULT_ZIGZAG_Q,
        }
    }
}

/// One piece of a planned path, in the order driven.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Piece {
    /// S: a straight segment on a line at distance `d_m` from the landmark.
    Straight {
        /// First point.
        from: Point,
        /// Last point.
        to: Point,
        /// Distance of the segment's line from the landmark, metres.
        d_m: f64,
    },
    /// T: a logarithmic spiral with the landmark exactly at the FOV edge,
    /// r(theta) = r0 exp(sign (theta - theta0) / tan D), from radius `r0_m` to `r_end_m`.
    Spiral {
        /// Radius where the piece starts, metres.
        r0_m: f64,
        /// Polar angle where the piece starts, radians.
        theta0_rad: f64,
        /// +1: r grows counter-clockwise; -1: r grows clockwise.
        sign: f64,
        /// Radius where the piece ends, metres.
        r_end_m: f64,
    },
    /// *: stop, rotate in place (by about 2D) and reverse. Costs no length.
    Cusp {
        /// Where, metres.
        at: Point,
    },
    /// A: the arc along r = r_min from `theta_from_rad` to `theta_to_rad`, whose infimum
    /// costs r_min / sin D per radian; it is realised by zigzags of T pieces between r_min
    /// and `zigzag_q` r_min (length factor (q - 1) / ln q), with a cusp at each turn.
    BoundaryArc {
        /// Radius of the arc, metres.
        r_min_m: f64,
        /// Polar angle where it starts, radians.
        theta_from_rad: f64,
        /// Polar angle where it ends, radians.
        theta_to_rad: f64,
        /// Ratio of the zigzags' outer to inner radius actually used (<= the input's).
        zigzag_q: f64,
        /// Number of zigzags (out and back).
        zigzags: u32,
    },
}

impl Piece {
    /// The letter of this piece in a plan's word: S, T, * or A.
    pub fn letter(&self) -> char {
        match self {
            Piece::Straight { .. } => 'S',
            Piece::Spiral { .. } => 'T',
            Piece::Cusp { .. } => '*',
            Piece::BoundaryArc { .. } => 'A',
        }
    }

    /// Length driven on this piece, metres, for FOV half-angle `d_rad`: |Delta r| / cos D
    /// for a T, the chord for an S, (q - 1) / ln q times r_min |Delta theta| / sin D for A.
    pub fn length_m(&self, d_rad: f64) -> f64 {
        match *self {
            Piece::Straight { from, to, .. } => (to.x_m - from.x_m).hypot(to.y_m - from.y_m),
            Piece::Spiral { r0_m, r_end_m, .. } => (r_end_m - r0_m).abs() / d_rad.cos(),
            Piece::Cusp { .. } => 0.0,
            Piece::BoundaryArc {
                r_min_m,
                theta_from_rad,
                theta_to_rad,
                zigzag_q,
                ..
            } => {
                zigzag_factor(zigzag_q) * r_min_m * (theta_to_rad - theta_from_rad).abs()
                    / d_rad.sin()
            }
        }
    }
}

/// The length factor (q - 1) / ln q of zigzags between r and q r against the arc's
/// infimum r / sin D per radian (1 in the limit q -> 1).
pub fn zigzag_factor(q: f64) -> f64 {
    let l = q.ln();
    if l < 1e-9 {
        1.0 + l / 2.0
    } else {
        (q - 1.0) / l
    }
}

/// The shortest feasible path found by [`crate::plan`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// L*: the infimum of the feasible paths' lengths, metres. Attained unless the word has
    /// an arc A (zigzags approach it) or is "through".
    pub length_m: f64,
    /// Length of [`Plan::pieces`] as driven (zigzags included), metres: >= `length_m`.
    pub driven_length_m: f64,
    /// The pieces' letters in order ("S", "ST", "T*T", "ST*TS", "T*A*T", ...), "through"
    /// when the infimum r_start + r_goal is a path through the landmark, "" when the start
    /// is the goal.
    pub word: String,
    /// Where the path starts, metres.
    pub start: Point,
    /// Where it ends, metres.
    pub goal: Point,
    /// +1 if the path turns counter-clockwise about the landmark, -1 clockwise.
    pub winding: f64,
    /// Polar angle covered about the landmark, radians (>= 0, in the winding's direction).
    pub angle_rad: f64,
    /// Radius of the cusp, metres (None without one).
    pub r_cusp_m: Option<f64>,
    /// The FOV half-angle planned with, radians.
    pub d_rad: f64,
    /// The inner radius planned with, metres.
    pub r_min_m: f64,
    /// The pieces, in the order driven; consecutive pieces join.
    pub pieces: Vec<Piece>,
}

/// Why no plan was made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A coordinate or parameter is NaN or infinite.
    #[error("{0} is not a finite number")]
    NotFinite(&'static str),
    /// The FOV half-angle is outside (0, pi/2).
    #[error("the FOV half-angle {0} rad is not in (0, pi/2)")]
    HalfAngle(f64),
    /// The inner radius is negative.
    #[error("the inner radius {0} m is negative")]
    InnerRadius(f64),
    /// The start or the goal is at the landmark or inside r_min.
    #[error("the {which} is {r_m} m from the landmark, inside the inner radius {r_min_m} m")]
    InsideInnerRadius {
        /// "start" or "goal".
        which: &'static str,
        /// Its distance from the landmark, metres.
        r_m: f64,
        /// The inner radius, metres.
        r_min_m: f64,
    },
    /// The zigzag ratio is not above 1.
    #[error("the zigzag ratio {0} is not above 1")]
    ZigzagRatio(f64),
    /// The sampling step is not positive, or would give more than 10^7 samples.
    #[error("the sampling step {step_m} m does not fit a path of {length_m} m")]
    SampleStep {
        /// The step asked for, metres.
        step_m: f64,
        /// The path's driven length, metres.
        length_m: f64,
    },
    /// No candidate had a finite length (only with extreme inputs).
    #[error("no path found (the inputs are too extreme for f64)")]
    NoPath,
    /// The usable FOV half-angle for a real landmark is not positive.
    #[error(
        "no usable FOV half-angle: the landmark's half-width alone takes {taken_deg:.2} deg of {half_hfov_deg:.2} deg"
    )]
    NoHalfAngle {
        /// What the landmark's size and the margin take, degrees.
        taken_deg: f64,
        /// The camera's half horizontal FOV, degrees.
        half_hfov_deg: f64,
    },
}
