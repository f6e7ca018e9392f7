//! Pairing each recorded frame header (`camera/frame`) with the image after it, checked: the
//! header must describe a frame replay can feed, and the image must be that frame (its size,
//! stride, encoding and capture time agree with the header). A disagreement is bad input,
//! never a frame handed to the estimator.

use foxglove::Decode;
use foxglove::messages as fg;
use keepsight_mcap::{Channel, RecordedChannel, raw};
use keepsight_msgs::{FrameHeader, PixelFormat};

/// Largest frame replay feeds, bytes (the size of its `camera/frame` publisher's samples).
pub const MAX_FRAME_BYTES: usize = 16 << 20;

/// A frame header and its image, checked.
pub struct Frame {
    /// The header to publish (a JPEG frame's says gray8 at stride = width: what decoding gives).
    pub header: FrameHeader,
    /// The pixels, when decoding was asked for.
    pub pixels: Option<Vec<u8>>,
}

/// Pairs headers and images message by message.
#[derive(Default)]
pub struct FramePairer {
    pending: Option<FrameHeader>,
}

impl FramePairer {
    /// Takes one message; returns a frame when `message` is the image of the header before
    /// it. `decode`: also return its pixels (JPEG decoded to gray8).
    pub fn take(
        &mut self,
        channel: &RecordedChannel,
        data: &[u8],
        decode: bool,
    ) -> Result<Option<Frame>, String> {
        match Channel::from_topic(&channel.topic) {
            Some(Channel::RawFrame) => {
                let v: serde_json::Value = serde_json::from_slice(data)
                    .map_err(|e| format!("not a JSON frame header: {e}"))?;
                let header = raw::frame_header_from_json(&v).map_err(|e| e.to_string())?;
                check_header(&header)?;
                self.pending = Some(header);
                Ok(None)
            }
            Some(Channel::Image) => {
                let header = self.header_for_image()?;
                let img = fg::RawImage::decode(data)
                    .map_err(|e| format!("frame {}: not a foxglove.RawImage: {e}", header.seq))?;
                check_raw_image(&header, &img)?;
                let pixels = decode.then(|| img.data.to_vec());
                Ok(Some(Frame { header, pixels }))
            }
            Some(Channel::CompressedImage) => {
                let header = self.header_for_image()?;
                compressed(header, data, decode).map(Some)
            }
            _ => Ok(None),
        }
    }

    fn header_for_image(&mut self) -> Result<FrameHeader, String> {
        self.pending.take().ok_or_else(|| {
            format!(
                "an image with no `{}` header before it",
                Channel::RawFrame.topic()
            )
        })
    }
}

fn format_name(f: PixelFormat) -> &'static str {
    match f {
        PixelFormat::Gray8 => "mono8",
        PixelFormat::Bgr8 => "bgr8",
        PixelFormat::Rgb8 => "rgb8",
    }
}

/// A header replay can feed: a frame of at least one pixel, rows that fit the stride, at
/// most [`MAX_FRAME_BYTES`].
pub fn check_header(h: &FrameHeader) -> Result<(), String> {
    let row = u64::from(h.width_px) * u64::from(h.pixel_format.bytes_per_pixel());
    let bytes = u64::from(h.stride_bytes) * u64::from(h.height_px);
    if h.width_px == 0 || h.height_px == 0 {
        return Err(format!(
            "frame {}: its header says {}x{} pixels",
            h.seq, h.width_px, h.height_px
        ));
    }
    if u64::from(h.stride_bytes) < row {
        return Err(format!(
            "frame {}: its header's stride ({} bytes) is shorter than a row of {} {} pixels ({row} bytes)",
            h.seq,
            h.stride_bytes,
            h.width_px,
            h.pixel_format.name()
        ));
    }
    if bytes > MAX_FRAME_BYTES as u64 {
        return Err(format!(
            "frame {}: its header says {bytes} bytes, more than the {} MiB replay feeds",
            h.seq,
            MAX_FRAME_BYTES >> 20
        ));
    }
    Ok(())
}

fn check_time(h: &FrameHeader, t: Option<&fg::Timestamp>) -> Result<(), String> {
    match t.map(fg::Timestamp::total_nanos) {
        Some(t) if t != h.capture_time_ns => Err(format!(
            "frame {}: its image was captured at {t} ns, its header says {} ns: the image is not this header's",
            h.seq, h.capture_time_ns
        )),
        _ => Ok(()),
    }
}

