//! `keepsight bench --quick`: every output is written, complete and valid. Checks the
//! structure only, never a speed (targets are reported by the bench, not asserted here).

use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

const PAYLOAD_BYTES: [u64; 5] = [64, 4096, 307_200, 921_600, 2_764_800];
const HOPS: [&str; 6] = [
    "capture_to_pose",
    "capture_to_frame_published",
    "frame_published_to_pose",
    "pose_to_command",
    "capture_to_command",
    "command_to_applied",
];
const COMPUTE_OPS: [&str; 8] = [
    "render_frame",
    "detect_and_pose",
    "detect_and_pose_after_idle",
    "detect_and_pose_full_search",
    "controller_step",
    "plant_step",
    "clock_read",
    "opencv-baseline",
];

/// The `keepsight` binary (the user's command is `keepsight bench`, which executes
/// `keepsight-bench` beside it), after checking that both are built.
fn keepsight_binary() -> PathBuf {
    keepsight_test_support::binary("keepsight-bench");
    keepsight_test_support::binary("keepsight")
}

fn measurement<'a>(by_id: &'a [Value], id: &str) -> &'a Value {
    by_id
        .iter()
        .find(|m| m["id"] == id)
        .unwrap_or_else(|| panic!("bench.json has no measurement {id}"))
}

fn assert_distribution(m: &Value, unit: &str) {
    assert_eq!(m["kind"], "distribution", "{m}");
    assert_eq!(m["unit"], unit, "{m}");
    let s = &m["stats"];
    let num = |k: &str| {
        s[k].as_f64()
            .unwrap_or_else(|| panic!("{}: stats.{k} missing: {m}", m["id"]))
    };
    assert!(s["count"].as_u64().unwrap() > 0, "{m}");
    let (p50, p99, p999, max) = (num("p50"), num("p99"), num("p99_9"), num("max"));
    assert!(
        p50 >= 0.0 && p50 <= p99 && p99 <= p999 && p999 <= max,
        "{m}"
    );
}

fn assert_scalar(m: &Value, unit: &str) {
    assert_eq!(m["kind"], "scalar", "{m}");
    assert_eq!(m["unit"], unit, "{m}");
    let v = m["value"].as_f64().expect("scalar value");
    assert!(v.is_finite() && v >= 0.0, "{m}");
}

