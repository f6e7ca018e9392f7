use super::*;
use keepsight_config::DistractorConfig;

fn goal_pose() -> Pose2 {
    Pose2 {
        x_m: -1.2,
        y_m: 0.0,
        psi_rad: 0.0,
    }
}

fn request(seq: u64, pose: Pose2) -> FrameRequest {
    FrameRequest {
        seq,
        capture_time_ns: seq * 33_333_333,
        pose,
        motion: RobotMotion::default(),
    }
}

/// Background-subtracted intensity-weighted centroid and second moments in a square window.
fn moments(img: &[u8], w: usize, centre: [f64; 2], half: usize, bg: f64) -> ([f64; 2], [f64; 2]) {
    let (cu, cv) = (centre[0].round() as usize, centre[1].round() as usize);
    let (mut s, mut su, mut sv) = (0.0, 0.0, 0.0);
    let mut pts = Vec::new();
    for v in cv - half..=cv + half {
        for u in cu - half..=cu + half {
            let wgt = img[v * w + u] as f64 - bg;
            s += wgt;
            su += wgt * u as f64;
            sv += wgt * v as f64;
            pts.push((u as f64, v as f64, wgt));
        }
    }
    let c = [su / s, sv / s];
    let (mut quu, mut qvv) = (0.0, 0.0);
    for (u, v, wgt) in pts {
        quu += wgt * (u - c[0]).powi(2);
        qvv += wgt * (v - c[1]).powi(2);
    }
    (c, [quu / s, qvv / s])
}

#[test]
fn frames_are_reproducible_per_seed_and_sequence() {
    let config = Config::default();
    let mut a = SyntheticCamera::new(&config);
    let mut b = SyntheticCamera::new(&config);
    let (_, fa) = a.render_owned(&request(5, goal_pose()));
    let fa = fa.to_vec();
    // b renders another frame first: frame 5 must not depend on the call history.
    b.render_owned(&request(4, goal_pose()));
    let (_, fb) = b.render_owned(&request(5, goal_pose()));
    assert_eq!(fa, fb);
    let (_, fc) = b.render_owned(&request(6, goal_pose()));
    assert_ne!(fa, fc, "a new frame gets new noise");
    let mut other_seed = config.clone();
    other_seed.scenario.seed = 99;
    let mut c = SyntheticCamera::new(&other_seed);
    let (_, fd) = c.render_owned(&request(5, goal_pose()));
    assert_ne!(fa, fd);
}

#[test]
fn a_frame_prepared_ahead_is_the_frame_rendered_in_one_go() {
    let config = Config::default();
    let (w, h) = (config.camera.width_px, config.camera.height_px);
    let mut whole = SyntheticCamera::new(&config);
    let (_, expected) = whole.render_owned(&request(7, goal_pose()));
    let expected = expected.to_vec();

    let mut cam = SyntheticCamera::new(&config);
    let mut buf = vec![0u8; (w * h) as usize];
    cam.prepare_background(7, &mut buf, w).unwrap();
    assert_ne!(buf, expected, "the spots are not drawn yet");
    cam.render_into(&request(7, goal_pose()), &mut buf, w)
        .unwrap();
    assert_eq!(buf, expected);

    // Prepared for another frame, or in another buffer: rendered in full, still exact.
    let mut buf = vec![0u8; (w * h) as usize];
    cam.prepare_background(6, &mut buf, w).unwrap();
    cam.render_into(&request(7, goal_pose()), &mut buf, w)
        .unwrap();
    assert_eq!(buf, expected);
    let mut other = vec![0u8; (w * h) as usize];
    cam.prepare_background(7, &mut buf, w).unwrap();
    cam.render_into(&request(7, goal_pose()), &mut other, w)
        .unwrap();
    assert_eq!(other, expected);
}

