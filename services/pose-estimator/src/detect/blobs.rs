//! Bright-blob extraction in a region of a Gray8 frame: threshold above the region's
//! background, 8-connected components with area gating, then an intensity-weighted,
//! background-subtracted centroid in a window grown by [`WINDOW_GROW_PX`] around each
//! component (docs/control.md §6.1).

use super::components::{Component, ComponentFinder, bright_from};
use super::moments::WindowMoments;
use core::ffi::c_void;
use opencv::boxed_ref::BoxedRef;
use opencv::core::{CV_8UC1, Mat, Rect};

/// Pixels added on each side of a component's bounding box for its centroid window.
pub const WINDOW_GROW_PX: i32 = 3;

/// A borrowed Gray8 image: `height` rows of `width` bytes, `stride` bytes apart.
#[derive(Debug, Clone, Copy)]
pub struct GrayImage<'a> {
    /// Pixel bytes (at least `stride * (height - 1) + width`).
    pub data: &'a [u8],
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Row stride, bytes.
    pub stride: u32,
}

impl<'a> GrayImage<'a> {
    /// A view over `data`, or `None` if it is too short for the given size and stride.
    pub fn new(data: &'a [u8], width: u32, height: u32, stride: u32) -> Option<Self> {
        let needed = (height as usize).checked_sub(1)? * stride as usize + width as usize;
        (stride >= width && width > 0 && data.len() >= needed).then_some(GrayImage {
            data,
            width,
            height,
            stride,
        })
    }

    /// An OpenCV `Mat` header over the pixels (no copy).
    pub fn mat(&self) -> opencv::Result<BoxedRef<'a, Mat>> {
        // SAFETY: `new` checked that `data` holds `height` rows of `width` bytes `stride`
        // apart; the Mat is read-only (BoxedRef) and borrows `data` for 'a.
        let m = unsafe {
            Mat::new_rows_cols_with_data_unsafe(
                self.height as i32,
                self.width as i32,
                CV_8UC1,
                self.data.as_ptr().cast::<c_void>().cast_mut(),
                self.stride as usize,
            )
        }?;
        Ok(BoxedRef::from(m))
    }

    /// Reads one byte of every 64-byte cache line of `region` and returns their wrapping
    /// sum. The reads are independent, so the CPU keeps many cache misses in flight: a
    /// region not in the caches (a frame another process has just written) comes in at a
    /// fraction of what the detection's own scans would wait for it.
    pub fn touch(&self, region: &Rect) -> u8 {
        const LINE: usize = 64;
        let mut sum = 0u8;
        let (x0, x1) = (region.x as usize, (region.x + region.width) as usize);
        for y in region.y as usize..(region.y + region.height) as usize {
            let start = y * self.stride as usize;
            let row = &self.data[start + x0..start + x1];
            for &p in row.iter().step_by(LINE) {
                sum = sum.wrapping_add(p);
            }
            sum = sum.wrapping_add(row[row.len() - 1]);
        }
        sum
    }

    /// Background level and noise of `region`: the median of its pixels and 1.4826 x their
    /// median absolute deviation (the standard deviation for Gaussian noise), sampled on a
    /// grid of at most [`MAX_BACKGROUND_SAMPLES`] points.
    pub fn background_dn(&self, region: &Rect) -> (f64, f64) {
        let area = (region.width as usize * region.height as usize).max(1);
        let step = ((area as f64 / MAX_BACKGROUND_SAMPLES).sqrt().ceil() as usize).max(1);
        // Four histograms, filled in turn, so consecutive increments do not wait on each
        // other when neighbouring pixels share a value; summed afterwards.
        let mut lanes = [[0u32; 256]; 4];
        let (x0, x1) = (region.x as usize, (region.x + region.width) as usize);
        for y in (region.y as usize..(region.y + region.height) as usize).step_by(step) {
            let start = y * self.stride as usize;
            let row = &self.data[start + x0..start + x1];
            if step == 1 {
                let mut quads = row.chunks_exact(4);
                for q in &mut quads {
                    for (lane, &p) in lanes.iter_mut().zip(q) {
                        lane[p as usize] += 1;
                    }
                }
                for &p in quads.remainder() {
                    lanes[0][p as usize] += 1;
                }
            } else {
                for (k, &p) in row.iter().step_by(step).enumerate() {
                    lanes[k & 3][p as usize] += 1;
                }
            }
        }
        let mut hist = [0u32; 256];
        for (v, h) in hist.iter_mut().enumerate() {
            *h = lanes.iter().map(|l| l[v]).sum();
        }
        let n: u32 = hist.iter().sum();
        let median = median_of_histogram(&hist, n);
        let mut deviations = [0u32; 256];
        for (value, &count) in hist.iter().enumerate() {
            deviations[(value as i32 - median as i32).unsigned_abs() as usize] += count;
        }
        // Integer pixels quantize the MAD; half a level is the least it can resolve.
        let mad = (median_of_histogram(&deviations, n) as f64).max(0.5);
        (median as f64, 1.4826 * mad)
    }
}

