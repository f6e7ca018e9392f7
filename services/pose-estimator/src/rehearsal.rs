//! Rehearsals: the per-frame path run without effects shortly before a frame is due.
//!
//! On a machine whose CPUs sleep between frames (a VM's vCPUs are descheduled, a laptop's
//! cores drop into deep idle), the first frame after a frame period of idling runs on cold
//! caches: detection + pose takes several times its hot cost. When the camera announces a
//! frame ([`keepsight_ipc::REHEARSAL_EVENT`], `camera.rehearsal_lead_ms` before its capture),
//! the estimator runs the tracked estimate on a copy of the last frame's tracked region, and
//! the real frame then finds the code and data warm.

use crate::estimator::PoseEstimator;
use keepsight_msgs::{FrameHeader, PoseEstimate};

/// The part of the last frame that the next tracked search reads, at its place in an image
/// of the frame's size (the rest of the image is never written or read).
#[derive(Debug, Default)]
pub struct RehearsalFrame {
    pixels: Vec<u8>,
    header: FrameHeader,
    kept: bool,
}

impl PoseEstimator {
    /// Keeps the region of `pixels` that the next frame's tracked search covers, for
    /// [`PoseEstimator::rehearse`]. Call it after estimating from `pixels` (off the frame's
    /// path: it copies the region, typically a few kB). Keeps nothing when the next frame is
    /// searched in full (no track) or the frame is not one the estimator reads.
    pub fn keep_for_rehearsal(&mut self, pixels: &[u8], header: &FrameHeader) {
        let Some(image) = self.check_frame(pixels, header) else {
            self.rehearsal.kept = false;
            return;
        };
        let Some(region) = self.detector.tracking_region(&image) else {
            self.rehearsal.kept = false;
            return;
        };
        let kept = &mut self.rehearsal;
        if kept.pixels.len() != pixels.len() {
            kept.pixels = vec![0; pixels.len()];
        }
        let stride = header.stride_bytes as usize;
        let (x, w) = (region.x as usize, region.width as usize);
        for y in region.y as usize..(region.y + region.height) as usize {
            let row = y * stride + x..y * stride + x + w;
            kept.pixels[row.clone()].copy_from_slice(&pixels[row]);
        }
        kept.header = *header;
        kept.kept = true;
    }

    /// Runs the estimate on the region [`PoseEstimator::keep_for_rehearsal`] kept and then
    /// restores every state the estimate changed (the track, the last detection, the
    /// filter), so that the estimates of later frames are exactly those of an estimator
    /// that never rehearsed. Returns the rehearsal's estimate (thrown away by the service;
    /// tests check that it took the whole path), or `None` when nothing was kept.
    pub fn rehearse(&mut self) -> Option<PoseEstimate> {
        if !self.rehearsal.kept {
            return None;
        }
        let frame = std::mem::take(&mut self.rehearsal);
        let tracked = self.detector.tracked_px();
        let detection = self.last_detection;
        let ekf = self.ekf.clone();
        let estimate = self.estimate(&frame.pixels, &frame.header);
        self.detector.set_tracked_px(tracked);
        self.last_detection = detection;
        self.ekf = ekf;
        self.rehearsal = frame;
        Some(estimate)
    }
}
