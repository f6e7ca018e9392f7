use super::*;

fn err(text: &str, overrides: &[&str]) -> ConfigError {
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    parse("test.toml", text, &ov).expect_err("config should be rejected")
}

#[test]
fn empty_file_gives_valid_defaults() {
    let c = parse("test.toml", "", &[]).unwrap();
    assert_eq!(c, Config::default());
    assert!((c.r_star_m() - 1.2).abs() < 1e-12);
    assert!((c.r_max_m() - 2.4).abs() < 1e-12);
}

#[test]
fn resolved_config_round_trips_through_toml() {
    let c = parse("test.toml", "[controller]\nlaw = \"ideal\"\n", &[]).unwrap();
    let again = parse("again.toml", &c.to_toml(), &[]).unwrap();
    assert_eq!(c, again);
}

#[test]
fn unknown_key_is_named() {
    let e = err("[controller]\nv_max = 0.3\n", &[]);
    assert_eq!(e.file, "test.toml");
    assert!(e.key.contains("v_max"), "{e}");
    assert!(e.reason.contains("unknown field"), "{e}");
}

#[test]
fn wrong_type_is_named() {
    let e = err("[controller]\nv_max_mps = \"fast\"\n", &[]);
    assert_eq!(e.key, "controller.v_max_mps");
    assert!(e.reason.contains("invalid type"), "{e}");
}

#[test]
fn malformed_toml_gives_line_and_column() {
    let e = err("[scenario\nseed = 1\n", &[]);
    assert!(e.key.starts_with("(syntax, line 1"), "{e}");
}

#[test]
fn non_positive_gain_is_rejected() {
    let e = err("[controller]\nlambda_v_per_s = 0.0\n", &[]);
    assert_eq!(e.key, "controller.lambda_v_per_s");
    assert!(e.reason.contains("> 0"));
}

#[test]
fn a_rehearsal_lead_beyond_half_the_frame_period_is_rejected() {
    let e = err("[camera]\nfps = 30\nrehearsal_lead_ms = 17\n", &[]);
    assert_eq!(e.key, "camera.rehearsal_lead_ms");
    assert!(e.reason.contains("16.6"), "{e}");
    let ok = parse(
        "t.toml",
        "[camera]\nfps = 30\nrehearsal_lead_ms = 16\n",
        &[],
    )
    .unwrap();
    assert_eq!(
        ok.camera.rehearsal_lead(),
        Some(std::time::Duration::from_millis(16))
    );
    let off = parse("t.toml", "[camera]\nrehearsal_lead_ms = 0\n", &[]).unwrap();
    assert_eq!(off.camera.rehearsal_lead(), None);
}

#[test]
fn fov_of_180_degrees_is_rejected() {
    let e = err("[camera]\nhfov_deg = 180\n", &[]);
    assert_eq!(e.key, "camera.hfov_deg");
}

#[test]
fn goal_at_the_landmark_is_rejected() {
    let e = err("", &["scenario.goal={x=0.0,y=0.0,psi_deg=0}"]);
    assert_eq!(e.key, "scenario.goal");
}

#[test]
fn goal_too_close_to_see_the_landmark_is_rejected() {
    let e = err("", &["scenario.goal={x=-0.3,y=0.0,psi_deg=0}"]);
    assert_eq!(e.key, "scenario.goal");
    assert!(e.reason.contains("cannot be seen"), "{e}");
}

#[test]
fn start_behind_the_landmark_is_rejected() {
    let e = err("", &["scenario.start={x=1.5,y=0.0,psi_deg=180}"]);
    assert_eq!(e.key, "scenario.start");
}

#[test]
fn set_overrides_nested_keys() {
    let ov = vec![
        "scenario.start={x=-2.0,y=0.8,psi_deg=190}".to_string(),
        "controller.law=\"ideal\"".to_string(),
    ];
    let c = parse("test.toml", "", &ov).unwrap();
    assert_eq!(c.scenario.start.x, -2.0);
    assert_eq!(c.controller.law, ControlLaw::Ideal);
}