/// Most pixels sampled for a region's background level and noise (a tracked region spans
/// up to ~60 000 pixels near the goal; the median of 20 000 is as good to the integer level).
pub const MAX_BACKGROUND_SAMPLES: f64 = 20_000.0;

fn median_of_histogram(hist: &[u32; 256], n: u32) -> usize {
    let mut acc = 0;
    for (value, &count) in hist.iter().enumerate() {
        acc += count;
        if 2 * acc >= n {
            return value;
        }
    }
    0
}

/// A bright blob that passed the area gate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    /// Intensity-weighted centroid (u, v), pixels (pixel (i, j) centred at u = j, v = i).
    pub centroid_px: [f64; 2],
    /// Pixels above the threshold.
    pub area_px: u32,
    /// Brightness and shape of the spot.
    pub shape: SpotShape,
    /// Bounding box of the thresholded pixels, image coordinates.
    pub bbox: Rect,
    /// Whether the blob is within the border margin of the image edge or its centroid
    /// window is cut by the edge (its centroid would be biased).
    pub at_border: bool,
}

/// Brightness and shape of a spot, for checking that the four LEDs look alike.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpotShape {
    /// Background-subtracted flux in the centroid window, DN.
    pub flux_dn: f64,
    /// Background level the spot was measured against, DN.
    pub background_dn: f64,
    /// Background noise (standard deviation) of the search region, DN.
    pub noise_dn: f64,
    /// Width of the Gaussian weight used for the centroid, pixels.
    pub weight_sigma_px: f64,
    /// Pixels in the centroid window.
    pub window_px: u32,
    /// Second central moments (u², v², uv) of the positive part of the window, px².
    pub covariance_px2: [f64; 3],
    /// Whether any window pixel is at 255 (flux then underestimates the light).
    pub saturated: bool,
}

impl SpotShape {
    /// Expected noise of `flux_dn`: background noise over the window plus shot noise (one
    /// electron per DN), DN.
    pub fn flux_sigma_dn(&self) -> f64 {
        (self.window_px as f64 * self.noise_dn * self.noise_dn + self.flux_dn.max(0.0)).sqrt()
    }

    /// Square root of the larger eigenvalue of the covariance: the spot's long-axis sigma, px.
    pub fn major_sigma_px(&self) -> f64 {
        let [a, b, c] = self.covariance_px2;
        (0.5 * (a + b) + (0.25 * (a - b) * (a - b) + c * c).sqrt())
            .max(0.0)
            .sqrt()
    }
}

/// Thresholds and gates for blob extraction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlobParams {
    /// Pixels brighter than the region's background + this are candidates, DN.
    pub threshold_dn: f64,
    /// Smallest accepted area, pixels.
    pub min_area_px: u32,
    /// Largest accepted area, pixels.
    pub max_area_px: u32,
    /// Blobs closer than this to the image edge are flagged `at_border`, pixels.
    pub border_margin_px: f64,
}

/// Extracts blobs; keeps its scratch vectors between calls.
#[derive(Debug)]
pub struct BlobFinder {
    params: BlobParams,
    components: ComponentFinder,
    found: Vec<Component>,
}

impl BlobFinder {
    /// A finder with `params`.
    pub fn new(params: BlobParams) -> Self {
        BlobFinder {
            params,
            components: ComponentFinder::default(),
            found: Vec::new(),
        }
    }

