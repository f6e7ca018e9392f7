//! `keepsight run --record FILE.mcap` and `keepsight replay` through real processes: the
//! file read back with the `mcap` crate's reader (channels, schemas, counts, log times, JSON
//! against its schema, events), a SIGKILLed supervisor's file, bad files given to replay,
//! a bit-exact replay and a replay with a changed gain.

use foxglove::Decode;
use keepsight_e2e::{SHORT_START, Sandbox};
use keepsight_mcap::{Channel, RecordingFile};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Output;

const PAPER: &str = "configs/paper.toml";

fn replay(sb: &Sandbox, file: &Path, out: &str, args: &[&str]) -> (Output, Option<Value>) {
    let dir = sb.out.path().join(out);
    let output = sb
        .keepsight()
        .arg("replay")
        .arg(file)
        .arg("--out")
        .arg(&dir)
        .args(args)
        .output()
        .unwrap();
    let json = std::fs::read_to_string(dir.join("replay.json"))
        .ok()
        .map(|t| serde_json::from_str(&t).unwrap());
    (output, json)
}

/// Checks `value` against a JSON Schema's `type`, `required` and `properties` (what the
/// recording's schemas use).
fn conforms(value: &Value, schema: &Value) -> Result<(), String> {
    let ty = schema["type"].as_str().unwrap_or("");
    let ok = match ty {
        "object" => value.is_object(),
        "array" => value.is_array(),
        "integer" => value.is_u64() || value.is_i64(),
        "number" => value.is_number(),
        "boolean" => value.is_boolean(),
        "string" => value.is_string(),
        _ => true,
    };
    if !ok {
        return Err(format!("{value} is not of type {ty}"));
    }
    if let Some(req) = schema["required"].as_array() {
        for r in req {
            let name = r.as_str().unwrap();
            if value.get(name).is_none() {
                return Err(format!("missing required `{name}`"));
            }
        }
    }
    if let (Some(props), Some(obj)) = (schema["properties"].as_object(), value.as_object()) {
        for (k, v) in obj {
            let sub = props
                .get(k)
                .ok_or_else(|| format!("`{k}` is not in the schema"))?;
            conforms(v, sub).map_err(|e| format!("{k}: {e}"))?;
        }
    }
    if let (Some(items), Some(arr)) = (schema.get("items"), value.as_array()) {
        for v in arr {
            conforms(v, items)?;
        }
    }
    Ok(())
}

struct ReadBack {
    channels: BTreeMap<String, keepsight_mcap::RecordedChannel>,
    counts: BTreeMap<String, u64>,
    events: Vec<String>,
}

/// Reads every message, checking per-channel log-time order and JSON validity.
fn read_back(file: &RecordingFile) -> Result<ReadBack, String> {
    let mut last: BTreeMap<String, u64> = BTreeMap::new();
    let mut counts = BTreeMap::new();
    let mut events = Vec::new();
    let mut problem = None;
    let channels = file
        .for_each_message(|c, m| {
            let t = last.entry(c.topic.clone()).or_insert(0);
            if m.log_time < *t && problem.is_none() {
                problem = Some(format!("{}: log time went back", c.topic));
            }
            *t = m.log_time;
            *counts.entry(c.topic.clone()).or_insert(0) += 1;
            if c.message_encoding == "json" {
                let schema: Value = serde_json::from_slice(&c.schema_data).unwrap();
                let v: Value = serde_json::from_slice(&m.data).unwrap();
                if let Err(e) = conforms(&v, &schema) {
                    problem.get_or_insert(format!("{}: {e}", c.topic));
                }
            }
            if c.topic == Channel::Events.topic() {
                events.push(
                    foxglove::messages::Log::decode(&m.data[..])
                        .unwrap()
                        .message,
                );
            }
        })
        .map_err(|e| e.to_string());
    if let Some(p) = problem {
        return Err(p);
    }
    let channels = channels?
        .into_iter()
        .map(|c| (c.topic.clone(), c))
        .collect();
    Ok(ReadBack {
        channels,
        counts,
        events,
    })
}