#[test]
fn bad_set_is_reported_against_set() {
    let e = err("", &["controller.law=ideal"]);
    assert_eq!(e.file, "--set");
    assert_eq!(e.key, "controller.law");
    let e = err("", &["no_equals_sign"]);
    assert_eq!(e.file, "--set");
    let e = err("", &["controller.law=\"sideways\""]);
    assert_eq!(e.file, "--set");
    assert!(e.reason.contains("unknown variant"), "{e}");
}

#[test]
fn ground_truth_needs_the_simulated_plant() {
    let e = err(
        "",
        &[
            "plant.kind=\"motor-driver\"",
            "plant.service=\"my-motor-driver\"",
            "motor.port=\"/dev/ttyUSB0\"",
            "scenario.timing=\"realtime\"",
            "camera.backend=\"device\"",
            "controller.estimator=\"ground-truth\"",
        ],
    );
    assert_eq!(e.key, "controller.estimator");
}

#[test]
fn missing_file_is_named() {
    let e = load(std::path::Path::new("/nonexistent/k.toml"), &[]).unwrap_err();
    assert_eq!(e.file, "/nonexistent/k.toml");
    assert_eq!(e.key, "(file)");
}

#[test]
fn cpu_latency_limit_is_optional_and_bounded() {
    assert_eq!(Config::default().supervisor.cpu_latency_limit_us, None);
    let e = err("[supervisor]\ncpu_latency_limit_us = 2000000\n", &[]);
    assert_eq!(e.key, "supervisor.cpu_latency_limit_us");
    assert!(e.reason.contains("at most"), "{}", e.reason);
    let e = err("[supervisor]\ncpu_latency_limit_us = -1\n", &[]);
    assert_eq!(e.key, "supervisor.cpu_latency_limit_us");
}

#[test]
fn realtime_priority_above_99_is_rejected() {
    let e = err("[supervisor]\nrealtime_priority = 120\n", &[]);
    assert_eq!(e.key, "supervisor.realtime_priority");
}

/// Every time and count key with a value the machine cannot hold or that makes no sense:
/// rejected at load, naming the key and the allowed range.
#[test]
fn time_and_count_keys_have_ranges() {
    let keys = [
        "supervisor.ready_timeout_ms",
        "supervisor.topic_deadline_ms",
        "supervisor.restart.camera.backoff_ms",
        "supervisor.restart.pose-estimator.backoff_ms",
        "supervisor.restart.controller.backoff_ms",
        "supervisor.restart.plant.backoff_ms",
        "supervisor.restart.controller.window_s",
        "controller.pose_timeout_ms",
        "controller.search_max_turns",
        "scenario.time_limit_s",
        "plant.watchdog_ms",
        "plant.step_ms",
        "camera.fps",
        "camera.synthetic.exposure_ms",
        "camera.rehearsal_lead_ms",
        "estimator.border_margin_px",
    ];
    for key in keys {
        for value in ["1e300", "-1.0", "nan", "inf", "-inf"] {
            let e = err("", &[&format!("{key}={value}")]);
            assert_eq!(e.key, key, "{key}={value}: {e}");
            assert_eq!(e.file, "--set", "{key}={value}: {e}");
            assert!(e.reason.contains("within"), "{key}={value}: {e}");
        }
    }
    let counts = [
        ("supervisor.restart.camera.max_restarts", "100000"),
        ("controller.invalid_poses_before_search", "0"),
        ("estimator.min_blob_area_px", "0"),
        ("estimator.max_blob_area_px", "4000000000"),
        ("estimator.roi_half_size_px", "100000"),
    ];
    for (key, value) in counts {
        let e = err("", &[&format!("{key}={value}")]);
        assert_eq!(e.key, key, "{key}={value}: {e}");
        assert!(e.reason.contains("within"), "{key}={value}: {e}");
    }
}