#[test]
fn quick_bench_writes_complete_valid_outputs() {
    let keepsight = keepsight_binary();
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("bench");
    let run = Command::new(&keepsight)
        .args(["bench", "--quick", "--out"])
        .arg(&dir)
        .output()
        .expect("keepsight runs");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "bench failed: {stderr}");

    let text = std::fs::read_to_string(dir.join("bench.json")).expect("bench.json written");
    let b: Value = serde_json::from_str(&text).expect("bench.json parses");
    // The CPU latency limit needs root: with it the `event` cases and the cpu-poll pipeline
    // run, without it a warning says why not.
    let cpu_poll = b["cpu_latency"]["limit_us"] == 0;
    let warnings = b["warnings"].as_array().unwrap();
    assert!(
        cpu_poll
            || warnings
                .iter()
                .any(|w| w.as_str().unwrap().contains("CPU latency limit"))
    );
    let wakes: &[&str] = if cpu_poll {
        &["event", "busy", "event-cpu-sleep"]
    } else {
        &["busy", "event-cpu-sleep"]
    };
    let cases = 10 * wakes.len();
    assert!(
        stderr.contains(&format!("transport [{cases}/{cases}]")),
        "progress shown: {stderr}"
    );
    assert_eq!(b["schema"], "keepsight-bench/1");
    assert_eq!(b["quick"], true);
    let machine = &b["machine"];
    assert!(!machine["cpu_model"].as_str().unwrap().is_empty());
    assert!(machine["kernel"].as_str().unwrap().starts_with("Linux"));
    assert!(machine["logical_cpus"].as_u64().unwrap() >= 1);
    assert!(machine["memory_bytes"].as_u64().unwrap() > 0);
    let load = b["load"].as_array().unwrap();
    let parts: Vec<&str> = load.iter().map(|l| l["part"].as_str().unwrap()).collect();
    assert_eq!(parts, ["transport", "pipeline", "compute"]);
    assert!(load.iter().all(|l| l["busy_cpus"].as_f64().is_some()));
    assert!(b["pinning"]["publisher_pinned"].is_boolean());

    let ms = b["measurements"].as_array().unwrap();
    let mut ids: Vec<&str> = ms.iter().map(|m| m["id"].as_str().unwrap()).collect();
    ids.sort_unstable();
    let n = ids.len();
    ids.dedup();
    assert_eq!(ids.len(), n, "measurement ids are unique");
    for m in ms {
        for key in ["id", "part", "kind", "unit", "description", "params"] {
            assert!(!m[key].is_null(), "{key} missing in {m}");
        }
    }
    for bytes in PAYLOAD_BYTES {
        for transport in ["zero-copy", "socket"] {
            for &wake in wakes {
                let prefix = format!("transport/{transport}/{wake}/{bytes}");
                let lat = measurement(ms, &format!("{prefix}/latency"));
                assert_distribution(lat, "ns");
                assert_eq!(lat["params"]["payload_bytes"], bytes);
                assert_scalar(measurement(ms, &format!("{prefix}/rate")), "messages/s");
            }
        }
    }
    // The SCHED_FIFO run exists where the priority may be set, else a warning says why not.
    let rt = ms
        .iter()
        .any(|m| m["id"] == "pipeline/30fps-rt/capture_to_command");
    assert!(
        rt || warnings
            .iter()
            .any(|w| w.as_str().unwrap().contains("SCHED_FIFO"))
    );
    // 30fps-record: the 30fps run recorded, with the ratio of their p99.
    let mut variants = vec!["30fps", "30fps-record", "120fps"];
    let r = measurement(ms, "pipeline/30fps-record/capture_to_command_p99_ratio");
    assert_scalar(r, "ratio");
    assert!(r["value"].as_f64().unwrap() > 0.0, "{r}");
    if cpu_poll {
        variants.push("30fps-cpu-poll");
    }
    if rt {
        variants.push("30fps-rt");
    }
    // 30fps-loaded: two CPU hogs; default scheduling, and SCHED_FIFO + cpu_affinity +
    // lock_memory where SCHED_FIFO is permitted, with the ratio of their p99.
    variants.push("30fps-loaded");
    if rt {
        variants.push("30fps-loaded-rt");
        let r = measurement(ms, "pipeline/30fps-loaded/capture_to_command_p99_ratio");
        assert_scalar(r, "ratio");
        assert!(r["value"].as_f64().unwrap() > 0.0, "{r}");
    }
    for fps in variants {
        for hop in HOPS {
            assert_distribution(measurement(ms, &format!("pipeline/{fps}/{hop}")), "ns");
        }
        for counter in [
            "frames_captured",
            "frames_without_pose",
            "frames_without_command",
        ] {
            assert_scalar(
                measurement(ms, &format!("pipeline/{fps}/{counter}")),
                "frames",
            );
        }
        assert_scalar(
            measurement(ms, &format!("pipeline/{fps}/achieved_fps")),
            "frames/s",
        );
        let captured = measurement(ms, &format!("pipeline/{fps}/frames_captured"));
        assert!(captured["value"].as_f64().unwrap() > 0.0);
    }
    for op in COMPUTE_OPS {
        assert_distribution(measurement(ms, &format!("compute/{op}")), "ns");
    }
    // Both pipelines' accuracy on the same frames.
    for op in ["detect_and_pose", "opencv-baseline"] {
        for (name, unit) in [
            ("valid_poses", "frames"),
            ("position_error_median_mm", "mm"),
            ("position_error_p95_mm", "mm"),
            ("heading_error_median_deg", "deg"),
        ] {
            let m = measurement(ms, &format!("compute/{op}/{name}"));
            assert_eq!(m["unit"], unit, "{m}");
            assert!(m["value"].as_f64().is_some_and(|v| v >= 0.0), "{m}");
        }
    }
    let targets = b["targets"].as_array().unwrap();
    // Per wake-up mode: flat in size, and the speedup at 900 KB and 2.7 MB; then end to end
    // per 30 fps pipeline run, and the recording overhead; the compute part's three against
    // opencv-baseline and five per-operation times.
    let pipeline_targets = 2 + usize::from(cpu_poll) + usize::from(rt);
    assert_eq!(targets.len(), 3 * wakes.len() + pipeline_targets + 3 + 5);
    for t in targets {
        assert!(t["measured"].as_f64().is_some(), "target measured: {t}");
        assert!(t["met"].is_boolean(), "{t}");
    }
    let comparisons = b["comparisons"].as_array().unwrap();
    assert!(!comparisons.is_empty());
    assert!(comparisons.iter().all(|c| c["ratio"].as_f64().is_some()));

    let md = std::fs::read_to_string(dir.join("BENCH.md")).expect("BENCH.md written");
    assert!(
        md.contains(&format!("keepsight bench --quick --out {}", dir.display())),
        "BENCH.md records the user's command:\n{md}"
    );
    for heading in [
        "## Machine",
        "## Transport",
        "### Busy polling",
        "### Event wake-up with idle CPUs allowed to sleep",
        "## Pipeline",
        "## Compute",
        "## Targets",
        "Accuracy on the same frames",
        "| opencv-baseline |",
        "iceoryx2",
    ] {
        assert!(md.contains(heading), "BENCH.md lacks {heading}");
    }
    assert!(
        !md.contains("| – | – | – |"),
        "BENCH.md has empty table rows:\n{md}"
    );

    let svg = std::fs::read_to_string(dir.join("latency.svg")).expect("latency.svg written");
    assert!(svg.trim_start().starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    for label in [
        "zero-copy p50",
        "socket p99",
        "busy polling",
        "idle CPUs may sleep",
    ] {
        assert!(svg.contains(label), "latency.svg lacks {label}");
    }
    assert!(
        svg.matches("<polyline").count() >= 4 * wakes.len(),
        "a line per series"
    );
}

/// `keepsight bench` passes its arguments on to `keepsight-bench`: help lists the bench's
/// flags under the user's command, bad input exits 2 with one line naming the flag.
#[test]
fn keepsight_bench_runs_the_bench_binary_with_its_arguments() {
    let keepsight = keepsight_binary();
    let help = Command::new(&keepsight)
        .args(["bench", "--help"])
        .output()
        .expect("keepsight runs");
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(help.status.success(), "{help:?}");
    for flag in ["--out", "--quick", "--config", "--wait-quiet"] {
        assert!(text.contains(flag), "help lacks {flag}: {text}");
    }
    assert!(text.contains("Usage: keepsight bench [OPTIONS]"), "{text}");
    assert!(
        !text.contains("--version"),
        "the same flags as before: {text}"
    );

    let file = tempfile::NamedTempFile::new().unwrap();
    let bad = Command::new(&keepsight)
        .args(["bench", "--quick", "--out"])
        .arg(file.path())
        .output()
        .expect("keepsight runs");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("--out: ") && err.contains("is a file"),
        "{err}"
    );
}
