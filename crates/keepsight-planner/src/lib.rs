//! Shortest paths for a unicycle whose camera must keep a landmark in view
//! (docs/control.md, "Shortest paths that keep the landmark in view").
//!
//! Landmark at the origin, FOV half-angle D for the landmark's centre. A path is feasible
//! iff at every point its tangent line makes at most D with the line to the landmark;
//! rotation in place and reversal (a cusp) cost nothing. In log-polar coordinates
//! (rho = ln r, theta) that is the fixed cone |d theta| <= tan D |d rho|, and the length is
//! the integral of e^rho |dz|, so everything scales about the landmark.
//!
//! The shortest paths are words in S (straight segments), T (logarithmic spirals with the
//! landmark at the FOV edge), * (cusps) and A (the arc along an inner radius r_min, the
//! infimum of zigzags): S, ST/TS, T*T, ST*T, T*TS, ST*TS, `[S]T*A*T[S]`, or "through" the
//! landmark. The structure is that of Bhattacharya, Murrieta-Cid & Hutchinson, IEEE T-RO
//! 23(1) 2007 and Salaris, Fontanelli, Pallottino & Bicchi, IEEE T-RO 26(2) 2010; each case
//! here is a closed form with one bisection. Pure f64 math, no dependency on the rest of
//! keepsight.
//!
//! [`ShortestPathTracker`] drives such a path from image features (docs/control.md §9): it
//! replans from the measured (r, theta) every control period and servos the landmark's
//! image bearing onto the bearing of the current segment.
//!
//! ```
//! use keepsight_planner::{PlanInput, Point, plan, sample_path};
//!
//! // Goal 1.2 m in front of the landmark, start 2 m away and 60 deg round, D = 25 deg.
//! let start = Point::from_polar(2.0, std::f64::consts::FRAC_PI_3);
//! let input = PlanInput::new(start, Point::new(1.2, 0.0), 25f64.to_radians(), 0.0);
//! let p = plan(&input)?;
//! assert_eq!(p.word, "T*T"); // in on one spiral, a cusp at r_m = 0.504 m, out on the other
//! assert!((p.length_m - 2.4185).abs() < 1e-4);
//! let points = sample_path(&p, 0.05)?; // every 5 cm, for drawing
//! assert!(points.len() as f64 > 2.4185 / 0.05);
//! # Ok::<(), keepsight_planner::PlanError>(())
//! ```

mod build;
pub mod primitives;
mod sample;
mod square;
mod synthesis;
mod tracking;
mod types;

pub use sample::{PathSample, sample_path};
pub use square::{SquareInput, SquarePlan, d_eff_rad, plan_for_square};
pub use synthesis::{THROUGH, plan, plan_alternatives};
pub use tracking::{
    ShortestPathTracker, TrackerCommand, TrackerError, TrackerGoal, TrackerMeasurement,
    TrackerParams, TrackerPhase,
};
pub use types::{DEFAULT_ZIGZAG_Q, Piece, Plan, PlanError, PlanInput, Point, zigzag_factor};