#[test]
fn set_values_are_blamed_on_set_and_file_values_on_the_file() {
    let e = err("", &["supervisor.ready_timeout_ms=1e300"]);
    assert_eq!(e.file, "--set");
    let e = err("[supervisor]\nready_timeout_ms = 1e300\n", &[]);
    assert_eq!(e.file, "test.toml");
    // A whole table set on the command line is blamed for the key inside it.
    let e = err("", &["scenario.goal={x=-1.2,y=0,psi_deg=180}"]);
    assert_eq!(
        (e.file.as_str(), e.key.as_str()),
        ("--set", "scenario.goal.psi_deg")
    );
    let e = err("[scenario]\ntime_limit_s = -1\n", &["scenario.seed=3"]);
    assert_eq!(
        (e.file.as_str(), e.key.as_str()),
        ("test.toml", "scenario.time_limit_s")
    );
}

#[test]
fn wrong_type_for_a_word_lists_the_allowed_words() {
    let e = err("", &["scenario.timing=1"]);
    assert_eq!(
        (e.file.as_str(), e.key.as_str()),
        ("--set", "scenario.timing")
    );
    assert!(e.reason.contains("\"realtime\""), "{e}");
    assert!(e.reason.contains("\"lockstep\""), "{e}");
    let e = err("[controller]\nlaw = 3\n", &[]);
    assert_eq!(e.file, "test.toml");
    assert!(e.reason.contains("\"five-mode\""), "{e}");
    // Not a word key: no list.
    let e = err("", &["scenario.seed=\"x\""]);
    assert!(!e.reason.contains("allowed values"), "{e}");
}

#[test]
fn set_with_anything_after_the_value_is_rejected() {
    for junk in [
        "scenario.seed=1\nscenario.time_limit_s=5",
        "scenario.seed=1\n[camera]\nfps=5",
        "scenario.seed=1\nv=2",
    ] {
        let e = err("", &[junk]);
        assert_eq!(e.file, "--set", "{junk:?}: {e}");
        assert_eq!(e.key, "scenario.seed", "{junk:?}: {e}");
        assert!(!e.to_string().contains('\n'), "one line: {e}");
    }
    // A comment after the value is still one value.
    parse("t.toml", "", &["scenario.seed=1 # one".into()]).unwrap();
}

#[test]
fn goal_heading_must_keep_the_landmark_in_view() {
    let e = err("", &["scenario.goal={x=-1.2,y=0,psi_deg=180}"]);
    assert_eq!(e.key, "scenario.goal.psi_deg");
    assert!(e.reason.contains("turn the camera away"), "{e}");
    let goal = "[scenario]\ngoal = { x = -1.2, y = 0.0, psi_deg = 0.0 }\n";
    let e = err(goal, &["scenario.goal.psi_deg=40"]);
    assert_eq!(
        (e.file.as_str(), e.key.as_str()),
        ("--set", "scenario.goal.psi_deg")
    );
    // The configs' goals (psi 0 and 20 deg at r* = 1.2 m) stay valid.
    parse("t.toml", goal, &["scenario.goal.psi_deg=20".into()]).unwrap();
    parse("t.toml", goal, &["scenario.goal.psi_deg=-20".into()]).unwrap();
}

#[test]
fn file_camera_is_rejected_in_lockstep() {
    let e = err("", &["camera.backend=\"file\""]);
    assert_eq!(e.key, "camera.backend");
    assert!(e.reason.contains("realtime"), "{e}");
    parse(
        "t.toml",
        "",
        &[
            "camera.backend=\"file\"".into(),
            "scenario.timing=\"realtime\"".into(),
        ],
    )
    .unwrap();
}

const CALIBRATED: &str = "[camera]\nwidth_px = 640\nheight_px = 480\nfx_px = 600.0\n\
                          fy_px = 602.0\ncx_px = 330.5\ncy_px = 236.0\n\
                          distortion = [-0.2, 0.05, 0.001, -0.001, 0.0]\n";

#[test]
fn full_intrinsics_override_the_field_of_view() {
    let c = parse("test.toml", CALIBRATED, &[]).unwrap();
    let k = c.camera.intrinsics();
    assert_eq!(
        (k.fx_px, k.fy_px, k.cx_px, k.cy_px),
        (600.0, 602.0, 330.5, 236.0)
    );
    assert_eq!(k.distortion, [-0.2, 0.05, 0.001, -0.001, 0.0]);
    // hfov_deg (default 60) is not used: 2 atan(320 / 600) is about 56.1 degrees.
    assert!((2.0 * k.half_hfov_rad().to_degrees() - 56.145).abs() < 0.01);
    let again = parse("again.toml", &c.to_toml(), &[]).unwrap();
    assert_eq!(c, again);
}

