//! JPEG encoding of a frame, for recordings with `record.frames = "jpeg"`, and decoding back
//! for a replay of one. Pure Rust (`jpeg-encoder`, `jpeg-decoder`): the supervisor records
//! and serves frames without loading OpenCV's image codecs and their libraries.

use keepsight_msgs::FrameHeader;

/// Encodes a frame as JPEG of the given quality (1-100).
pub fn encode(h: &FrameHeader, pixels: &[u8], quality: u32) -> Result<Vec<u8>, String> {
    let bpp = h.pixel_format.bytes_per_pixel() as usize;
    let row = h.width_px as usize * bpp;
    let stride = h.stride_bytes as usize;
    let rows = h.height_px as usize;
    if stride < row || pixels.len() < stride * rows.saturating_sub(1) + row {
        return Err(format!(
            "frame {} holds {} bytes, too few for {}x{} at stride {}",
            h.seq,
            pixels.len(),
            h.width_px,
            h.height_px,
            stride
        ));
    }
    let color = match bpp {
        1 => jpeg_encoder::ColorType::Luma,
        3 => jpeg_encoder::ColorType::Bgr,
        n => {
            return Err(format!(
                "frame {}: {n} bytes per pixel cannot be JPEG-encoded",
                h.seq
            ));
        }
    };
    let (w, hh) = (
        u16::try_from(h.width_px).map_err(|_| "frame too wide for JPEG".to_owned())?,
        u16::try_from(h.height_px).map_err(|_| "frame too tall for JPEG".to_owned())?,
    );
    let mut packed = Vec::with_capacity(row * rows);
    for r in 0..rows {
        packed.extend_from_slice(&pixels[r * stride..r * stride + row]);
    }
    let mut out = Vec::new();
    jpeg_encoder::Encoder::new(&mut out, quality.clamp(1, 100) as u8)
        .encode(&packed, w, hh, color)
        .map_err(|e| e.to_string())?;
    Ok(out)
}

/// The width and height a JPEG image declares, read from its header without decoding it.
pub fn size(jpeg: &[u8]) -> Result<(u32, u32), String> {
    let mut decoder = jpeg_decoder::Decoder::new(jpeg);
    decoder
        .read_info()
        .map_err(|e| format!("not a JPEG image: {e}"))?;
    let info = decoder.info().ok_or("not a JPEG image")?;
    Ok((u32::from(info.width), u32::from(info.height)))
}

/// Decodes a JPEG frame to gray8 pixels (stride = width); returns (width, height, pixels).
/// Its header is read first: an image larger than `max_pixels` is refused before any
/// pixel buffer is allocated.
pub fn decode_gray_at_most(jpeg: &[u8], max_pixels: usize) -> Result<(u32, u32, Vec<u8>), String> {
    let (w, h) = size(jpeg)?;
    if w as usize * h as usize > max_pixels {
        return Err(format!(
            "the JPEG image is {w}x{h}, more than the {max_pixels} pixels expected"
        ));
    }
    decode_gray(jpeg)
}

/// Decodes a JPEG frame to gray8 pixels (stride = width); returns (width, height, pixels).
pub fn decode_gray(jpeg: &[u8]) -> Result<(u32, u32, Vec<u8>), String> {
    let mut decoder = jpeg_decoder::Decoder::new(jpeg);
    let pixels = decoder
        .decode()
        .map_err(|e| format!("not a JPEG image: {e}"))?;
    let info = decoder.info().ok_or("not a JPEG image")?;
    let (w, h) = (u32::from(info.width), u32::from(info.height));
    let gray = match info.pixel_format {
        jpeg_decoder::PixelFormat::L8 => pixels,
        jpeg_decoder::PixelFormat::RGB24 => pixels
            .chunks_exact(3)
            .map(|p| {
                let y = 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]);
                y.round().clamp(0.0, 255.0) as u8
            })
            .collect(),
        other => return Err(format!("JPEG pixel format {other:?} is not supported")),
    };
    Ok((w, h, gray))
}

#[cfg(test)]
mod tests {
    use super::*;
    use keepsight_msgs::PixelFormat;

    #[test]
    fn a_gray_frame_survives_jpeg_roughly() {
        let h = FrameHeader {
            width_px: 64,
            height_px: 48,
            stride_bytes: 64,
            pixel_format: PixelFormat::Gray8,
            ..Default::default()
        };
        let pixels: Vec<u8> = (0..64 * 48).map(|i| ((i % 64) * 4) as u8).collect();
        let jpeg = encode(&h, &pixels, 95).unwrap();
        assert!(jpeg.starts_with(&[0xFF, 0xD8]), "JPEG SOI marker");
        let (w, hh, back) = decode_gray(&jpeg).unwrap();
        assert_eq!((w, hh), (64, 48));
        let max_err = pixels
            .iter()
            .zip(&back)
            .map(|(a, b)| (i32::from(*a) - i32::from(*b)).abs())
            .max()
            .unwrap();
        assert!(max_err < 24, "max error {max_err}");
        assert!(encode(&h, &pixels[..10], 90).is_err());
    }
}
