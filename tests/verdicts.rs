//! Honest outcomes through the real processes: a run that reaches the goal after losing the
//! landmark is not `converged` (verdict `reached-with-fov-violations`, exit 1, the same in
//! the one-line summary, `summary.json` and `report.md`, and in `sweep`), and a motor link
//! that goes down near the end of a run is counted the same in the driver's log and in
//! `summary.json`.

use keepsight_e2e::{RunResult, Sandbox};
use std::path::Path;

const PAPER: &str = "configs/paper.toml";

/// The paper's scenario with ground-truth poses (the controller does not need the landmark
/// to steer) on a plant that turns slowly (0.5 rad/s² instead of 8): the robot overshoots
/// its turns, the landmark leaves the image on the way (|phi| reaches about 41 deg against
/// the 30 deg half field of view), and it still reaches the goal.
const OUT_OF_VIEW: [&str; 4] = [
    "--set",
    "controller.estimator=\"ground-truth\"",
    "--set",
    "plant.angular_accel_max_radps2=0.5",
];

fn stdout(run: &RunResult) -> String {
    String::from_utf8_lossy(&run.output.stdout).into_owned()
}

/// The `| FOV-violation frames | N |` row of report.md.
fn report_fov_frames(report: &str) -> u64 {
    report
        .lines()
        .find_map(|l| l.strip_prefix("| FOV-violation frames | "))
        .and_then(|rest| rest.trim_end_matches(" |").parse().ok())
        .unwrap_or_else(|| panic!("no FOV-violation row in report.md:\n{report}"))
}

#[test]
fn a_run_driven_out_of_view_that_reaches_the_goal_is_not_converged_in_any_output() {
    let sb = Sandbox::new();
    let run = sb.run("out-of-view", PAPER, &OUT_OF_VIEW);
    run.assert_exit(1);
    let s = run.summary();
    let frames = s["fov_violation_frames"].as_u64().unwrap();
    eprintln!(
        "reached the goal with {frames} FOV-violation frames, max |phi| {} deg, final error {} m",
        s["max_abs_phi_deg"], s["final_position_error_m"]
    );
    assert!(frames > 0, "{s:#}");
    assert!(s["max_abs_phi_deg"].as_f64().unwrap() > 30.0, "{s:#}");
    assert_eq!(s["verdict"], "reached-with-fov-violations", "{s:#}");
    assert_eq!(s["converged"], false, "{s:#}");
    assert_eq!(s["reached"], true, "{s:#}");
    assert_eq!(s["stop_reason"], "goal-reached", "{s:#}");
    // report.md: the same verdict and the same frame count.
    let report = run.file("report.md").unwrap();
    assert!(
        report.contains("Verdict: **reached-with-fov-violations**"),
        "{report}"
    );
    assert!(
        report.contains(&format!("({frames} FOV-violation frames)")),
        "{report}"
    );
    assert_eq!(report_fov_frames(&report), frames);
    // The one-line summary.
    let line = stdout(&run);
    assert!(
        line.contains("NOT converged: reached the goal but did not keep the landmark in view")
            && line.contains(&format!("{frames} FOV-violation frames")),
        "{line}"
    );
    assert!(!line.contains(": converged"), "{line}");
}

#[test]
fn a_run_that_keeps_the_landmark_in_view_is_converged_in_every_output() {
    let sb = Sandbox::new();
    let run = sb.run(
        "in-view",
        PAPER,
        &["--set", "controller.estimator=\"ground-truth\""],
    );
    run.assert_exit(0);
    let s = run.summary();
    assert_eq!(
        (&s["verdict"], &s["converged"], &s["fov_violation_frames"]),
        (&"converged".into(), &true.into(), &0.into()),
        "{s:#}"
    );
    let report = run.file("report.md").unwrap();
    assert!(report.contains("Verdict: **converged**"), "{report}");
    assert_eq!(report_fov_frames(&report), 0);
    assert!(
        stdout(&run).contains(": converged (converged with the landmark in view on every frame)")
    );
}

