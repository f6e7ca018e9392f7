//! Why a planar pose or an LED identification could not be computed.

use thiserror::Error;

/// Errors of the planar pose model.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlanarError {
    /// No LED was given.
    #[error("no LED observation")]
    NoLeds,
    /// More points than the landmark has LEDs.
    #[error("{0} points given, the landmark has 4 LEDs")]
    TooManyPoints(usize),
    /// An LED identity outside 0..4.
    #[error("LED identity {0} is not one of 0..4 (TL, TR, BR, BL)")]
    BadIdentity(usize),
    /// The same LED identity twice.
    #[error("LED identity {0} given twice")]
    DuplicateIdentity(usize),
    /// A pixel coordinate, a camera or layout value, or a prior is not finite.
    #[error("non-finite input: {0}")]
    NotFinite(&'static str),
    /// The pixel noise sigma is not positive.
    #[error("pixel noise sigma must be positive, got {0}")]
    BadSigma(f64),
    /// The prior covariance is not symmetric positive definite.
    #[error("prior covariance is not symmetric positive definite")]
    BadPriorCovariance,
    /// The LEDs lie in fewer than two columns (one column, or one LED) and no prior was
    /// given: a circle of poses fits them.
    #[error("LEDs in {columns} column(s) leave the pose unobservable without a prior")]
    Unobservable {
        /// Number of distinct LED columns observed.
        columns: usize,
    },
    /// An LED's row puts it behind the camera or at the horizon, so it gives no range.
    #[error("LED {0} gives no ground range (its pixel row is on the wrong side of the horizon)")]
    NoRange(usize),
    /// The refinement ended on a non-finite cost or a pose where an LED is behind the camera.
    #[error("refinement failed: no pose puts every LED in front of the camera")]
    Diverged,
    /// Several identity assignments fit the points equally well and no prior was given.
    #[error("{candidates} LED identity assignments fit; a prior pose is needed")]
    Ambiguous {
        /// Number of assignments still possible.
        candidates: usize,
    },
    /// No identity assignment is consistent with the geometry.
    #[error("no LED identity assignment is consistent with the landmark geometry")]
    NoConsistentAssignment,
}
