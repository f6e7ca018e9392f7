//! Real GStreamer pipelines through Debian's OpenCV (videotestsrc, udpsrc): the backend's
//! open, frame format, stamps and errors.

use super::*;
use keepsight_config::CameraBackend;
use keepsight_msgs::FrameHeader;

/// A live test pattern of `w` x `h` Gray8 frames at 30 fps; `extra` goes on videotestsrc.
fn test_pattern(w: u32, h: u32, extra: &str) -> String {
    format!(
        "videotestsrc is-live=true pattern=white {extra} ! \
         video/x-raw,width={w},height={h},framerate=30/1 ! videoconvert ! \
         video/x-raw,format=GRAY8 ! appsink drop=true max-buffers=1 sync=false"
    )
}

fn config(pipeline: &str, w: u32, h: u32) -> Config {
    let mut c = Config::default();
    c.camera.backend = CameraBackend::Gstreamer;
    c.camera.width_px = w;
    c.camera.height_px = h;
    c.camera.gstreamer.pipeline = pipeline.to_owned();
    c
}

#[test]
fn opencv_is_built_with_gstreamer() {
    let info = opencv::core::get_build_information().unwrap();
    let line = info
        .lines()
        .find(|l| l.trim_start().starts_with("GStreamer:"))
        .unwrap_or_else(|| panic!("no GStreamer line in the build information:\n{info}"));
    assert!(line.contains("YES"), "{line}");
    assert!(opencv_has_gstreamer());
}

#[test]
fn a_live_pipeline_delivers_gray_frames_stamped_at_their_arrival() {
    let (w, h) = (64, 48);
    let mut source = open_gstreamer(&config(&test_pattern(w, h, ""), w, h)).unwrap();
    let mut dst = vec![7u8; (w * h) as usize];
    let mut last: Option<FrameHeader> = None;
    for expected_seq in 0..5 {
        let before = keepsight_ipc::monotonic_ns();
        let header = source.read_into(&mut dst, w).unwrap().unwrap();
        let after = keepsight_ipc::monotonic_ns();
        assert_eq!(header.seq, expected_seq);
        assert_eq!((header.width_px, header.height_px), (w, h));
        assert!(!header.truth_valid);
        // The stamp is the frame's arrival: never after it was returned, and after the one
        // before (the first frame may have arrived while the pipeline opened).
        assert!(header.capture_time_ns <= after);
        if let Some(prev) = last {
            assert!(header.capture_time_ns > prev.capture_time_ns);
            assert!(header.capture_time_ns >= before.min(header.capture_time_ns));
        }
        last = Some(header);
        // videotestsrc's white is 235 in limited-range luma.
        assert!(
            dst.iter().all(|&p| p == dst[0] && p > 200),
            "{:?}",
            &dst[..8]
        );
    }
}

#[test]
fn a_bgr_pipeline_is_converted_to_gray() {
    let (w, h) = (32, 24);
    let pipeline = format!(
        "videotestsrc is-live=true pattern=red ! video/x-raw,width={w},height={h},framerate=30/1 ! \
         videoconvert ! video/x-raw,format=BGR ! appsink drop=true max-buffers=1 sync=false"
    );
    let mut source = open_gstreamer(&config(&pipeline, w, h)).unwrap();
    let mut dst = vec![0u8; (w * h) as usize];
    source.read_into(&mut dst, w).unwrap().unwrap();
    // Pure red has a luma of 0.299 * 255 = 76 (videotestsrc's red is not quite full range).
    assert!(
        dst.iter().all(|&p| (60..=90).contains(&p)),
        "{:?}",
        &dst[..8]
    );
}

#[test]
fn frames_of_another_size_than_the_config_are_named() {
    let e = open_gstreamer(&config(&test_pattern(64, 48, ""), 80, 48)).unwrap_err();
    assert!(matches!(e, CameraError::SizeMismatch { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains("camera.gstreamer.pipeline"), "{msg}");
    assert!(msg.contains("64x48"), "{msg}");
}

#[test]
fn a_pipeline_that_cannot_be_built_names_the_key() {
    let e = open_gstreamer(&config("keepsightnosuchsrc ! appsink", 64, 48)).unwrap_err();
    assert!(matches!(e, CameraError::GstreamerFailed { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains("camera.gstreamer.pipeline"), "{msg}");
    assert!(msg.contains("keepsightnosuchsrc"), "{msg}");
}

#[test]
fn a_pipeline_without_appsink_is_refused_before_opening() {
    let e = open_gstreamer(&config("videotestsrc ! fakesink", 64, 48)).unwrap_err();
    assert!(e.to_string().contains("appsink"), "{e}");
}

#[test]
fn a_source_that_never_sends_times_out_naming_the_pipeline() {
    // A UDP port nobody sends to: OpenCV's open waits for a first frame that never comes.
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = socket.local_addr().unwrap().port();
    drop(socket);
    let pipeline = format!(
        "udpsrc address=127.0.0.1 port={port} caps=\"application/x-rtp,media=(string)video,\
         clock-rate=(int)90000,encoding-name=(string)RAW,sampling=(string)YCbCr-4:2:0,\
         depth=(string)8,width=(string)64,height=(string)48,payload=(int)96\" ! \
         rtpvrawdepay ! videoconvert ! video/x-raw,format=GRAY8 ! appsink"
    );
    let mut c = config(&pipeline, 64, 48);
    c.supervisor.ready_timeout_ms = 400.0;
    let e = open_gstreamer(&c).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("no frame within 0.3 s"), "{msg}");
    assert!(msg.contains(&format!("port={port}")), "{msg}");
}

#[test]
fn a_stream_that_ends_is_an_error_after_its_frames() {
    let (w, h) = (32, 24);
    let pipeline = test_pattern(w, h, "num-buffers=4");
    let mut source = open_gstreamer(&config(&pipeline, w, h)).unwrap();
    let mut dst = vec![0u8; (w * h) as usize];
    let mut frames = 0;
    let e = loop {
        match source.read_into(&mut dst, w) {
            Ok(Some(_)) => frames += 1,
            Ok(None) => panic!("no stop signal was sent"),
            Err(e) => break e,
        }
        assert!(frames <= 4, "more frames than the stream has");
    };
    assert!(frames >= 1);
    assert!(e.to_string().contains("end of stream"), "{e}");
}