#[test]
fn spots_are_centred_on_the_projected_leds_and_header_carries_truth() {
    let config = Config::default();
    let mut cam = SyntheticCamera::new(&config);
    let (frame, img) = cam.render_owned(&request(1, goal_pose()));
    assert!(frame.header.truth_valid);
    assert_eq!(frame.header.truth, goal_pose());
    assert_eq!(frame.header.pixel_format, PixelFormat::Gray8);
    assert_eq!(
        (frame.header.width_px, frame.header.stride_bytes),
        (640, 640)
    );
    for led in frame.leds_px {
        let led = led.expect("all LEDs visible from the goal");
        let (c, _) = moments(img, 640, led, 7, 12.0);
        assert!(
            (c[0] - led[0]).abs() < 0.2 && (c[1] - led[1]).abs() < 0.2,
            "{c:?} vs {led:?}"
        );
    }
    let mut noiseless = config.clone();
    noiseless.camera.synthetic.shot_noise = false;
    noiseless.camera.synthetic.read_noise_dn = 0.0;
    let mut cam = SyntheticCamera::new(&noiseless);
    let (frame, img) = cam.render_owned(&request(1, goal_pose()));
    for led in frame.leds_px.map(|p| p.unwrap()) {
        let (c, q) = moments(img, 640, led, 8, 12.0);
        assert!(
            (c[0] - led[0]).abs() < 0.02 && (c[1] - led[1]).abs() < 0.02,
            "{c:?} vs {led:?}"
        );
        // A corner LED is d = sqrt(1.2² + 2 * 0.2²) m away: sigma = 2 px / d.
        let sigma2 = (2.0f64 / (1.44f64 + 0.08).sqrt()).powi(2);
        assert!(
            (q[0] - sigma2).abs() < 0.1 && (q[1] - sigma2).abs() < 0.1,
            "{q:?} vs {sigma2}"
        );
    }
}

#[test]
fn background_away_from_spots_has_the_configured_level_and_noise() {
    let mut cam = SyntheticCamera::new(&Config::default());
    let (_, img) = cam.render_owned(&request(2, goal_pose()));
    let rows = &img[..100 * 640]; // top 100 rows: no LED there from the goal
    let n = rows.len() as f64;
    let mean = rows.iter().map(|&p| p as f64).sum::<f64>() / n;
    let var = rows.iter().map(|&p| (p as f64 - mean).powi(2)).sum::<f64>() / n;
    assert!((mean - 12.0).abs() < 0.1, "{mean}");
    assert!((var - 16.08).abs() < 0.6, "{var}");
}

#[test]
fn hidden_leds_and_distractors_are_rendered_as_configured() {
    let mut config = Config::default();
    config.camera.synthetic.hidden_leds = vec![1];
    config.camera.synthetic.distractors = vec![DistractorConfig {
        x: 0.5,
        y: 0.6,
        z: 0.3,
        relative_intensity: 1.0,
    }];
    let mut cam = SyntheticCamera::new(&config);
    let (frame, img) = cam.render_owned(&request(3, goal_pose()));
    assert!(frame.leds_px[1].is_none());
    assert_eq!(frame.distractors_in_image, 1);
    let k = config.camera.intrinsics();
    let plain = SyntheticCamera::new(&Config::default());
    let tr = LedProjection_of(&plain, &goal_pose())[1];
    let at = |p: [f64; 2]| img[p[1].round() as usize * 640 + p[0].round() as usize];
    assert!(at(tr) < 40, "hidden LED is dark");
    let d = k
        .project_world_point(
            &CameraPose::of_robot(&goal_pose()),
            &Point3::new(0.5, 0.6, 0.3),
        )
        .unwrap();
    assert!(at(d) > 100, "distractor is bright");
}

#[allow(non_snake_case)]
fn LedProjection_of(cam: &SyntheticCamera, pose: &Pose2) -> [[f64; 2]; 4] {
    keepsight_geometry::LedProjection::of(cam.intrinsics(), cam.landmark(), pose)
        .pixels
        .map(|p| p.unwrap())
}

