//! The `[camera]` TOML fragment `keepsight calibrate` writes: paste it into a scenario config
//! (it replaces `hfov_deg` with the full intrinsics).

use crate::output::FRAGMENT_HEADER;
use crate::{Board, Calibration};

/// The fragment for `c`, measured with `board` from `source` (a folder or a device), with
/// comments giving the RMS reprojection error, the views used and the derived HFOV.
pub fn toml_fragment(c: &Calibration, board: &Board, source: &str) -> String {
    let k = &c.intrinsics;
    let [k1, k2, p1, p2, k3] = k.distortion;
    format!(
        "{FRAGMENT_HEADER} from {source}\n\
         # board: {} inner corners, {} mm squares\n\
         # views used: {} of {} searched\n\
         # RMS reprojection error: {:.3} px\n\
         # derived horizontal field of view: {:.2} deg (2 atan(width_px / 2 fx_px); the full\n\
         # intrinsics below override camera.hfov_deg)\n\
         [camera]\n\
         width_px = {}\n\
         height_px = {}\n\
         fx_px = {:.3}\n\
         fy_px = {:.3}\n\
         cx_px = {:.3}\n\
         cy_px = {:.3}\n\
         # OpenCV order: k1, k2, p1, p2, k3\n\
         distortion = [{k1:.6}, {k2:.6}, {p1:.6}, {p2:.6}, {k3:.6}]\n",
        board.size_name(),
        board.square_mm,
        c.views,
        c.views_searched,
        c.rms_px,
        c.hfov_deg(),
        k.width_px,
        k.height_px,
        k.fx_px,
        k.fy_px,
        k.cx_px,
        k.cy_px,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fragment_is_a_config_with_the_calibration() {
        let c = Calibration {
            intrinsics: keepsight_geometry::CameraIntrinsics {
                width_px: 640,
                height_px: 480,
                fx_px: 561.25,
                fy_px: 559.5,
                cx_px: 322.75,
                cy_px: 241.125,
                distortion: [-0.21, 0.05, 0.001, -0.0005, 0.0],
            },
            rms_px: 0.1234,
            views: 17,
            views_searched: 20,
        };
        let board = Board::parse("9x6", 25.0).unwrap();
        let text = toml_fragment(&c, &board, "calib/");
        assert!(
            text.contains("# RMS reprojection error: 0.123 px"),
            "{text}"
        );
        assert!(text.contains("views used: 17 of 20"), "{text}");
        assert!(text.contains("59.38 deg"), "{text}");
        let config = keepsight_config::parse("frag.toml", &text, &[]).unwrap();
        let k = config.camera.intrinsics();
        assert_eq!(
            (k.fx_px, k.fy_px, k.cx_px, k.cy_px),
            (561.25, 559.5, 322.75, 241.125)
        );
        assert_eq!(k.distortion, c.intrinsics.distortion);
        // calibrate replaces its own fragment without --force.
        assert_eq!(
            crate::output::classify(&text),
            crate::output::Existing::Ours
        );
    }
}