#[test]
fn without_full_intrinsics_the_resolved_config_has_no_intrinsics_keys() {
    let c = parse("test.toml", "", &[]).unwrap();
    let text = c.to_toml();
    for key in ["fx_px", "fy_px", "cx_px", "cy_px"] {
        assert!(!text.contains(key), "{key} in\n{text}");
    }
    let k = c.camera.intrinsics();
    assert_eq!((k.cx_px, k.cy_px), (319.5, 239.5));
}

#[test]
fn partial_intrinsics_name_the_missing_key() {
    let e = err("[camera]\nfx_px = 600.0\nfy_px = 600.0\n", &[]);
    assert_eq!(e.key, "camera.cx_px");
    assert!(e.reason.contains("fx_px, fy_px"), "{e}");
}

#[test]
fn bad_intrinsics_are_rejected() {
    for (set, key, words) in [
        ("camera.fx_px=-1.0", "camera.fx_px", "> 0"),
        ("camera.fy_px=1500.0", "camera.fy_px", "aspect"),
        ("camera.cx_px=640.0", "camera.cx_px", "inside the image"),
        ("camera.cy_px=-1.0", "camera.cy_px", "inside the image"),
        ("camera.cy_px=nan", "camera.cy_px", "inside the image"),
        ("camera.fx_px=1.0", "camera.fx_px", "too short"),
    ] {
        let e = err(CALIBRATED, &[set]);
        assert_eq!(e.key, key, "{set}: {e}");
        assert!(e.reason.contains(words), "{set}: {e}");
    }
}

#[test]
fn lock_memory_and_cpu_affinity_parse_and_validate() {
    let c = parse(
        "test.toml",
        "[supervisor]\nlock_memory = true\n[supervisor.cpu_affinity]\ncamera = [1]\ncontroller = [0, 1]\n",
        &[],
    )
    .unwrap();
    assert!(c.supervisor.lock_memory);
    assert_eq!(c.supervisor.cpu_affinity["controller"], vec![0, 1]);
    assert_eq!(parse("again.toml", &c.to_toml(), &[]).unwrap(), c);
    assert!(!Config::default().to_toml().contains("cpu_affinity"));
    for (set, key, words) in [
        (
            "supervisor.cpu_affinity.camra=[1]",
            "supervisor.cpu_affinity.camra",
            "unknown service",
        ),
        (
            "supervisor.cpu_affinity.plant=[]",
            "supervisor.cpu_affinity.plant",
            "no core",
        ),
        (
            "supervisor.cpu_affinity.plant=[4096]",
            "supervisor.cpu_affinity.plant",
            "out of range",
        ),
    ] {
        let e = err("", &[set]);
        assert_eq!(e.key, key, "{set}: {e}");
        assert!(e.reason.contains(words), "{set}: {e}");
    }
}

