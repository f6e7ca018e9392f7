//! LED detection: blobs, the LED square among them, TL/TR/BR/BL order, and an explicit
//! reason when the frame cannot give four trustworthy LED centroids.
//!
//! Tracking: after a good frame, the next search runs only in the bounding box of regions of
//! `roi_half_size_px` around the last four positions; if that does not give a square whose
//! corners each stayed inside their region, the whole frame is searched.

pub mod blobs;
pub mod components;
pub mod moments;
pub mod square;

use crate::camera_model::CvCamera;
use blobs::{Blob, BlobFinder, BlobParams, GrayImage, SpotShape};
use keepsight_config::EstimatorConfig;
use keepsight_msgs::PoseInvalidReason;
use opencv::core::Rect;
use square::{SquareSelection, SquareTolerance, order_corners, select_square, square_residual};

/// Most candidate blobs examined for the square (C(12, 4) = 495 subsets).
pub const MAX_CANDIDATES: usize = 12;

/// Four LED centroids.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LedDetection {
    /// Centroids as detected (distorted pixels), TL, TR, BR, BL.
    pub leds_px: [[f64; 2]; 4],
    /// The same, undistorted (pixels of the ideal pinhole camera).
    pub undistorted_px: [[f64; 2]; 4],
    /// Number of area-gated blobs in the search that produced the result.
    pub blobs_found: u32,
    /// Brightness and shape of each spot, TL, TR, BR, BL.
    pub spots: [SpotShape; 4],
    /// Whether the result came from the tracking regions (not the full frame).
    pub tracked: bool,
}

/// Why detection failed, with the number of blobs seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DetectionFailure {
    /// One of too-few-blobs, too-many-blobs, degenerate-geometry, at-image-border, bad-frame.
    pub reason: PoseInvalidReason,
    /// Number of area-gated blobs in the full-frame search.
    pub blobs_found: u32,
}

/// Detects the four LEDs frame after frame.
#[derive(Debug)]
pub struct LedDetector {
    finder: BlobFinder,
    tolerance: SquareTolerance,
    roi_half_size_px: i32,
    max_pair_flux_ratio: f64,
    last: Option<[[f64; 2]; 4]>,
    blobs: Vec<Blob>,
}

impl LedDetector {
    /// A detector with the thresholds of `config`, checking squares around the horizon row
    /// `horizon_v_px` (undistorted pixels).
    pub fn new(config: &EstimatorConfig, horizon_v_px: f64) -> Self {
        LedDetector {
            finder: BlobFinder::new(BlobParams {
                threshold_dn: config.threshold_dn,
                min_area_px: config.min_blob_area_px,
                max_area_px: config.max_blob_area_px,
                border_margin_px: config.border_margin_px,
            }),
            tolerance: SquareTolerance::around(horizon_v_px),
            roi_half_size_px: config.roi_half_size_px as i32,
            max_pair_flux_ratio: config.max_led_pair_flux_ratio,
            last: None,
            blobs: Vec::new(),
        }
    }

    /// Forgets the last positions, so the next frame is searched in full.
    pub fn reset_tracking(&mut self) {
        self.last = None;
    }

    /// The LED positions the next frame is tracked from (`None`: it is searched in full).
    pub fn tracked_px(&self) -> Option<[[f64; 2]; 4]> {
        self.last
    }

    /// Restores the positions [`LedDetector::tracked_px`] returned.
    pub fn set_tracked_px(&mut self, last: Option<[[f64; 2]; 4]>) {
        self.last = last;
    }

    /// Finds the LEDs in `image`.
    pub fn detect(
        &mut self,
        image: &GrayImage<'_>,
        camera: &CvCamera,
    ) -> Result<LedDetection, DetectionFailure> {
        let result = match self.tracking_region(image) {
            Some(region) => match self.tracked_search(image, camera, region) {
                Ok(mut det) if self.stayed_in_regions(&det.leds_px) => {
                    det.tracked = true;
                    Ok(det)
                }
                _ => self.search(image, camera, full_frame(image)),
            },
            None => self.search(image, camera, full_frame(image)),
        };
        self.last = result.as_ref().ok().map(|d| d.leds_px);
        result
    }

    /// The region of `image` the next frame's tracked search covers (a box around the last
    /// LED positions, `estimator.roi_half_size_px` on each side), if it is tracked.
    pub fn tracking_region(&self, image: &GrayImage<'_>) -> Option<Rect> {
        let last = self.last?;
        let r = self.roi_half_size_px as f64;
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in last {
            x0 = x0.min(p[0] - r);
            y0 = y0.min(p[1] - r);
            x1 = x1.max(p[0] + r);
            y1 = y1.max(p[1] + r);
        }
        let rect = Rect::new(
            x0.floor() as i32,
            y0.floor() as i32,
            (x1 - x0).ceil() as i32 + 1,
            (y1 - y0).ceil() as i32 + 1,
        ) & full_frame(image);
        (rect.width > 0 && rect.height > 0).then_some(rect)
    }

    /// The search of the tracked `region`, which is read once first: the camera has just
    /// written the frame, so its pixels are not in this CPU's caches
    /// ([`GrayImage::touch`]).
    fn tracked_search(
        &mut self,
        image: &GrayImage<'_>,
        camera: &CvCamera,
        region: Rect,
    ) -> Result<LedDetection, DetectionFailure> {
        std::hint::black_box(image.touch(&region));
        self.search(image, camera, region)
    }

