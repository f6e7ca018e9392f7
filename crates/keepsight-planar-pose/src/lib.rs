//! The planar pose of a ground robot from two to four LEDs of the landmark.
//!
//! A level camera at a known height sees LEDs at known world positions. Each detected LED
//! gives a bearing from its column u and an elevation from its row v; with the LED's known
//! height above the camera, the elevation is a ground range. Two LEDs in different columns
//! fix (x, y, psi) in closed form ([`closed_form_pose`]), three or four over-determine it;
//! [`estimate_pose`] refines it by Levenberg-Marquardt on the pixels with an optional
//! Gaussian prior and returns its covariance and [`Observability`]. A single column (two
//! LEDs one above the other, or one LED) leaves a circle of poses: only a prior resolves it.
//! [`identify_leds`] names unlabeled points (row by the sign of the elevation, column by u,
//! the prior's prediction when that is ambiguous). docs/control.md §10, "Fewer than four LEDs:
//! the planar pose model", gives the equations.
//!
//! The crate takes plain numbers (focal lengths, principal point, camera height and forward
//! offset, LED world positions) so that it depends on no other keepsight crate.

pub mod circle;
pub mod closed_form;
pub mod error;
pub mod geometry;
pub mod identify;
pub mod observation;
pub mod refine;

pub use circle::ColumnCircle;
pub use closed_form::closed_form_pose;
pub use error::PlanarError;
pub use geometry::{LED_COUNT, LedLayout, PlanarCamera, PlanarPose, Projection, wrap_angle};
pub use identify::{Identification, IdentifiedBy, IdentifyOptions, identify_leds};
pub use observation::LedObservation;
pub use refine::{Observability, PlanarEstimate, PosePrior, RefineOptions, estimate_pose};