#[test]
fn a_split_pipeline_needs_a_link_realtime_and_a_token() {
    let split = "supervisor.services=[\"controller\",\"plant\"]";
    let e = err("", &[split, "scenario.timing=\"realtime\""]);
    assert_eq!(e.key, "supervisor.services");
    assert!(e.reason.contains("[link] is not enabled"), "{}", e.reason);
    let linked = ["link.enabled=true", "link.connect=[\"tcp/10.0.0.1:7447\"]"];
    let e = err(
        "",
        &[split, linked[0], linked[1], "scenario.timing=\"lockstep\""],
    );
    assert_eq!(e.key, "scenario.timing");
    let e = err(
        "",
        &[split, linked[0], linked[1], "scenario.timing=\"realtime\""],
    );
    assert_eq!(e.key, "link.token_file");
    let e = err(
        "",
        &[
            split,
            linked[0],
            linked[1],
            "scenario.timing=\"realtime\"",
            "link.token_file=\"/etc/t\"",
        ],
    );
    assert_eq!(
        e.key, "link.credential_file",
        "imports need an authenticated link"
    );
    let ok = parse(
        "t.toml",
        "",
        &[
            split,
            linked[0],
            linked[1],
            "scenario.timing=\"realtime\"",
            "link.token_file=\"/etc/t\"",
            "link.credential_file=\"/etc/c\"",
        ]
        .map(String::from),
    )
    .unwrap();
    assert!(ok.supervisor.split() && !ok.supervisor.runs("camera") && ok.supervisor.runs("plant"));
    // The control host takes in only what the camera host publishes; it sends the rest.
    assert_eq!(ok.link.imports(&ok.supervisor), ["vision/pose"]);
    assert_eq!(
        ok.link.direction("control/command", &ok.supervisor),
        Some(crate::LinkDirection::Export)
    );
    let mut camera_host = ok.clone();
    camera_host.supervisor.services = Some(vec!["camera".into(), "pose-estimator".into()]);
    assert_eq!(
        camera_host.link.imports(&camera_host.supervisor),
        ["control/command", "plant/state", "control/status"]
    );
    let mut whole = ok.clone();
    whole.supervisor.services = None;
    assert!(
        whole.link.imports(&whole.supervisor).is_empty(),
        "a host that runs the whole pipeline imports nothing"
    );
    let e = err(
        "",
        &["supervisor.services=[\"camera\",\"controller\",\"plant\"]"],
    );
    assert!(e.reason.contains("same host"), "{}", e.reason);
    let e = err("", &["supervisor.services=[\"camera\",\"camera\"]"]);
    assert!(e.reason.contains("twice"), "{}", e.reason);
    let e = err("", &["supervisor.services=[\"motors\"]"]);
    assert!(
        e.reason.contains("unknown service `motors`"),
        "{}",
        e.reason
    );
}

#[test]
fn link_endpoints_and_topics_are_checked() {
    let e = err("", &["link.enabled=true"]);
    assert_eq!(e.key, "link.listen");
    let e = err("", &["link.listen=[\"udp/0.0.0.0:7447\"]"]);
    assert!(e.key == "link.listen" && e.reason.contains("udp"), "{e:?}");
    let e = err("", &["link.topics=[\"camera/frame\"]"]);
    assert!(
        e.key == "link.topics" && e.reason.contains("camera's host"),
        "{e:?}"
    );
    let e = err("", &["link.topics=[\"vision/pose\",\"vision/pose\"]"]);
    assert!(e.reason.contains("twice"), "{e:?}");
    let e = err("", &["link.mode=\"mesh\""]);
    assert_eq!(e.key, "link.mode");
    // Reachable from the network without a credential: refused unless accepted explicitly.
    let open = ["link.enabled=true", "link.listen=[\"tcp/0.0.0.0:7447\"]"];
    let e = err("", &open);
    assert_eq!(e.key, "link.listen");
    assert!(
        e.reason.contains("link.credential_file") && e.reason.contains("tcp/0.0.0.0:7447"),
        "{}",
        e.reason
    );
    let accepted = parse(
        "t.toml",
        "",
        &[open[0], open[1], "link.allow_unauthenticated=true"].map(String::from),
    )
    .unwrap();
    assert_eq!(accepted.link.warnings().len(), 1);
    let loopback = parse(
        "t.toml",
        "",
        &["link.enabled=true", "link.listen=[\"tcp/127.0.0.1:7447\"]"].map(String::from),
    )
    .unwrap();
    assert!(loopback.link.warnings().is_empty());
    let guarded = parse(
        "t.toml",
        "",
        &[open[0], open[1], "link.credential_file=\"/etc/c\""].map(String::from),
    )
    .unwrap();
    assert!(guarded.link.warnings().is_empty() && guarded.link.authenticated());
    let e = err(
        "",
        &[
            open[0],
            open[1],
            "link.credential_file=\"/etc/c\"",
            "link.allow_unauthenticated=true",
        ],
    );
    assert_eq!(e.key, "link.allow_unauthenticated");
}