/// The image is the frame the header describes.
pub fn check_raw_image(h: &FrameHeader, img: &fg::RawImage) -> Result<(), String> {
    let expected = format_name(h.pixel_format);
    if (img.width, img.height, img.step) != (h.width_px, h.height_px, h.stride_bytes)
        || img.encoding != expected
    {
        return Err(format!(
            "frame {}: its header says {}x{} {expected} at stride {}, its image is {}x{} {} at stride {}",
            h.seq,
            h.width_px,
            h.height_px,
            h.stride_bytes,
            img.width,
            img.height,
            img.encoding,
            img.step
        ));
    }
    if img.data.len() != h.payload_len() {
        return Err(format!(
            "frame {}: its header says {} bytes ({}x{} at stride {}), its image holds {}",
            h.seq,
            h.payload_len(),
            h.width_px,
            h.height_px,
            h.stride_bytes,
            img.data.len()
        ));
    }
    check_time(h, img.timestamp.as_ref())
}

/// A JPEG frame: the image must have the header's size; decoded, it is gray8 at stride =
/// width, and the header says so.
fn compressed(mut h: FrameHeader, data: &[u8], decode: bool) -> Result<Frame, String> {
    let img = fg::CompressedImage::decode(data)
        .map_err(|e| format!("frame {}: not a foxglove.CompressedImage: {e}", h.seq))?;
    if img.format != "jpeg" {
        return Err(format!(
            "frame {}: its image is `{}`, replay reads `jpeg`",
            h.seq, img.format
        ));
    }
    check_time(&h, img.timestamp.as_ref())?;
    let (w, hh) =
        keepsight_mcap::jpeg::size(&img.data).map_err(|e| format!("frame {}: {e}", h.seq))?;
    if (w, hh) != (h.width_px, h.height_px) {
        return Err(format!(
            "frame {}: its header says {}x{}, its JPEG image is {w}x{hh}",
            h.seq, h.width_px, h.height_px
        ));
    }
    h.stride_bytes = h.width_px;
    h.pixel_format = PixelFormat::Gray8;
    let pixels = if decode {
        let (_, _, px) = keepsight_mcap::jpeg::decode_gray_at_most(&img.data, h.payload_len())
            .map_err(|e| format!("frame {}: {e}", h.seq))?;
        if px.len() != h.payload_len() {
            return Err(format!(
                "frame {}: its JPEG image decodes to {} bytes, {}x{} gray8 is {}",
                h.seq,
                px.len(),
                h.width_px,
                h.height_px,
                h.payload_len()
            ));
        }
        Some(px)
    } else {
        None
    };
    Ok(Frame { header: h, pixels })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> FrameHeader {
        FrameHeader {
            seq: 7,
            capture_time_ns: 1_500_000_000,
            width_px: 4,
            height_px: 2,
            stride_bytes: 4,
            pixel_format: PixelFormat::Gray8,
            ..Default::default()
        }
    }

    #[test]
    fn an_image_that_is_not_its_headers_frame_is_refused() {
        let h = header();
        let good = keepsight_mcap::scene::raw_image(&h, &[0u8; 8]);
        check_raw_image(&h, &good).unwrap();
        let short = keepsight_mcap::scene::raw_image(&h, &[0u8; 5]);
        let e = check_raw_image(&h, &short).unwrap_err();
        assert!(
            e.contains("frame 7") && e.contains("8 bytes") && e.contains("holds 5"),
            "{e}"
        );
        let mut taller = h;
        taller.height_px = 3;
        let e = check_raw_image(&taller, &good).unwrap_err();
        assert!(e.contains("4x3") && e.contains("4x2"), "{e}");
        let mut later = h;
        later.capture_time_ns += 1;
        let e = check_raw_image(&later, &good).unwrap_err();
        assert!(e.contains("not this header's"), "{e}");
    }

    #[test]
    fn a_header_replay_cannot_feed_is_refused() {
        check_header(&header()).unwrap();
        for (w, hh, stride) in [(0, 2, 4), (4, 2, 3), (8192, 8192, 8192)] {
            let h = FrameHeader {
                width_px: w,
                height_px: hh,
                stride_bytes: stride,
                ..header()
            };
            assert!(check_header(&h).is_err(), "{w}x{hh} stride {stride}");
        }
    }
}
