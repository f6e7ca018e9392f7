//! Output files on full and read-only disks and in a reused `--out`: no partial file under a
//! final name, stderr names the file that could not be written, exit 1, `summary.json` kept;
//! a reused run directory holds nothing of the earlier run; `record` leaves no file behind;
//! a full disk under `run --record` ends the recording, not the run (lockstep and realtime),
//! and the partial MCAP file reads with Foxglove's Python `mcap` package.
//!
//! The full and read-only file systems are small tmpfs mounts made by the test, so those tests
//! need root; without it they print why they are skipped.

use keepsight_e2e::{Sandbox, processes_mentioning};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const PAPER: &str = "configs/paper.toml";

/// A tmpfs mounted for one test, unmounted when dropped.
struct Tmpfs {
    dir: PathBuf,
}

impl Tmpfs {
    /// Mounts a tmpfs of `size` with extra `options` (e.g. `ro`) at `dir`; `None` (with the
    /// reason printed) when not root or mounting is not permitted.
    fn mount(dir: &Path, size: &str, options: &str) -> Option<Self> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            eprintln!("skipped: mounting a tmpfs needs root");
            return None;
        }
        std::fs::create_dir_all(dir).unwrap();
        let opts = format!("size={size}{options}");
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &opts, "tmpfs"])
            .arg(dir)
            .output()
            .unwrap();
        if !out.status.success() {
            eprintln!(
                "skipped: cannot mount a tmpfs: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            return None;
        }
        Some(Tmpfs {
            dir: dir.to_owned(),
        })
    }

    /// Remounts it read-only.
    fn remount_read_only(&self) {
        let st = Command::new("mount")
            .args(["-o", "remount,ro"])
            .arg(&self.dir)
            .status()
            .unwrap();
        assert!(st.success());
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.dir).status();
    }
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn run_into(sb: &Sandbox, out: &Path, rust_log: &str, args: &[&str]) -> Output {
    sb.keepsight()
        .env("RUST_LOG", rust_log)
        .args(["run", PAPER, "--out"])
        .arg(out)
        .args(["--set", "supervisor.progress=false"])
        .args(args)
        .output()
        .unwrap()
}

/// Every file under `dir` (recursively).
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut all = Vec::new();
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.path().is_dir() {
                all.extend(files(&e.path()));
            } else {
                all.push(e.path());
            }
        }
    }
    all
}

fn no_processes_or_shm_left(sb: &Sandbox) {
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
    let ipc = sb.ipc.path().display().to_string();
    assert!(processes_mentioning(&ipc).is_empty());
}

#[test]
fn full_disk_keeps_the_summary_names_the_file_and_leaves_no_partial_file() {
    let sb = Sandbox::new();
    // 200 KiB: summary.json and the figures fit, the 1 168-row trajectory.csv does not.
    let Some(fs) = Tmpfs::mount(&sb.out.path().join("full"), "200k", "") else {
        return;
    };
    let out = fs.dir.join("run");
    let o = run_into(&sb, &out, "warn", &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    assert!(
        err.contains(&format!(
            "{}: cannot write",
            out.join("trajectory.csv").display()
        )) && err.contains("No space left on device"),
        "stderr: {err}"
    );
    // The verdict survived: summary.json was written first, completely.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["converged"], true, "{summary:#}");
    // A file under its final name is complete; the one that failed is absent, not truncated.
    assert!(!out.join("trajectory.csv").exists());
    for f in files(&out) {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            !name.contains("keepsight-tmp"),
            "temporary file left: {f:?}"
        );
        let text = std::fs::read_to_string(&f).unwrap();
        if name.ends_with(".svg") {
            assert!(text.trim_end().ends_with("</svg>"), "{name} is cut short");
        }
        if name == "report.md" {
            assert!(text.contains("## CPU use"), "report.md is cut short");
        }
    }
    no_processes_or_shm_left(&sb);
}

