use super::*;
use crate::record::{RecordingFormat, record_synthetic, requests_for_trajectory};
use crate::synthetic::SyntheticCamera;
use keepsight_config::Config;
use keepsight_msgs::Pose2;

/// A short drive with a turn, small frames so the test is quick.
fn setup() -> (Config, Vec<crate::FrameRequest>) {
    let mut config = Config::default();
    config.camera.width_px = 320;
    config.camera.height_px = 240;
    config.camera.synthetic.motion_blur = true;
    let poses: Vec<Pose2> = (0..6)
        .map(|k| Pose2 {
            x_m: -2.0 + 0.02 * k as f64,
            y_m: 0.3,
            psi_rad: -0.1 + 0.01 * k as f64,
        })
        .collect();
    let requests = requests_for_trajectory(&poses, config.camera.fps);
    (config, requests)
}

fn play_back_matches_rendering(file_name: &str, format: RecordingFormat) {
    let (config, requests) = setup();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(file_name);
    let info = record_synthetic(&config, &requests, &path).unwrap();
    assert_eq!((info.format, info.frames), (format, requests.len() as u64));

    let mut camera = SyntheticCamera::new(&config);
    let mut source = FileSource::open_path(&path, 320, 240, config.camera.fps).unwrap();
    assert!(source.has_truth());
    assert!((source.fps() - config.camera.fps).abs() < 1e-6);
    let stride = 336; // padded rows: playback writes into strided buffers too
    let mut buf = vec![0u8; stride * 240];
    for request in &requests {
        let header = source
            .read_into(&mut buf, stride as u32)
            .unwrap()
            .expect("frame");
        let (frame, rendered) = camera.render_owned(request);
        for (row, orig) in buf.chunks(stride).zip(rendered.chunks(320)) {
            assert_eq!(&row[..320], orig, "frame {} differs", request.seq);
        }
        assert_eq!(header.seq, frame.header.seq);
        assert_eq!(header.capture_time_ns, frame.header.capture_time_ns);
        assert!(header.truth_valid);
        assert_eq!(header.truth, frame.header.truth);
    }
    assert!(source.read_into(&mut buf, stride as u32).unwrap().is_none());
}

#[test]
fn ffv1_video_plays_back_bit_exactly_with_truth() {
    play_back_matches_rendering("run.mkv", RecordingFormat::Ffv1);
}

#[test]
fn png_sequence_plays_back_bit_exactly_with_truth() {
    play_back_matches_rendering("frames/img_%04d.png", RecordingFormat::PngSequence);
}

#[test]
fn missing_files_and_unknown_formats_are_named() {
    let mut camera = Config::default().camera;
    camera.file.path = "/nonexistent/keepsight.mkv".into();
    let e = FileSource::open(&camera).unwrap_err();
    assert!(e.to_string().contains("camera.file.path"), "{e}");
    assert!(RecordingFormat::for_path(Path::new("run.mp4")).is_err());
    assert!(RecordingFormat::for_path(Path::new("img_%03d.jpg")).is_err());
}

/// A recording cut short (a copy interrupted, a full disk) is an error naming the file and
/// how many frames are missing, not a normal end of file; with or without its truth side-car.
#[test]
fn a_truncated_recording_is_reported_as_truncated() {
    let mut config = Config::default();
    config.camera.width_px = 320;
    config.camera.height_px = 240;
    let poses: Vec<Pose2> = (0..60)
        .map(|k| Pose2 {
            x_m: -2.0 + 0.01 * k as f64,
            y_m: 0.3,
            psi_rad: -0.1,
        })
        .collect();
    let requests = requests_for_trajectory(&poses, config.camera.fps);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.mkv");
    record_synthetic(&config, &requests, &path).unwrap();
    let full = std::fs::read(&path).unwrap();
    std::fs::write(&path, &full[..full.len() / 2]).unwrap();
    for keep_truth in [true, false] {
        if !keep_truth {
            std::fs::remove_file(crate::truth::truth_path(&path)).unwrap();
        }
        let mut source = FileSource::open_path(&path, 320, 240, config.camera.fps).unwrap();
        let mut buf = vec![0u8; 320 * 240];
        let mut read = 0u64;
        let err = loop {
            match source.read_into(&mut buf, 320) {
                Ok(Some(_)) => read += 1,
                Ok(None) => {
                    panic!("truth {keep_truth}: a cut file ended normally after {read} frames")
                }
                Err(e) => break e,
            }
        };
        let text = err.to_string();
        assert!(read < 60, "{text}");
        assert!(
            text.contains("truncated") && text.contains("cut.mkv"),
            "{text}"
        );
        assert!(text.contains(&format!("after {read} of the")), "{text}");
    }
}
