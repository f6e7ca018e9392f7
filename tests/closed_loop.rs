//! The closed loop through all five processes over iceoryx2: convergence in lockstep and in
//! realtime, lockstep determinism, and two runs on one machine not interfering.

use keepsight_e2e::{SHORT_START, Sandbox};

const PAPER: &str = "configs/paper.toml";
const TRAJECTORY_HEADER: &str = "t_s,x,y,psi,r,theta,phi,mode,v,omega";

fn assert_converged(summary: &serde_json::Value) {
    assert_eq!(summary["converged"], true, "{summary:#}");
    assert_eq!(summary["fov_violation_frames"], 0, "{summary:#}");
    assert!(
        summary["final_position_error_m"].as_f64().unwrap() < 0.02,
        "{summary:#}"
    );
    assert!(
        summary["final_heading_error_deg"].as_f64().unwrap() < 1.0,
        "{summary:#}"
    );
}

#[test]
fn paper_scenario_converges_through_five_processes_in_lockstep() {
    let sb = Sandbox::new();
    let run = sb.run("paper", PAPER, &[]);
    run.assert_exit(0);
    let s = run.summary();
    assert_converged(&s);
    assert_eq!(s["estimator"], "vision");
    // Lockstep: nothing skipped or lost on any recorded topic.
    for topic in ["plant_states", "commands", "pose_frames"] {
        assert_eq!(s["gaps"][topic], 0, "{topic}: {:#}", s["gaps"]);
    }
    assert_eq!(s["timing"], "lockstep");
    assert!(s["frames"].as_u64().unwrap() > 300);
    assert!(run.trajectory().starts_with(TRAJECTORY_HEADER));
    assert!(
        run.file("latency.csv").is_none(),
        "latency.csv is for realtime runs"
    );
    // r(0) = 2.75 > r_max: the S-curve starts in mode 3 and ends on the radial line.
    let modes = run.mode_sequence();
    let first_active = modes.iter().find(|m| *m != "idle").unwrap();
    assert_eq!(first_active, "rotate-to-other-edge", "{modes:?}");
    let tail: Vec<&str> = modes.iter().rev().take(2).map(String::as_str).collect();
    assert_eq!(tail, ["done", "radial"], "{modes:?}");
    for m in ["drive-in", "rotate-to-edge", "drive-out"] {
        assert!(modes.iter().any(|x| x == m), "{m} missing from {modes:?}");
    }
    for f in ["report.md", "trajectory.svg", "errors.svg"] {
        assert!(run.dir.join(f).metadata().unwrap().len() > 100, "{f}");
    }
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn lockstep_runs_are_byte_identical() {
    let sb = Sandbox::new();
    let a = sb.run("a", PAPER, &[]);
    let b = sb.run("b", PAPER, &[]);
    a.assert_exit(0);
    b.assert_exit(0);
    assert!(a.trajectory().lines().count() > 300);
    assert!(
        a.trajectory() == b.trajectory(),
        "trajectory.csv differs between two lockstep runs"
    );
}

#[test]
fn short_scenario_converges_in_realtime() {
    let sb = Sandbox::new();
    let run = sb.run(
        "rt",
        PAPER,
        &[
            "--set",
            SHORT_START,
            "--set",
            "scenario.timing=\"realtime\"",
        ],
    );
    run.assert_exit(0);
    let s = run.summary();
    assert_converged(&s);
    assert_eq!(s["timing"], "realtime");
    // Realtime: the scenario took about as long on the wall clock.
    let (sim, wall) = (
        s["sim_time_s"].as_f64().unwrap(),
        s["wall_time_s"].as_f64().unwrap(),
    );
    assert!(wall > 0.9 * sim, "sim {sim} s, wall {wall} s");
    let count = s["latency"]["capture_to_command"]["count"]
        .as_u64()
        .unwrap();
    assert!(count > 100, "{count} end-to-end samples");
    // latency.csv: one row per frame behind a command, consistent with the histogram.
    let csv = run
        .file("latency.csv")
        .expect("latency.csv in a realtime run");
    let e2e_col = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == "capture_to_command_ms")
        .expect("capture_to_command_ms column");
    let e2e_ms: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(e2e_col).unwrap().parse().unwrap())
        .collect();
    assert_eq!(
        e2e_ms.len() as u64,
        count,
        "latency.csv rows vs histogram count"
    );
    let max_ms = e2e_ms.iter().cloned().fold(0.0, f64::max);
    let hist_max_ms = s["latency"]["capture_to_command"]["max_ms"]
        .as_f64()
        .unwrap();
    assert!(
        (max_ms - hist_max_ms).abs() <= 0.001 * hist_max_ms + 1e-3,
        "csv max {max_ms} ms, histogram max {hist_max_ms} ms"
    );
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn a_cpu_latency_limit_is_held_where_permitted_and_reported() {
    let sb = Sandbox::new();
    let run = sb.run(
        "cpu-poll",
        PAPER,
        &["--set", "supervisor.cpu_latency_limit_us=0"],
    );
    run.assert_exit(0);
    let s = run.summary();
    assert_converged(&s);
    // Writing /dev/cpu_dma_latency needs root: then the run holds the limit, else it warns.
    let permitted = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .is_ok();
    let report = run.file("report.md").unwrap();
    if permitted {
        assert_eq!(s["tuning"]["cpu_latency_limit_us"], 0, "{:#}", s["tuning"]);
        assert!(report.contains("| CPU latency limit | 0 µs |"), "{report}");
    } else {
        assert!(s["tuning"]["cpu_latency_limit_us"].is_null());
        let stderr = String::from_utf8_lossy(&run.output.stderr);
        assert!(stderr.contains("CPU latency limit not applied"), "{stderr}");
    }
    assert!(s["tuning"]["realtime_priority"].is_null());
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn counter_clockwise_scenario_converges() {
    let sb = Sandbox::new();
    let run = sb.run("ccw", "configs/ccw.toml", &[]);
    run.assert_exit(0);
    assert_converged(&run.summary());
    let t = run.trajectory();
    assert!(
        t.lines().skip(1).any(|l| l.contains(",counter-clockwise,")),
        "no counter-clockwise rows"
    );
}

#[test]
fn two_runs_in_parallel_do_not_interfere() {
    let sb = Sandbox::new();
    let ccw = ["--set", "scenario.seed=7"];
    let alone = sb.run("alone", "configs/ccw.toml", &ccw);
    alone.assert_exit(0);
    // The same run again, while the paper scenario runs next to it in the same IPC directory.
    let (paper, beside) = std::thread::scope(|s| {
        let p = s.spawn(|| sb.run("paper", PAPER, &[]));
        let c = s.spawn(|| sb.run("beside", "configs/ccw.toml", &ccw));
        (p.join().unwrap(), c.join().unwrap())
    });
    paper.assert_exit(0);
    beside.assert_exit(0);
    assert!(
        alone.trajectory() == beside.trajectory(),
        "a parallel run changed the trajectory"
    );
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn starts_outside_the_annulus_and_out_of_view_converge_through_the_processes() {
    let sb = Sandbox::new();
    for config in [
        "configs/outside-annulus.toml",
        "configs/landmark-out-of-view.toml",
    ] {
        let run = sb.run(config.trim_start_matches("configs/"), config, &[]);
        run.assert_exit(0);
        assert_eq!(
            run.summary()["converged"],
            true,
            "{config}: {:#}",
            run.summary()
        );
    }
    let out_of_view = sb.run("search", "configs/landmark-out-of-view.toml", &[]);
    assert!(
        out_of_view.mode_sequence().iter().any(|m| m == "search"),
        "{:?}",
        out_of_view.mode_sequence()
    );
}

#[test]
fn ideal_law_converges_through_the_processes() {
    let sb = Sandbox::new();
    let run = sb.run("ideal", PAPER, &["--set", "controller.law=\"ideal\""]);
    run.assert_exit(0);
    assert_converged(&run.summary());
    assert_eq!(run.summary()["law"], "ideal");
}
