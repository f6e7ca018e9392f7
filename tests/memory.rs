//! Resident memory per process: every process of a run (the supervisor and the four
//! services) stays within 30 MiB besides shared memory (`RssAnon + RssFile`, as
//! `summary.json`'s `memory` reports it), in a lockstep and in a short realtime run.

use keepsight_e2e::Sandbox;

const PAPER: &str = "configs/paper.toml";
/// The bound per process, MiB.
const MAX_RSS_MB: f64 = 30.0;
const PROCESSES: [&str; 5] = [
    "supervisor",
    "controller",
    "pose-estimator",
    "camera",
    "plant",
];

fn assert_within_bound(summary: &serde_json::Value) {
    let memory = summary["memory"]
        .as_object()
        .unwrap_or_else(|| panic!("no memory section: {summary}"));
    for name in PROCESSES {
        let m = &memory
            .get(name)
            .unwrap_or_else(|| panic!("{name} missing from {memory:?}"));
        let (rss, max) = (
            m["rss_mb"].as_f64().unwrap(),
            m["rss_max_mb"].as_f64().unwrap(),
        );
        assert!(m["samples"].as_u64().unwrap() >= 1, "{name}: {m}");
        assert!(rss > 1.0 && rss <= max, "{name}: {m}");
        assert!(
            max <= MAX_RSS_MB,
            "{name} took {max:.1} MiB besides shared memory: {m}"
        );
        // The kernel's peak counts shared memory too, so it is never below the private part.
        assert!(m["vm_hwm_mb"].as_f64().unwrap() + 0.5 >= rss, "{name}: {m}");
    }
}

#[test]
fn every_process_of_a_lockstep_run_stays_within_30_mib() {
    let sb = Sandbox::new();
    let run = sb.run("lockstep", PAPER, &[]);
    run.assert_exit(0);
    assert_within_bound(&run.summary());
}

#[test]
fn every_process_of_a_realtime_run_stays_within_30_mib() {
    let sb = Sandbox::new();
    let run = sb.run(
        "realtime",
        PAPER,
        &[
            "--set",
            "scenario.timing=\"realtime\"",
            "--set",
            "scenario.time_limit_s=2.0",
        ],
    );
    run.assert_exit(1);
    assert_within_bound(&run.summary());
}