    /// Appends the area-gated blobs of `region` of `image` (clipped to the image) to `out`.
    pub fn find(&mut self, image: &GrayImage<'_>, region: Rect, out: &mut Vec<Blob>) {
        let (w, h) = (image.width as i32, image.height as i32);
        let region = region & Rect::new(0, 0, w, h);
        if region.width <= 0 || region.height <= 0 {
            return;
        }
        let (background_dn, noise_dn) = image.background_dn(&region);
        self.found.clear();
        let bright = bright_from(background_dn + self.params.threshold_dn);
        self.components.find(image, region, bright, &mut self.found);
        let margin = self.params.border_margin_px;
        for c in &self.found {
            let (area, bbox) = (c.area_px, c.bbox);
            if area < self.params.min_area_px || area > self.params.max_area_px {
                continue;
            }
            let grown = Rect::new(
                bbox.x - WINDOW_GROW_PX,
                bbox.y - WINDOW_GROW_PX,
                bbox.width + 2 * WINDOW_GROW_PX,
                bbox.height + 2 * WINDOW_GROW_PX,
            );
            let window = grown & Rect::new(0, 0, w, h);
            let edge_gap = [
                bbox.x,
                bbox.y,
                w - (bbox.x + bbox.width),
                h - (bbox.y + bbox.height),
            ]
            .into_iter()
            .min()
            .unwrap_or(0);
            let at_border = window != grown || (edge_gap as f64) < margin;
            let (centroid_px, shape) = weighted_centroid(image, window, background_dn, noise_dn);
            out.push(Blob {
                centroid_px,
                area_px: area,
                shape,
                bbox,
                at_border,
            });
        }
    }
}

/// Intensity-weighted, background-subtracted centroid of `window` (its moments), refined by
/// [`gaussian_weighted_centroid`], and the spot's brightness and shape.
fn weighted_centroid(
    gray: &GrayImage<'_>,
    window: Rect,
    background_dn: f64,
    noise_dn: f64,
) -> ([f64; 2], SpotShape) {
    let m = WindowMoments::of(gray, window, background_dn);
    let mut shape = SpotShape {
        flux_dn: m.m00,
        background_dn,
        noise_dn,
        weight_sigma_px: 1.0,
        window_px: (window.width * window.height) as u32,
        covariance_px2: [0.0; 3],
        saturated: m.max_dn == 255,
    };
    if m.m00 <= 0.0 {
        let c = [
            window.x as f64 + (window.width - 1) as f64 / 2.0,
            window.y as f64 + (window.height - 1) as f64 / 2.0,
        ];
        return (c, shape);
    }
    let moments_centroid = [
        window.x as f64 + m.m10 / m.m00,
        window.y as f64 + m.m01 / m.m00,
    ];
    // Spot width for the weighting: second moments of the positive part of the window.
    let sigma_w = match m.positive_covariance_px2() {
        Some(cov) => {
            shape.covariance_px2 = cov;
            (0.5 * (cov[0] + cov[1])).sqrt()
        }
        None => 1.0,
    };
    shape.weight_sigma_px = sigma_w.clamp(MIN_WEIGHT_SIGMA_PX, MAX_WEIGHT_SIGMA_PX);
    let refined =
        gaussian_weighted_centroid(gray, moments_centroid, shape.weight_sigma_px, background_dn);
    (refined.unwrap_or(moments_centroid), shape)
}

/// Narrowest Gaussian weight used in centroid refinement, pixels.
pub const MIN_WEIGHT_SIGMA_PX: f64 = 0.8;
/// Widest Gaussian weight used in centroid refinement, pixels.
pub const MAX_WEIGHT_SIGMA_PX: f64 = 12.0;

/// Half width of the refinement window at the widest weight, pixels.
const MAX_HALF_WIDTH_PX: i64 = (3.0 * MAX_WEIGHT_SIGMA_PX) as i64 + 1;