#[test]
fn rotation_during_the_exposure_smears_spots_horizontally() {
    let mut config = Config::default();
    config.camera.synthetic.motion_blur = true;
    config.camera.synthetic.exposure_ms = 10.0;
    config.camera.synthetic.shot_noise = false;
    config.camera.synthetic.read_noise_dn = 0.0;
    let mut cam = SyntheticCamera::new(&config);
    let mut req = request(0, goal_pose());
    req.motion.omega_radps = 1.0; // 10 mrad in 10 ms: 5.5 px of travel at f = 554 px
    let (frame, img) = cam.render_owned(&req);
    let led = frame.leds_px[0].unwrap();
    let (c, q) = moments(img, 640, led, 9, 12.0);
    // A uniform 5.5 px streak adds 5.5²/12 = 2.5 px² to the horizontal second moment.
    assert!(q[0] - q[1] > 1.8, "{q:?}");
    assert!(
        (c[0] - led[0]).abs() < 0.2,
        "streak centred on the mid-exposure pixel"
    );
}

#[test]
fn strided_rendering_matches_owned_and_leaves_padding() {
    let config = Config::default();
    let mut cam = SyntheticCamera::new(&config);
    let mut buf = vec![0xAAu8; 700 * 480];
    cam.render_into(&request(7, goal_pose()), &mut buf, 700)
        .unwrap();
    let (_, owned) = cam.render_owned(&request(7, goal_pose()));
    for (row, orow) in buf.chunks(700).zip(owned.chunks(640)) {
        assert_eq!(&row[..640], orow);
        assert!(row[640..].iter().all(|&p| p == 0xAA));
    }
    let mut small = vec![0u8; 640 * 479];
    assert!(matches!(
        cam.render_into(&request(7, goal_pose()), &mut small, 640),
        Err(CameraError::BufferTooSmall { .. })
    ));
}

#[test]
fn unicycle_arcs_reverse_exactly() {
    let p = Pose2 {
        x_m: 1.0,
        y_m: -0.5,
        psi_rad: 0.4,
    };
    for omega in [0.0, 0.7] {
        let q = exact_arc(&exact_arc(&p, 0.3, omega, 0.5), 0.3, omega, -0.5);
        assert!((q.x_m - p.x_m).abs() < 1e-12 && (q.y_m - p.y_m).abs() < 1e-12);
        assert!((q.psi_rad - p.psi_rad).abs() < 1e-12);
    }
    let q = exact_arc(&p, 0.2, 0.0, 2.0);
    assert!((q.x_m - (1.0 + 0.4 * 0.4f64.cos())).abs() < 1e-12);
}

#[test]
fn calibrated_intrinsics_move_the_rendered_spots() {
    let mut config = Config::default();
    config.camera.synthetic.shot_noise = false;
    config.camera.synthetic.read_noise_dn = 0.0;
    let plain = config.clone();
    // Off-centre principal point, non-square pixels and barrel distortion.
    config.camera.fx_px = Some(520.0);
    config.camera.fy_px = Some(530.0);
    config.camera.cx_px = Some(335.0);
    config.camera.cy_px = Some(228.0);
    config.camera.distortion = [-0.25, 0.08, 0.0, 0.0, 0.0];
    let k = config.camera.intrinsics();
    assert_eq!((k.fx_px, k.cy_px), (520.0, 228.0));
    let pose = Pose2 {
        x_m: -1.0,
        y_m: 0.3,
        psi_rad: -0.25,
    };
    let mut cam = SyntheticCamera::new(&config);
    let expected = LedProjection_of(&cam, &pose);
    let (frame, img) = cam.render_owned(&request(0, pose));
    let bg = config.camera.synthetic.background_dn;
    let default_px = LedProjection_of(&SyntheticCamera::new(&plain), &pose);
    for (i, want) in expected.iter().enumerate() {
        assert_eq!(frame.leds_px[i], Some(*want));
        let (c, _) = moments(img, 640, *want, 5, bg);
        assert!(
            (c[0] - want[0]).hypot(c[1] - want[1]) < 0.3,
            "LED {i}: spot at {c:?}, calibrated projection {want:?}"
        );
    }
    let moved = expected
        .iter()
        .zip(default_px)
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .fold(0.0, f64::max);
    assert!(
        moved > 5.0,
        "the calibrated camera must differ from the hfov one"
    );
}
