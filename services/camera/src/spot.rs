//! Photometric model of one LED (or distractor) image: a Gaussian spot whose size and peak
//! follow the distance (docs/control.md §7).

use keepsight_config::SyntheticCameraConfig;

/// A Gaussian spot to be drawn: value `peak_dn * exp(-|p - centre|² / (2 sigma²))` above the
/// background at pixel centre p (pixel (i, j) is centred at u = j, v = i).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spot {
    /// Centre u, pixels.
    pub u_px: f64,
    /// Centre v, pixels.
    pub v_px: f64,
    /// Gaussian standard deviation, pixels.
    pub sigma_px: f64,
    /// Peak value above the background, digital numbers (may exceed 255 to saturate).
    pub peak_dn: f64,
}

/// How large and bright a spot is at a given distance.
///
/// The LED's image shrinks as 1/distance down to the optics blur floor:
/// `sigma(d) = max(spot_sigma_px_at_1m / d, min_spot_sigma_px)`. The flux collected falls as
/// 1/d² (inverse square), and the peak is flux / (2 pi sigma²), so the peak stays constant
/// while the spot is resolved and falls as 1/d² once it hits the blur floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpotModel {
    sigma_at_1m_px: f64,
    min_sigma_px: f64,
    /// Flux of an LED at 1 m divided by 2 pi: peak * sigma², DN px².
    flux_at_1m: f64,
}

impl SpotModel {
    /// The model the synthetic-camera settings describe.
    pub fn new(settings: &SyntheticCameraConfig) -> Self {
        let sigma1 = settings.spot_sigma_px_at_1m.max(settings.min_spot_sigma_px);
        SpotModel {
            sigma_at_1m_px: settings.spot_sigma_px_at_1m,
            min_sigma_px: settings.min_spot_sigma_px,
            flux_at_1m: settings.led_peak_dn * sigma1 * sigma1,
        }
    }

    /// Spot sigma at `distance_m`, pixels.
    pub fn sigma_px(&self, distance_m: f64) -> f64 {
        (self.sigma_at_1m_px / distance_m).max(self.min_sigma_px)
    }

    /// Spot of a source of brightness `relative_intensity` (1 = an LED) at pixel (u, v) and
    /// `distance_m` from the camera.
    pub fn spot(&self, u_px: f64, v_px: f64, distance_m: f64, relative_intensity: f64) -> Spot {
        let sigma_px = self.sigma_px(distance_m);
        Spot {
            u_px,
            v_px,
            sigma_px,
            peak_dn: relative_intensity * self.flux_at_1m
                / (distance_m * distance_m * sigma_px * sigma_px),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flux_falls_with_inverse_square_and_peak_holds_while_resolved() {
        let m = SpotModel::new(&SyntheticCameraConfig::default());
        let near = m.spot(0.0, 0.0, 1.2, 1.0);
        let far = m.spot(0.0, 0.0, 1.9, 1.0);
        let flux = |s: &Spot| s.peak_dn * s.sigma_px * s.sigma_px;
        assert!((flux(&near) / flux(&far) - (1.9f64 / 1.2).powi(2)).abs() < 1e-9);
        assert!(
            (near.peak_dn - 220.0).abs() < 1e-9,
            "resolved: peak constant"
        );
        assert!((far.peak_dn - 220.0).abs() < 1e-9);
        let floor = m.spot(0.0, 0.0, 4.0, 1.0);
        assert_eq!(floor.sigma_px, 1.0);
        assert!(floor.peak_dn < 220.0);
    }
}