/// `sweep.csv` rows: (converged, verdict, fov_violation_frames).
fn sweep_rows(csv: &str) -> Vec<(String, String, u64)> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (c, v, f) = (
        col("converged"),
        col("verdict"),
        col("fov_violation_frames"),
    );
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            (
                cells[c].to_owned(),
                cells[v].to_owned(),
                cells[f].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn sweep_counts_a_start_that_lost_the_landmark_as_not_converged() {
    let sb = Sandbox::new();
    let dir = sb.out.path().join("sweep");
    let out = sb
        .keepsight()
        .args(["sweep", PAPER, "--grid", "3", "--out"])
        .arg(&dir)
        .args(OUT_OF_VIEW)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = sweep_rows(&std::fs::read_to_string(dir.join("sweep.csv")).unwrap());
    for (converged, verdict, frames) in &rows {
        match verdict.as_str() {
            "converged" => assert!(converged == "true" && *frames == 0),
            "reached-with-fov-violations" => assert!(converged == "false" && *frames > 0),
            "not-converged" => assert_eq!(converged, "false"),
            other => panic!("verdict {other}"),
        }
    }
    let lost = rows
        .iter()
        .filter(|r| r.1 == "reached-with-fov-violations")
        .count();
    assert!(lost > 0, "no start lost the landmark: {rows:?}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep_summary.json")).unwrap())
            .unwrap();
    let converged = rows.iter().filter(|r| r.0 == "true").count();
    assert_eq!(summary["converged"], converged, "{summary:#}");
    assert_eq!(summary["reached_with_fov_violations"], lost, "{summary:#}");
    assert!(
        text.contains(&format!(
            "{converged} converged ({:.1}%), {lost} reached the goal with FOV violations",
            100.0 * converged as f64 / rows.len() as f64
        )),
        "{text}"
    );
}

/// Lines of `log` that contain `needle`.
fn count_lines(log: &Path, needle: &str) -> usize {
    std::fs::read_to_string(log)
        .unwrap_or_else(|e| panic!("{}: {e}", log.display()))
        .lines()
        .filter(|l| l.contains(needle))
        .count()
}

/// The serial cable unplugged 4 s before the end of a realtime HIL run and never back: the
/// run ends on its time limit with the link down, and the outage is counted once in the
/// driver's log and once in `summary.json`, with the 4 s it lasted.
fn link_down_at_the_end(protocol: &str) {
    let sb = Sandbox::new();
    let dir = sb.out.path().join(protocol);
    let port = format!(
        "motor.port=\"{}\"",
        sb.out.path().join(format!("{protocol}.tty")).display()
    );
    let output = sb
        .keepsight()
        .env("RUST_LOG", "info")
        .args(["run", &format!("configs/hil-{protocol}.toml"), "--out"])
        .arg(&dir)
        .args(["--set", "supervisor.progress=false", "--set", &port])
        .args([
            "--set",
            "scenario.time_limit_s=8",
            "--set",
            "motor.link_outage_s=30",
        ])
        .args(["--fault", "motor-link@4"])
        .output()
        .unwrap();
    let run = RunResult { dir, output };
    run.assert_exit(1);
    let s = run.summary();
    let d = &s["drive"];
    eprintln!("{protocol}: {d:#}");
    assert_eq!(s["stop_reason"], "time-limit", "{s:#}");
    assert_eq!(s["verdict"], "not-converged", "{s:#}");
    assert_eq!(s["faults"][0]["fired"], true, "{s:#}");
    assert_eq!(d["link_down_at_end"], true, "{d:#}");
    let down_s = d["link_down_s"].as_f64().unwrap();
    assert!((3.5..4.6).contains(&down_s), "{d:#}");
    // The driver (the run's `plant` service) logs each outage once, with its count.
    let log = run.dir.join("logs/plant.log");
    let logged = count_lines(&log, "motor link down");
    assert_eq!(logged, 1, "{}", log.display());
    assert_eq!(d["link_outages"], logged, "{d:#}");
}

#[test]
fn roboclaw_link_down_at_the_end_counts_the_same_in_log_and_summary() {
    link_down_at_the_end("roboclaw");
}

#[test]
fn arduino_link_down_at_the_end_counts_the_same_in_log_and_summary() {
    link_down_at_the_end("arduino");
}
