//! Moments of a small window of a Gray8 image, background subtracted: what OpenCV's
//! `convertTo(CV_32F, 1, -background)`, `moments` and, on the positive part
//! (`threshold(THRESH_TOZERO, 0)`), `moments` again compute, plus the window's largest
//! pixel (`minMaxLoc`), in one pass over the window and without temporary images.

use super::blobs::GrayImage;
use opencv::core::Rect;

/// Moments of a window, coordinates relative to the window's top-left pixel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WindowMoments {
    /// Σ (I - b).
    pub m00: f64,
    /// Σ (I - b) x.
    pub m10: f64,
    /// Σ (I - b) y.
    pub m01: f64,
    /// Raw moments of the positive part max(I - b, 0): 00, 10, 01, 20, 11, 02.
    pub positive: [f64; 6],
    /// The window's largest pixel value.
    pub max_dn: u8,
}

impl WindowMoments {
    /// The moments of `window` (inside the image) of `image` with `background_dn`
    /// subtracted; the weights are rounded to `f32` first, as OpenCV's float image holds them.
    pub fn of(image: &GrayImage<'_>, window: Rect, background_dn: f64) -> Self {
        let mut m = WindowMoments::default();
        let b = background_dn as f32;
        let [mut p00, mut p10, mut p01, mut p20, mut p11, mut p02] = [0.0f64; 6];
        for j in 0..window.height {
            let start = (window.y + j) as usize * image.stride as usize + window.x as usize;
            let row = &image.data[start..start + window.width as usize];
            let (mut s0, mut s1, mut q0, mut q1, mut q2) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (i, &p) in row.iter().enumerate() {
                m.max_dn = m.max_dn.max(p);
                let w = f64::from(p as f32 - b);
                let x = i as f64;
                s0 += w;
                s1 += w * x;
                if w > 0.0 {
                    q0 += w;
                    q1 += w * x;
                    q2 += w * x * x;
                }
            }
            let y = j as f64;
            m.m00 += s0;
            m.m10 += s1;
            m.m01 += s0 * y;
            p00 += q0;
            p10 += q1;
            p01 += q0 * y;
            p20 += q2;
            p11 += q1 * y;
            p02 += q0 * y * y;
        }
        m.positive = [p00, p10, p01, p20, p11, p02];
        m
    }

    /// Second central moments (u², v², uv) of the positive part divided by its mass, px²;
    /// `None` when the window has no pixel above the background.
    pub fn positive_covariance_px2(&self) -> Option<[f64; 3]> {
        let [m00, m10, m01, m20, m11, m02] = self.positive;
        if m00 <= 0.0 {
            return None;
        }
        let (xc, yc) = (m10 / m00, m01 / m00);
        let mu20 = m20 - xc * m10;
        let mu11 = m11 - xc * m01;
        let mu02 = m02 - yc * m01;
        Some([mu20 / m00, mu02 / m00, mu11 / m00])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{CV_32F, Mat, no_array};
    use opencv::imgproc;
    use opencv::prelude::*;

    #[test]
    fn moments_match_opencv_on_a_noisy_spot() {
        let (w, h) = (23usize, 19usize);
        let mut s = 7u64;
        let img: Vec<u8> = (0..w * h)
            .map(|k| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
                let (x, y) = ((k % w) as f64, (k / w) as f64);
                let r2 = (x - 11.3).powi(2) + (y - 8.6).powi(2);
                let noise = (s >> 60) as f64;
                (10.0 + noise + 240.0 * (-r2 / 6.0).exp()).min(255.0) as u8
            })
            .collect();
        let view = GrayImage::new(&img, w as u32, h as u32, w as u32).unwrap();
        let window = Rect::new(3, 2, 17, 14);
        let bg = 12.4;
        let ours = WindowMoments::of(&view, window, bg);

        let mat = view.mat().unwrap();
        let roi = Mat::roi(&mat, window).unwrap();
        let mut weights = Mat::default();
        roi.convert_to(&mut weights, CV_32F, 1.0, -bg).unwrap();
        let m = imgproc::moments(&weights, false).unwrap();
        let mut positive = Mat::default();
        imgproc::threshold(&weights, &mut positive, 0.0, 0.0, imgproc::THRESH_TOZERO).unwrap();
        let mp = imgproc::moments(&positive, false).unwrap();
        let mut max_dn = 0.0;
        opencv::core::min_max_loc(&roi, None, Some(&mut max_dn), None, None, &no_array()).unwrap();

        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
        assert!(close(ours.m00, m.m00) && close(ours.m10, m.m10) && close(ours.m01, m.m01));
        let cov = ours.positive_covariance_px2().unwrap();
        assert!(close(cov[0], mp.mu20 / mp.m00), "{cov:?}");
        assert!(close(cov[1], mp.mu02 / mp.m00));
        assert!(close(cov[2], mp.mu11 / mp.m00));
        assert_eq!(f64::from(ours.max_dn), max_dn);
    }
}