#[test]
fn a_read_only_out_gives_a_clear_error_and_starts_nothing() {
    let sb = Sandbox::new();
    let Some(fs) = Tmpfs::mount(&sb.out.path().join("ro"), "1m", ",ro") else {
        return;
    };
    let out = fs.dir.join("run");
    let o = run_into(&sb, &out, "warn", &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    assert!(
        err.contains(&out.display().to_string()) && err.contains("Read-only file system"),
        "stderr: {err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    no_processes_or_shm_left(&sb);
}

#[test]
fn a_reused_out_that_became_read_only_fails_before_the_run_naming_the_file() {
    let sb = Sandbox::new();
    let Some(fs) = Tmpfs::mount(&sb.out.path().join("rw"), "2m", "") else {
        return;
    };
    let out = fs.dir.join("run");
    run_into(&sb, &out, "warn", &[]);
    assert!(out.join("summary.json").is_file());
    fs.remount_read_only();
    let o = run_into(&sb, &out, "warn", &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    assert!(
        err.contains(&out.display().to_string()) && err.contains("Read-only file system"),
        "stderr: {err}"
    );
    no_processes_or_shm_left(&sb);
}

#[test]
fn a_reused_out_holds_nothing_of_the_earlier_run() {
    let sb = Sandbox::new();
    let out = sb.out.path().join("reused");
    // A short realtime run writes latency.csv; the lockstep run after it does not.
    let first = run_into(
        &sb,
        &out,
        "info",
        &[
            "--set",
            "scenario.timing=\"realtime\"",
            "--set",
            "scenario.time_limit_s=1.0",
        ],
    );
    assert!(out.join("latency.csv").is_file(), "{}", stderr(&first));
    let first_id = serde_json::from_str::<serde_json::Value>(
        &std::fs::read_to_string(out.join("summary.json")).unwrap(),
    )
    .unwrap()["run_id"]
        .as_str()
        .unwrap()
        .to_owned();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let second = run_into(&sb, &out, "info", &[]);
    assert_eq!(second.status.code(), Some(0), "{}", stderr(&second));
    assert!(
        !out.join("latency.csv").exists(),
        "latency.csv of the earlier run is still there"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let second_id = summary["run_id"].as_str().unwrap();
    assert_ne!(first_id, second_id);
    for log in ["camera", "pose-estimator", "controller", "plant"] {
        let text = std::fs::read_to_string(out.join(format!("logs/{log}.log"))).unwrap();
        assert!(text.contains(second_id), "{log}.log: {text}");
        assert!(
            !text.contains(&first_id),
            "{log}.log still holds the earlier run: {text}"
        );
    }
    // What keepsight did not write is left alone.
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    no_processes_or_shm_left(&sb);
}

#[test]
fn a_foreign_non_empty_out_is_refused_and_left_untouched() {
    let sb = Sandbox::new();
    let out = sb.out.path().join("mine");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("summary.json"), "my own file").unwrap();
    let o = run_into(&sb, &out, "warn", &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(
        err.contains(&out.display().to_string()) && err.contains("not empty"),
        "stderr: {err}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).unwrap(),
        "my own file"
    );
    assert_eq!(files(&out).len(), 1, "{:?}", files(&out));
    no_processes_or_shm_left(&sb);
}

#[test]
fn record_to_a_full_or_read_only_disk_names_the_file_and_leaves_nothing() {
    let sb = Sandbox::new();
    let Some(full) = Tmpfs::mount(&sb.out.path().join("full"), "200k", "") else {
        return;
    };
    let Some(ro) = Tmpfs::mount(&sb.out.path().join("ro"), "200k", ",ro") else {
        return;
    };
    for (dir, why) in [
        (&full.dir, "No space left on device"),
        (&ro.dir, "Read-only file system"),
    ] {
        for name in ["rec.mkv", "frames/img_%05d.png"] {
            let path = dir.join(name);
            let o = sb
                .keepsight()
                .args(["record", PAPER, "--out"])
                .arg(&path)
                .output()
                .unwrap();
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{name}: stderr: {err}");
            assert!(
                err.contains(&path.display().to_string()) && err.contains(why),
                "{name}: stderr: {err}"
            );
            let left: Vec<_> = std::fs::read_dir(dir).unwrap().flatten().collect();
            assert!(left.is_empty(), "{name}: left behind: {left:?}");
        }
    }
}

#[test]
fn record_to_a_bad_path_is_bad_input() {
    let sb = Sandbox::new();
    let o = sb
        .keepsight()
        .args(["record", PAPER, "--out"])
        .arg(sb.out.path().join("rec.txt"))
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains("rec.txt") && err.contains(".mkv"), "{err}");
    assert!(files(sb.out.path()).is_empty());
}

/// What the `mcap` package (Foxglove's Python reader, tests/python/read_partial_mcap.py)
/// reads in `file`; panics with the reader's error when it cannot read the file to its end.
fn read_with_python_mcap(file: &Path) -> serde_json::Value {
    let script = keepsight_e2e::workspace().join("tests/python/read_partial_mcap.py");
    let o = Command::new(keepsight_test_support::python())
        .arg(script)
        .arg(file)
        .output()
        .unwrap();
    assert!(o.status.success(), "python mcap: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// `--record` onto a 4 MiB tmpfs (the paper run records about 87 MB): the disk fills a
/// second or two into the run. The run still reaches its own verdict (the lockstep plant
/// stops waiting for the recorder), summary.json and the one-line summary name the
/// recording's end, exit 1 (an output not written whole), and the partial file reads with
/// the `mcap` package to its last complete chunk.
fn a_full_disk_under_record_ends_the_recording_not_the_run(name: &str, extra: &[&str]) {
    let sb = Sandbox::new();
    let Some(fs) = Tmpfs::mount(&sb.out.path().join("full"), "4m", "") else {
        return;
    };
    let rec = fs.dir.join("run.mcap");
    let out = sb.out.path().join(name);
    let mut args = vec!["--record", rec.to_str().unwrap()];
    args.extend_from_slice(extra);
    let started = std::time::Instant::now();
    let o = run_into(&sb, &out, "warn", &args);
    let wall = started.elapsed();
    let (err, line) = (stderr(&o), String::from_utf8_lossy(&o.stdout).into_owned());
    assert_eq!(o.status.code(), Some(1), "stdout: {line}\nstderr: {err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // The robot's own verdict: the loop never waited for the dead recorder.
    assert_eq!(s["stop_reason"], "goal-reached", "{s:#}\n{err}");
    assert_eq!(s["verdict"], "converged", "{s:#}");
    let r = &s["recording"];
    eprintln!(
        "{name}: {wall:?} wall, {} s scenario time; recording {r:#}",
        s["sim_time_s"]
    );
    assert_eq!(r["end_reason"], "write-error", "{r:#}");
    assert_eq!(r["complete"], false, "{r:#}");
    let why = r["error"].as_str().unwrap();
    assert!(
        why.contains(&rec.display().to_string()) && why.contains("No space left on device"),
        "{r:#}"
    );
    assert!(
        line.contains("recording ended early (write-error)") && line.contains(why),
        "{line}"
    );
    assert!(err.contains(why), "stderr: {err}");
    // Cut after the last complete chunk and closed (data end, footer, magic: 50 bytes).
    let kept = r["kept_bytes"].as_u64().unwrap();
    assert!(kept > 0, "{r:#}");
    assert_eq!(std::fs::metadata(&rec).unwrap().len(), kept + 50);
    let read = read_with_python_mcap(&rec);
    eprintln!("{name}: python mcap reads {read}");
    assert!(
        read["counts"]["/camera/image"].as_u64().unwrap() > 0,
        "{read}"
    );
    assert!(
        read["counts"]["plant/state"].as_u64().unwrap() > 0,
        "{read}"
    );
    assert_eq!(read["seeking_messages"], read["messages"], "{read}");
    assert_eq!(read["has_summary"], false, "{read}");
    // Fewer messages than were handed to the writer: the file ends where the disk did.
    assert!(read["messages"].as_u64().unwrap() < r["messages"].as_u64().unwrap());
    no_processes_or_shm_left(&sb);
}

#[test]
fn a_full_disk_under_record_in_lockstep_ends_the_recording_and_the_run_goes_on() {
    a_full_disk_under_record_ends_the_recording_not_the_run("lockstep", &[]);
}

#[test]
fn a_full_disk_under_record_in_realtime_ends_the_recording_and_the_run_goes_on() {
    a_full_disk_under_record_ends_the_recording_not_the_run(
        "realtime",
        &[
            "--set",
            keepsight_e2e::SHORT_START,
            "--set",
            "scenario.timing=\"realtime\"",
        ],
    );
}