/// Iterated Gaussian-weighted centroid: c ← Σ w(x − c) (I − b) x / Σ w(x − c) (I − b) with
/// w a Gaussian of width `sigma_w_px`, from `start` until it moves less than 1e-4 px.
///
/// For a symmetric spot its fixed point is the spot centre whatever the weight width, and an
/// error in the background level b cancels at the fixed point; the weight suppresses the
/// background noise of pixels far from the spot, which dominates the plain window centroid
/// (for sigma = 1 px spots at default noise, about 0.15 px per axis against ~0.03 px here).
/// Returns `None` if it does not converge or wanders more than 2 sigma from `start`.
pub fn gaussian_weighted_centroid(
    image: &GrayImage<'_>,
    start: [f64; 2],
    sigma_w_px: f64,
    background_dn: f64,
) -> Option<[f64; 2]> {
    let half = ((3.0 * sigma_w_px).ceil() as i64 + 1).min(MAX_HALF_WIDTH_PX);
    let inv = -0.5 / (sigma_w_px * sigma_w_px);
    let (w, h) = (image.width as i64, image.height as i64);
    let mut c = start;
    for _ in 0..30 {
        let (cu, cv) = (c[0].round() as i64, c[1].round() as i64);
        let (x0, x1) = ((cu - half).max(0), (cu + half).min(w - 1));
        let (y0, y1) = ((cv - half).max(0), (cv + half).min(h - 1));
        // The Gaussian weight is separable: one exp per column and per row.
        let mut wx_buf = [0.0f64; 2 * MAX_HALF_WIDTH_PX as usize + 1];
        let wx = &mut wx_buf[..(x1 - x0 + 1) as usize];
        for (k, w) in wx.iter_mut().enumerate() {
            let dx = (x0 + k as i64) as f64 - c[0];
            *w = (dx * dx * inv).exp();
        }
        let (mut s, mut su, mut sv) = (0.0, 0.0, 0.0);
        for y in y0..=y1 {
            let dy = y as f64 - c[1];
            let wy = (dy * dy * inv).exp();
            let row = &image.data[y as usize * image.stride as usize + x0 as usize..];
            let (mut rs, mut rsu) = (0.0, 0.0);
            for (k, (&p, &w)) in row.iter().zip(wx.iter()).enumerate() {
                let wgt = w * (p as f64 - background_dn);
                rs += wgt;
                rsu += wgt * (x0 as f64 + k as f64);
            }
            s += wy * rs;
            su += wy * rsu;
            sv += wy * rs * y as f64;
        }
        if s <= 0.0 {
            return None;
        }
        let next = [su / s, sv / s];
        let step = (next[0] - c[0]).hypot(next[1] - c[1]);
        c = next;
        if (c[0] - start[0]).hypot(c[1] - start[1]) > 2.0 * sigma_w_px + 1.0 {
            return None;
        }
        if step < 1e-4 {
            return Some(c);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> BlobParams {
        BlobParams {
            threshold_dn: 40.0,
            min_area_px: 2,
            max_area_px: 2000,
            border_margin_px: 2.0,
        }
    }

    /// A noiseless Gaussian spot on a flat background.
    fn spot_image(w: usize, h: usize, u: f64, v: f64, sigma: f64) -> Vec<u8> {
        let mut img = vec![10u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let r2 = (x as f64 - u).powi(2) + (y as f64 - v).powi(2);
                img[y * w + x] = (10.0 + 200.0 * (-r2 / (2.0 * sigma * sigma)).exp()).round() as u8;
            }
        }
        img
    }

    /// The blobs a fresh finder with the test parameters finds in `region` of `view`.
    fn find_in(view: &GrayImage<'_>, region: Rect) -> Vec<Blob> {
        let mut blobs = Vec::new();
        BlobFinder::new(params()).find(view, region, &mut blobs);
        blobs
    }

    #[test]
    fn centroid_of_a_clean_spot_is_sub_pixel_exact() {
        let img = spot_image(64, 48, 30.3, 20.7, 1.5);
        let view = GrayImage::new(&img, 64, 48, 64).unwrap();
        let blobs = find_in(&view, Rect::new(0, 0, 64, 48));
        assert_eq!(blobs.len(), 1);
        let c = blobs[0].centroid_px;
        assert!(
            (c[0] - 30.3).abs() < 0.01 && (c[1] - 20.7).abs() < 0.01,
            "{c:?}"
        );
        assert!(!blobs[0].at_border);
    }

    #[test]
    fn blobs_at_the_edge_are_flagged_and_tiny_ones_gated() {
        let mut img = spot_image(64, 48, 1.0, 20.0, 1.5);
        img[40 * 64 + 40] = 255; // a single hot pixel: below min_area_px
        let view = GrayImage::new(&img, 64, 48, 64).unwrap();
        let blobs = find_in(&view, Rect::new(0, 0, 64, 48));
        assert_eq!(blobs.len(), 1);
        assert!(blobs[0].at_border);
    }

    #[test]
    fn strided_views_and_regions_use_image_coordinates() {
        let img = spot_image(64, 48, 40.2, 30.6, 1.5);
        let mut strided = vec![0u8; 80 * 48];
        for y in 0..48 {
            strided[y * 80..y * 80 + 64].copy_from_slice(&img[y * 64..y * 64 + 64]);
        }
        let view = GrayImage::new(&strided, 64, 48, 80).unwrap();
        let blobs = find_in(&view, Rect::new(30, 20, 20, 20));
        assert_eq!(blobs.len(), 1);
        let c = blobs[0].centroid_px;
        assert!(
            (c[0] - 40.2).abs() < 0.01 && (c[1] - 30.6).abs() < 0.01,
            "{c:?}"
        );
        assert!(GrayImage::new(&strided, 64, 48, 60).is_none());
    }
}
