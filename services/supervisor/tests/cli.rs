//! The `keepsight` binary: `check` and `sweep`, exit codes and the one-line error format.

mod common;

use common::config_path;
use std::process::{Command, Output};

fn keepsight(args: &[&str]) -> Output {
    Command::new(keepsight_test_support::binary("keepsight"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn stderr_line(out: &Output) -> String {
    let text = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(text.lines().count(), 1, "one line on stderr: {text:?}");
    text.trim_end().to_owned()
}

#[test]
fn check_prints_resolved_and_derived_values() {
    let paper = config_path("paper.toml");
    let out = keepsight(&["check", paper.to_str().unwrap()]);
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("law = \"five-mode\""));
    assert!(text.contains("estimator = \"vision\""));
    assert!(text.contains("# r_max_m = 2.4000"));
    assert!(text.contains("phi_edge_deg_at_r_min"));
}

#[test]
fn invalid_parameters_give_file_key_reason_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[controller]\nlambda_v_per_s = -1.0\n").unwrap();
    let out = keepsight(&["check", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let line = stderr_line(&out);
    assert!(
        line.starts_with(&format!("{}: controller.lambda_v_per_s: ", bad.display())),
        "{line}"
    );
    assert!(line.contains("> 0"), "{line}");

    let paper = config_path("paper.toml");
    let paper = paper.to_str().unwrap();
    for (set, key, reason) in [
        ("camera.hfov_deg=180", "camera.hfov_deg", "(1, 180)"),
        (
            "scenario.goal={x=0.0,y=0.0,psi_deg=0}",
            "scenario.goal",
            "from the landmark",
        ),
        (
            "scenario.goal={x=-0.3,y=0.0,psi_deg=0}",
            "scenario.goal",
            "cannot be seen",
        ),
        (
            "controller.epsilon_v_mps=0.0",
            "controller.epsilon_v_mps",
            "> 0",
        ),
    ] {
        let out = keepsight(&["check", paper, "--set", set]);
        assert_eq!(out.status.code(), Some(2), "{set}");
        let line = stderr_line(&out);
        assert!(line.contains(&format!(": {key}: ")), "{set}: {line}");
        assert!(line.contains(reason), "{set}: {line}");
    }
}

#[test]
fn sweep_writes_csv_svg_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let starts = dir.path().join("starts.csv");
    std::fs::write(
        &starts,
        "x,y,psi_deg\n-1.375,-2.382,60\n-1.8,0.4,-12.5\n-0.9,-0.3,18.4\n",
    )
    .unwrap();
    let out_dir = dir.path().join("out");
    let paper = config_path("paper.toml");
    let out = keepsight(&[
        "sweep",
        paper.to_str().unwrap(),
        "--starts",
        starts.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--set",
        "controller.estimator=\"ground-truth\"",
    ]);
    assert!(out.status.success(), "{out:?}");
    let csv = std::fs::read_to_string(out_dir.join("sweep.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "x,y,psi_deg,converged,verdict,final_position_error_m,final_heading_error_deg,max_abs_phi_deg,fov_violation_frames,path_length_m,sim_time_s,planned_length_m,path_over_planned,planner_word"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 3);
    for row in &rows {
        let cols: Vec<&str> = row.split(',').collect();
        assert_eq!(cols.len(), 14);
        // The five-mode law drives a longer way than the shortest path from every start.
        let over: f64 = cols[12].parse().unwrap();
        assert!(over > 1.0, "{row}");
        assert_eq!(cols[3], "true", "{row}");
        assert_eq!(cols[4], "converged", "{row}");
        assert_eq!(cols[8], "0", "{row}");
    }
    assert!(rows[0].starts_with("-1.375,-2.382,60,"));
    let svg = std::fs::read_to_string(out_dir.join("sweep.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("3 of 3 converged"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("sweep_summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["runs"], 3);
    assert_eq!(summary["converged_fraction"], 1.0);
}

#[test]
fn sweep_grid_covers_n_by_n_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = keepsight(&[
        "sweep",
        config_path("paper.toml").to_str().unwrap(),
        "--grid",
        "3",
        "--out",
        dir.path().to_str().unwrap(),
        "--set",
        "controller.estimator=\"ground-truth\"",
        "--set",
        "controller.law=\"ideal\"",
    ]);
    assert!(out.status.success(), "{out:?}");
    let csv = std::fs::read_to_string(dir.path().join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 9);
}

#[test]
fn sweep_rejects_bad_input_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let paper = config_path("paper.toml");
    let paper = paper.to_str().unwrap();
    let starts = dir.path().join("bad.csv");
    std::fs::write(&starts, "x,y\n1,2\n").unwrap();
    let out = keepsight(&["sweep", paper, "--starts", starts.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr_line(&out).starts_with(&format!("{}: (header): ", starts.display())));

    std::fs::write(&starts, "x,y,psi_deg\n1.5,0.0,180\n").unwrap();
    let sweep_dir = dir.path().join("not-written");
    let out = keepsight(&[
        "sweep",
        paper,
        "--starts",
        starts.to_str().unwrap(),
        "--set",
        "controller.estimator=\"ground-truth\"",
        "--out",
        sweep_dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let line = stderr_line(&out);
    assert!(
        line.contains("scenario.start") && line.contains("behind"),
        "{line}"
    );
    assert!(
        !sweep_dir.exists(),
        "a sweep with a bad start must not create its output directory"
    );

    let out = keepsight(&["sweep", paper]);
    assert_eq!(out.status.code(), Some(2), "--grid or --starts is required");
}

#[test]
fn sweep_runs_the_vision_sensing_chain_in_process() {
    let dir = tempfile::tempdir().unwrap();
    let paper = config_path("paper.toml");
    // paper.toml defaults to controller.estimator = "vision": render + detect + pose per frame.
    let out = keepsight(&[
        "sweep",
        paper.to_str().unwrap(),
        "--grid",
        "2",
        "--out",
        // Its own directory: keepsight refuses an --out that holds files it did not write.
        dir.path().join("sweep").to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.path().join("sweep").join("sweep.csv")).unwrap();
    let converged = csv
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(3) == Some("true"))
        .count();
    assert!(converged >= 1, "{csv}");
}

#[test]
fn teach_saves_goal_features_the_estimator_accepts() {
    let dir = tempfile::tempdir().unwrap();
    let features = dir.path().join("goal.json");
    let paper = config_path("paper.toml");
    let out = keepsight(&[
        "teach",
        paper.to_str().unwrap(),
        "--frames",
        "8",
        "--out",
        features.to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&features).unwrap()).unwrap();
    // The goal is 1.2 m in front of the landmark plane.
    let d_star = saved["d_star_m"].as_f64().unwrap();
    assert!((d_star - 1.2).abs() < 0.01, "d* = {d_star}");
    assert_eq!(saved["frames_averaged"], 8);
    // A sweep whose estimator uses the taught features still converges.
    let set = format!("estimator.goal_features_file=\"{}\"", features.display());
    let starts = dir.path().join("starts.csv");
    std::fs::write(&starts, "x,y,psi_deg\n-1.9,-0.6,17.5\n").unwrap();
    let out = keepsight(&[
        "sweep",
        paper.to_str().unwrap(),
        "--starts",
        starts.to_str().unwrap(),
        "--set",
        &set,
        "--out",
        // Its own directory: keepsight refuses an --out that holds files it did not write.
        dir.path().join("sweep").to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.path().join("sweep").join("sweep.csv")).unwrap();
    assert_eq!(
        csv.lines().nth(1).unwrap().split(',').nth(3),
        Some("true"),
        "{csv}"
    );
}

#[test]
fn teach_without_a_target_file_is_bad_input() {
    let paper = config_path("paper.toml");
    let out = keepsight(&["teach", paper.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr_line(&out).contains("estimator.goal_features_file"));
}

#[test]
fn record_writes_a_lossless_video_with_truth() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("rec.mkv");
    let paper = config_path("paper.toml");
    let out = keepsight(&[
        "record",
        paper.to_str().unwrap(),
        "--out",
        video.to_str().unwrap(),
        "--set",
        "scenario.start={x=-1.5455,y=-0.4141,psi_deg=15.0}",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(video.metadata().unwrap().len() > 100_000);
    let truth = std::fs::read_to_string(dir.path().join("rec.truth.csv")).unwrap();
    assert!(truth.lines().count() > 100, "one truth row per frame");
}

/// Every subcommand `keepsight` hands to a sibling binary finds it when the tests run:
/// the tests get `keepsight` from keepsight-test-support, which builds every workspace
/// binary, so a subcommand whose binary nothing built fails here, not on a user's machine.
#[test]
fn every_dispatched_subcommand_finds_its_binary() {
    for sub in ["teach", "record", "calibrate", "doctor", "bench"] {
        let out = keepsight(&[sub, "--help"]);
        assert!(
            out.status.success(),
            "keepsight {sub} --help: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// A `keepsight` without its siblings names the build command of its own profile.
#[test]
fn a_missing_sibling_names_the_build_command_of_the_profile() {
    let tmp = tempfile::tempdir().unwrap();
    for (dir, command) in [
        ("debug", "cargo build --workspace --bins"),
        ("release", "cargo build --release --workspace --bins"),
    ] {
        let bin_dir = tmp.path().join("target").join(dir);
        std::fs::create_dir_all(bin_dir.join(".fingerprint")).unwrap();
        let alone = bin_dir.join("keepsight");
        std::fs::copy(keepsight_test_support::binary("keepsight"), &alone).unwrap();
        let out = Command::new(&alone)
            .args(["teach", "--help"])
            .env("PATH", "/nonexistent")
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{out:?}");
        let line = stderr_line(&out);
        assert!(line.contains("keepsight-media"), "{line}");
        assert!(line.contains(&format!("`{command}`")), "{dir}: {line}");
    }
}

/// `plan` prints the shortest path and the configured law's path beside it, and draws both.
#[test]
fn plan_prints_the_shortest_path_beside_the_law_path() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("plan.svg");
    let paper = config_path("paper.toml");
    let plan = |law: &str, extra: &[&str]| {
        let set = format!("controller.law=\"{law}\"");
        let mut args = vec![
            "plan",
            paper.to_str().unwrap(),
            "--set",
            "controller.estimator=\"ground-truth\"",
            "--set",
            &set,
        ];
        args.extend_from_slice(extra);
        let out = keepsight(&args);
        assert!(out.status.success(), "{out:?}");
        String::from_utf8(out.stdout).unwrap()
    };
    let json: serde_json::Value = serde_json::from_str(&plan(
        "five-mode",
        &["--json", "--svg", svg.to_str().unwrap()],
    ))
    .unwrap();
    assert_eq!(json["word"], "T*A*T", "{json}");
    let l_star = json["length_m"].as_f64().unwrap();
    assert!(l_star > 4.0 && l_star < 5.0, "{json}");
    assert!(json["driven_length_m"].as_f64().unwrap() >= l_star);
    assert_eq!(json["law"], "five-mode");
    assert_eq!(json["law_converged"], true);
    assert!(json["law_over_planned"].as_f64().unwrap() > 1.2, "{json}");
    let drawn = std::fs::read_to_string(&svg).unwrap();
    assert!(drawn.contains("shortest path T*A*T") && drawn.contains("five-mode law drives"));
    // The shortest-path law drives close to it (a boundary arc: within 1.15 L*).
    let text = plan("shortest-path", &[]);
    assert!(text.contains("word = \"T*A*T\""), "{text}");
    let over: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("law_over_planned = "))
        .unwrap()
        .parse()
        .unwrap();
    assert!(over > 1.0 && over <= 1.15, "{text}");
}

/// An unknown law is bad input: one line naming the key and the three laws, exit 2.
#[test]
fn plan_rejects_an_unknown_law_with_exit_2() {
    let paper = config_path("paper.toml");
    let out = keepsight(&[
        "plan",
        paper.to_str().unwrap(),
        "--set",
        "controller.law=\"shortest\"",
    ]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let line = stderr_line(&out);
    assert!(line.contains("controller.law"), "{line}");
    assert!(
        line.contains("shortest-path") && line.contains("five-mode"),
        "{line}"
    );
}