/// Replays `file` into `out` with `args` and checks that all `frames` came out bit-exact:
/// exit 0, no mismatch, every difference 0.
fn assert_bit_exact(sb: &Sandbox, file: &Path, out: &str, args: &[&str], frames: u64) {
    let (output, json) = replay(sb, file, out, args);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(0), "{out}: {stderr}");
    let j = json.unwrap();
    assert_eq!(j["frames"].as_u64(), Some(frames), "{out}: {j:#}");
    assert_eq!(j["pose_mismatches"], 0, "{out}: {j:#}");
    assert_eq!(j["command_mismatches"], 0, "{out}: {j:#}");
    assert_eq!(j["mode_sequence_equal"], true, "{out}: {j:#}");
    assert_eq!(j["bit_exact"], true, "{out}: {j:#}");
    for k in [
        "max_position_diff_m",
        "max_heading_diff_deg",
        "max_v_diff_mps",
        "max_omega_diff_radps",
    ] {
        assert_eq!(j[k], 0.0, "{out}: {k}: {j:#}");
    }
}

/// The frame numbers of the recorded frame headers, in file order.
fn frame_seqs(file: &RecordingFile) -> Vec<u64> {
    let mut seqs = Vec::new();
    file.for_each_message(|c, m| {
        if c.topic == "camera/frame" {
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            seqs.push(v["seq"].as_u64().unwrap());
        }
    })
    .unwrap();
    seqs
}

