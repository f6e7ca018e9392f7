//! The `file` backend reproduces the synthetic run's detections: frames recorded losslessly by
//! the synthetic camera and played back through `FileSource` give the same estimates, frame
//! by frame, as the frames straight from the renderer.

use keepsight_camera::{FileSource, SyntheticCamera, record_synthetic, requests_for_trajectory};
use keepsight_config::Config;
use keepsight_msgs::Pose2;
use keepsight_pose_estimator::PoseEstimator;

#[test]
fn a_recorded_run_plays_back_to_identical_detections_and_poses() {
    let mut config = Config::default();
    config.camera.synthetic.motion_blur = true;
    // A drive past the landmark with a turn: tracking regions move, motion blur varies.
    let poses: Vec<Pose2> = (0..45)
        .map(|k| {
            let s = k as f64 / 45.0;
            Pose2 {
                x_m: -2.2 + 0.6 * s,
                y_m: -0.6 + 0.9 * s,
                psi_rad: 0.25 - 0.45 * s,
            }
        })
        .collect();
    let requests = requests_for_trajectory(&poses, config.camera.fps);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mkv");
    record_synthetic(&config, &requests, &path).unwrap();

    let mut camera = SyntheticCamera::new(&config);
    let mut live = PoseEstimator::new(&config).unwrap();
    let mut played = PoseEstimator::new(&config).unwrap();
    let mut source = FileSource::open_path(&path, 640, 480, config.camera.fps).unwrap();
    let mut buffer = vec![0u8; 640 * 480];
    let mut tracked_frames = 0;
    for request in &requests {
        let (frame, pixels) = camera.render_owned(request);
        let a = live.estimate(pixels, &frame.header);
        let header = source
            .read_into(&mut buffer, 640)
            .unwrap()
            .expect("frame in file");
        let b = played.estimate(&buffer, &header);
        assert!(a.valid, "frame {}: {}", request.seq, a.reason);
        assert_eq!(
            a, b,
            "frame {} differs between live and played back",
            request.seq
        );
        tracked_frames += usize::from(played.last_detection().is_some_and(|d| d.tracked));
    }
    assert!(source.read_into(&mut buffer, 640).unwrap().is_none());
    assert!(
        tracked_frames >= requests.len() - 2,
        "tracking regions were used"
    );
}