    fn stayed_in_regions(&self, leds: &[[f64; 2]; 4]) -> bool {
        let r = self.roi_half_size_px as f64;
        self.last.is_some_and(|last| {
            last.iter()
                .zip(leds)
                .all(|(a, b)| (a[0] - b[0]).abs() <= r && (a[1] - b[1]).abs() <= r)
        })
    }

    fn search(
        &mut self,
        image: &GrayImage<'_>,
        camera: &CvCamera,
        region: Rect,
    ) -> Result<LedDetection, DetectionFailure> {
        let fail = |reason, n: usize| DetectionFailure {
            reason,
            blobs_found: n as u32,
        };
        self.blobs.clear();
        self.finder.find(image, region, &mut self.blobs);
        let n = self.blobs.len();
        let any_at_border = self.blobs.iter().any(|b| b.at_border);
        if n > MAX_CANDIDATES {
            return Err(fail(PoseInvalidReason::TooManyBlobs, n));
        }
        if n < 4 {
            let reason = if any_at_border {
                PoseInvalidReason::AtImageBorder
            } else {
                PoseInvalidReason::TooFewBlobs
            };
            return Err(fail(reason, n));
        }
        let raw: Vec<[f64; 2]> = self.blobs.iter().map(|b| b.centroid_px).collect();
        let und = camera
            .undistort_px(&raw)
            .map_err(|_| fail(PoseInvalidReason::BadFrame, n))?;
        let corners = if n == 4 {
            let quad = [und[0], und[1], und[2], und[3]];
            let order = order_corners(&quad);
            let plausible =
                square_residual(&order.map(|i| quad[i]), &self.tolerance).is_some_and(|r| r <= 1.0);
            if !plausible {
                let reason = if any_at_border {
                    PoseInvalidReason::AtImageBorder
                } else {
                    PoseInvalidReason::DegenerateGeometry
                };
                return Err(fail(reason, n));
            }
            order
        } else {
            match select_square(&und, &self.tolerance) {
                SquareSelection::Unique(c) => c,
                SquareSelection::NotFound if any_at_border => {
                    return Err(fail(PoseInvalidReason::AtImageBorder, n));
                }
                SquareSelection::NotFound | SquareSelection::Ambiguous => {
                    return Err(fail(PoseInvalidReason::TooManyBlobs, n));
                }
            }
        };
        if corners.iter().any(|&i| self.blobs[i].at_border) {
            return Err(fail(PoseInvalidReason::AtImageBorder, n));
        }
        let spots = corners.map(|i| self.blobs[i].shape);
        if !pairs_look_alike(&spots, self.max_pair_flux_ratio) {
            return Err(fail(PoseInvalidReason::TooManyBlobs, n));
        }
        Ok(LedDetection {
            leds_px: corners.map(|i| raw[i]),
            undistorted_px: corners.map(|i| und[i]),
            spots,
            blobs_found: n as u32,
            tracked: false,
        })
    }
}

/// Flux differences within a vertical pair beyond this many standard deviations of their
/// expected noise fail [`pairs_look_alike`] even below the configured ratio.
pub const PAIR_FLUX_SIGMAS: f64 = 5.0;
/// Largest ratio of the spot sizes (long-axis sigma) within a vertical pair.
pub const MAX_PAIR_SIZE_RATIO: f64 = 1.5;

/// Whether the two LEDs of each vertical side (TL/BL, TR/BR) look alike in flux and size.
///
/// The two LEDs of a side are at the same distance and seen at mirrored elevations, so their
/// spots match whatever the LEDs' emission pattern. A blob that merges an LED with another
/// light next to it (a reflection, a lamp on the line of sight) is brighter or longer than its
/// partner, and its centroid is pulled off the LED: a small shift that a 2r* pose turns into
/// centimetres. The window fluxes must agree within `max_flux_ratio` or within
/// [`PAIR_FLUX_SIGMAS`] standard deviations of their noise (the looser of the two), the sizes
/// within [`MAX_PAIR_SIZE_RATIO`].
pub fn pairs_look_alike(spots: &[SpotShape; 4], max_flux_ratio: f64) -> bool {
    [(0, 3), (1, 2)].into_iter().all(|(a, b)| {
        let (sa, sb) = (&spots[a], &spots[b]);
        let (lo, hi) = (sa.flux_dn.min(sb.flux_dn), sa.flux_dn.max(sb.flux_dn));
        let noise = sa.flux_sigma_dn().hypot(sb.flux_sigma_dn());
        let flux_ok =
            lo > 0.0 && (hi / lo <= max_flux_ratio || hi - lo <= PAIR_FLUX_SIGMAS * noise);
        let (ma, mb) = (sa.major_sigma_px(), sb.major_sigma_px());
        let size_ok = ma.max(mb) <= MAX_PAIR_SIZE_RATIO * ma.min(mb);
        flux_ok && size_ok
    })
}

fn full_frame(image: &GrayImage<'_>) -> Rect {
    Rect::new(0, 0, image.width as i32, image.height as i32)
}