/// The paper config as is (the EKF on): every frame recorded, however loaded the machine
/// (the lockstep plant waits for the recorder), and a bit-exact replay.
#[test]
fn a_lockstep_recording_reads_back_and_replays_bit_exact() {
    let sb = Sandbox::new();
    let mcap = sb.out.path().join("paper.mcap");
    let run = sb.run("paper", PAPER, &["--record", mcap.to_str().unwrap()]);
    run.assert_exit(0);
    let summary = run.summary();
    let file = RecordingFile::open(&mcap).unwrap();
    assert!(file.is_complete());
    let rb = read_back(&file).unwrap();
    for (topic, schema, encoding) in [
        ("/camera/image", "foxglove.RawImage", "protobuf"),
        (
            "/camera/calibration",
            "foxglove.CameraCalibration",
            "protobuf",
        ),
        ("/robot/pose/estimated", "foxglove.PoseInFrame", "protobuf"),
        ("/tf", "foxglove.FrameTransforms", "protobuf"),
        ("/scene", "foxglove.SceneUpdate", "protobuf"),
        ("/events", "foxglove.Log", "protobuf"),
        ("vision/pose", "keepsight::PoseEstimate_v1", "json"),
        ("control/command", "keepsight::VelocityCommand_v1", "json"),
        ("plant/state", "keepsight::PlantState_v2", "json"),
        ("control/status", "keepsight::ControlStatus_v1", "json"),
    ] {
        let c = rb
            .channels
            .get(topic)
            .unwrap_or_else(|| panic!("no {topic}"));
        assert_eq!(
            (c.schema_name.as_str(), c.message_encoding.as_str()),
            (schema, encoding),
            "{topic}"
        );
    }
    // Every frame from the first to the last, each once.
    let seqs = frame_seqs(&file);
    let expected: Vec<u64> = (0..seqs.len() as u64).collect();
    assert!(seqs == expected, "frames missing or repeated: {seqs:?}");
    // One frame, one pose and one command per frame of the run; a state per frame.
    let frames = rb.counts["/camera/image"];
    assert_eq!(rb.counts["camera/frame"], frames);
    assert_eq!(rb.counts["vision/pose"], frames);
    assert!(rb.counts["control/command"] >= frames);
    assert!(
        frames as f64 >= summary["frames"].as_f64().unwrap(),
        "{frames} {summary}"
    );
    assert_eq!(rb.counts["/scene"], 1);
    // A decoded image is a whole frame of the configured size, and frames differ.
    let mut hashes = std::collections::BTreeSet::new();
    file.for_each_message(|c, m| {
        if c.topic == "/camera/image" && hashes.len() < 50 {
            let img = foxglove::messages::RawImage::decode(&m.data[..]).unwrap();
            assert_eq!(
                (img.width, img.height, img.encoding.as_str()),
                (640, 480, "mono8")
            );
            assert_eq!(img.data.len(), (img.step * img.height) as usize);
            hashes.insert(
                img.data
                    .iter()
                    .fold(0u64, |h, &b| h.wrapping_mul(31).wrapping_add(u64::from(b))),
            );
        }
    })
    .unwrap();
    assert!(hashes.len() > 40, "frames look alike: {}", hashes.len());
    let (meta, attachments) = file.metadata_and_attachments().unwrap();
    assert_eq!(
        meta["keepsight"]["run_id"],
        summary["run_id"].as_str().unwrap()
    );
    assert!(meta["keepsight.config"]["toml"].contains("[controller]"));
    assert_eq!(meta["keepsight.end"]["frames_dropped"], "0");
    assert_eq!(meta["keepsight.end"]["frames_missing"], "0");
    assert_eq!(attachments[0].name, "paper.toml");
    assert!(
        rb.events
            .iter()
            .any(|e| e.contains("stop_reason=goal-reached")),
        "{:?}",
        rb.events
    );

    // Recording does not change the lockstep run: the same trajectory without it.
    let plain = sb.run("plain", PAPER, &[]);
    plain.assert_exit(0);
    let trajectory = |r: &keepsight_e2e::RunResult| std::fs::read(r.dir.join("trajectory.csv"));
    assert!(
        trajectory(&run).unwrap() == trajectory(&plain).unwrap(),
        "trajectory.csv differs with --record"
    );

    // Unchanged code and config (the EKF on): bit-exact.
    assert_bit_exact(&sb, &mcap, "same", &[], frames);

    // The replay recorded: bit-exact as well, every frame in the new file, and replaying
    // that file is bit-exact too.
    let again = sb.out.path().join("replay.mcap");
    let record = ["--record", again.to_str().unwrap()];
    assert_bit_exact(&sb, &mcap, "recorded", &record, frames);
    let replayed = RecordingFile::open(&again).unwrap();
    assert!(replayed.is_complete());
    assert_eq!(frame_seqs(&replayed), seqs);
    let (meta, _) = replayed.metadata_and_attachments().unwrap();
    assert_eq!(meta["keepsight.end"]["frames_missing"], "0");
    assert_bit_exact(&sb, &again, "replay-of-replay", &[], frames);

    // A changed gain: differences, frame by frame.
    let (out, json) = replay(
        &sb,
        &mcap,
        "gain",
        &["--set", "controller.lambda_omega_per_s=1.5"],
    );
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j = json.unwrap();
    assert!(j["command_mismatches"].as_u64().unwrap() > 0, "{j:#}");
    assert!(j["max_omega_diff_radps"].as_f64().unwrap() > 0.0, "{j:#}");
    let report = std::fs::read_to_string(sb.out.path().join("gain/report.md")).unwrap();
    assert!(report.contains("First differing frames"), "{report}");

    // A cut-off copy and a file that is not MCAP: exit 2, naming the file and the problem.
    let bytes = std::fs::read(&mcap).unwrap();
    let cut = sb.out.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let (out, _) = replay(&sb, &cut, "cut", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("cut.mcap") && err.contains("truncated"),
        "{err}"
    );
    let junk = sb.out.path().join("junk.mcap");
    std::fs::write(&junk, b"definitely not a recording").unwrap();
    let (out, _) = replay(&sb, &junk, "junk", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("junk.mcap") && err.contains("not an MCAP file"),
        "{err}"
    );
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn a_fault_shows_the_restart_in_the_events_channel() {
    let sb = Sandbox::new();
    let mcap = sb.out.path().join("fault.mcap");
    let run = sb.run(
        "fault",
        PAPER,
        &[
            "--set",
            SHORT_START,
            "--fault",
            "controller@2",
            "--record",
            mcap.to_str().unwrap(),
        ],
    );
    run.assert_exit(0);
    let rb = read_back(&RecordingFile::open(&mcap).unwrap()).unwrap();
    let has = |needle: &str| rb.events.iter().filter(|e| e.contains(needle)).count();
    assert!(has("fault injected") >= 1, "{:?}", rb.events);
    assert!(
        has("exited while the run was going") >= 1,
        "{:?}",
        rb.events
    );
    assert!(
        rb.events
            .iter()
            .filter(|e| e.starts_with("started") && e.contains("controller"))
            .count()
            >= 2,
        "{:?}",
        rb.events
    );
    assert!(
        rb.counts.get("/log").copied().unwrap_or(0) > 0,
        "no service log records"
    );
}

/// Realtime: the recorder takes frames when a command comes, and on its tick when none does.
/// With the controller killed and restarted only after 500 ms (15 frames, more than the four
/// `camera/frame` holds per subscriber), every frame is still recorded, in order.
#[test]
fn a_realtime_recording_keeps_every_frame_while_the_controller_is_down() {
    let sb = Sandbox::new();
    let mcap = sb.out.path().join("rt-fault.mcap");
    let run = sb.run(
        "rt-fault",
        PAPER,
        &[
            "--set",
            SHORT_START,
            "--set",
            "scenario.timing=\"realtime\"",
            "--set",
            "supervisor.restart.controller.backoff_ms=500",
            "--fault",
            "controller@2",
            "--record",
            mcap.to_str().unwrap(),
        ],
    );
    run.assert_exit(0);
    let summary = run.summary();
    assert_eq!(summary["restarts"], 1, "{summary:#}");
    let file = RecordingFile::open(&mcap).unwrap();
    let seqs = frame_seqs(&file);
    let first_gap = seqs.iter().enumerate().find(|&(i, &seq)| seq != i as u64);
    assert_eq!(
        first_gap, None,
        "frames missing or out of order (index, seq)"
    );
    let captured = summary["frames_missed"]["captured"].as_u64().unwrap();
    assert!(
        seqs.len() as u64 + 2 >= captured,
        "{} frames recorded of {captured}",
        seqs.len()
    );
    let (meta, _) = file.metadata_and_attachments().unwrap();
    assert_eq!(meta["keepsight.end"]["frames_dropped"], "0");
    assert_eq!(meta["keepsight.end"]["frames_missing"], "0");
}

#[test]
fn a_sigkilled_supervisor_leaves_every_closed_chunk_readable() {
    let sb = Sandbox::new();
    let mcap = sb.out.path().join("killed.mcap");
    let mut child = sb
        .keepsight()
        .args(["run", PAPER, "--out"])
        .arg(sb.out.path().join("killed"))
        .args([
            "--set",
            "scenario.timing=\"realtime\"",
            "--set",
            "supervisor.progress=false",
        ])
        .arg("--record")
        .arg(&mcap)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(4));
    // SAFETY: kill of our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
    let _ = child.wait();
    let file = RecordingFile::open(&mcap).unwrap();
    assert!(!file.is_complete());
    let mut images = 0;
    let result = file.for_each_message(|c, _| images += u32::from(c.topic == "/camera/image"));
    // Chunks close at least every second: about 3 s of 30 fps frames are readable.
    assert!(images >= 30, "only {images} frames readable ({result:?})");
    let (out, _) = replay(&sb, &mcap, "replay", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("killed.mcap") && err.contains("truncated"),
        "{err}"
    );
    // The killed run's services follow their supervisor; its shared memory stays until the
    // next run of this user removes it.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
    let run_ids: Vec<String> = std::fs::read_dir(sb.ipc.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    while run_ids
        .iter()
        .any(|id| !keepsight_e2e::processes_mentioning(id).is_empty())
        && std::time::Instant::now() < deadline
    {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    sb.run("next", PAPER, &["--set", SHORT_START])
        .assert_exit(0);
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn a_ground_truth_run_is_recorded_and_replay_says_why_it_cannot_rerun_it() {
    let sb = Sandbox::new();
    let mcap = sb.out.path().join("truth.mcap");
    let run = sb.run(
        "truth",
        "configs/ideal-ground-truth.toml",
        &["--set", SHORT_START, "--record", mcap.to_str().unwrap()],
    );
    run.assert_exit(0);
    let file = RecordingFile::open(&mcap).unwrap();
    assert!(file.is_complete());
    let rb = read_back(&file).unwrap();
    let seqs = frame_seqs(&file);
    assert!(!seqs.is_empty());
    assert!(
        seqs == (0..seqs.len() as u64).collect::<Vec<_>>(),
        "{seqs:?}"
    );
    assert_eq!(rb.counts["vision/pose"], rb.counts["/camera/image"]);
    assert!(rb.counts["control/command"] >= rb.counts["vision/pose"]);
    let (out, _) = replay(&sb, &mcap, "replay", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("truth.mcap") && err.contains("ground-truth"),
        "{err}"
    );
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}
