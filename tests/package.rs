//! `scripts/package` end to end (root only: it installs into the system): the .deb is built,
//! holds exactly the expected files, installs (`dpkg -i`), `keepsight run
//! /etc/keepsight/paper.toml` converges with the installed binaries (finding their siblings
//! in /usr/bin), and `dpkg -r` removes every file it installed (`dpkg -P` the configs too).
//! Skipped with the reason when not root or when dpkg is missing.

use keepsight_e2e::workspace;
use std::path::Path;
use std::process::Command;

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

const BINARIES: [&str; 13] = [
    "keepsight",
    "keepsight-media",
    "keepsight-bench",
    "keepsight-bench-peer",
    "keepsight-camera",
    "keepsight-camera-video",
    "keepsight-controller",
    "keepsight-ipc-probe",
    "keepsight-link",
    "keepsight-motor-driver",
    "keepsight-motor-emulator",
    "keepsight-plant-sim",
    "keepsight-pose-estimator",
];

#[test]
fn package_builds_installs_runs_and_removes() {
    // SAFETY: no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: installing a package needs root");
        return;
    }
    if Command::new("dpkg").arg("--version").output().is_err() {
        eprintln!("skipped: dpkg is not installed (not a Debian system)");
        return;
    }
    if Path::new("/usr/bin/keepsight").exists() {
        eprintln!(
            "skipped: /usr/bin/keepsight exists; remove the installed keepsight package first"
        );
        return;
    }
    // The binaries the test support built are current; package them.
    keepsight_e2e::bin_dir();
    let ws = workspace();
    let out = run(Command::new(ws.join("scripts/package"))
        .current_dir(&ws)
        .env("KEEPSIGHT_SKIP_BUILD", "1"));
    let deb_line = out
        .lines()
        .find(|l| l.starts_with("package: target/debian/"))
        .expect(&out);
    let deb = ws.join(deb_line.trim_start_matches("package: "));
    assert!(deb.is_file(), "{out}");
    if out.contains("lintian") {
        assert!(out.contains("lintian: no errors"), "{out}");
    }
    let name = deb.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        name.starts_with("keepsight_0.") && name.ends_with(".deb"),
        "{name}"
    );

    let listing = run(Command::new("dpkg-deb").arg("--contents").arg(&deb));
    let files: Vec<&str> = listing
        .lines()
        .filter(|l| !l.starts_with('d'))
        .filter_map(|l| l.split_whitespace().nth(5))
        .collect();
    for b in BINARIES {
        assert!(
            files.contains(&format!("./usr/bin/{b}").as_str()),
            "{b}: {files:?}"
        );
    }
    for f in [
        "./etc/keepsight/paper.toml",
        "./etc/keepsight/real-robot.toml",
        "./etc/keepsight/hil-roboclaw.toml",
        "./etc/keepsight/hil-arduino.toml",
        "./lib/systemd/system/keepsight.service",
        "./usr/share/doc/keepsight/deploy.md",
        "./usr/share/doc/keepsight/copyright",
    ] {
        assert!(files.contains(&f), "{f}: {files:?}");
    }
    assert!(
        files
            .iter()
            .all(|f| ["./usr/", "./etc/keepsight/", "./lib/systemd/"]
                .iter()
                .any(|p| f.starts_with(p))),
        "{files:?}"
    );
    let conffiles = run(Command::new("dpkg-deb")
        .arg("--info")
        .arg(&deb)
        .arg("conffiles"));
    assert!(
        conffiles.lines().all(|l| l.starts_with("/etc/keepsight/")),
        "{conffiles}"
    );
    assert_eq!(
        conffiles.lines().count(),
        files.iter().filter(|f| f.starts_with("./etc/")).count()
    );

    run(Command::new("dpkg").arg("-i").arg(&deb));
    let result = std::panic::catch_unwind(|| {
        assert!(
            run(Command::new("getent").args(["passwd", "keepsight"])).starts_with("keepsight:")
        );
        let groups = run(Command::new("id").args(["-nG", "keepsight"]));
        assert!(
            groups.contains("video") && groups.contains("dialout"),
            "{groups}"
        );
        let dir = tempfile::tempdir().unwrap();
        let x = dir.path().join("x");
        let ipc = tempfile::tempdir().unwrap();
        let out = Command::new("/usr/bin/keepsight")
            .args(["run", "/etc/keepsight/paper.toml", "--out"])
            .arg(&x)
            .args(["--set", "supervisor.progress=false"])
            .current_dir("/")
            .env("KEEPSIGHT_IPC_DIR", ipc.path())
            .env("PATH", "/usr/bin:/bin")
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(x.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["converged"], true);
        let doctor = Command::new("/usr/bin/keepsight")
            .args(["doctor", "/etc/keepsight/real-robot.toml", "--json"])
            .output()
            .unwrap();
        assert!(String::from_utf8_lossy(&doctor.stdout).contains("\"checks\""));
    });
    run(Command::new("dpkg").args(["-r", "keepsight"]));
    for b in BINARIES {
        assert!(
            !Path::new("/usr/bin").join(b).exists(),
            "{b} left after dpkg -r"
        );
    }
    assert!(!Path::new("/lib/systemd/system/keepsight.service").exists());
    assert!(!Path::new("/usr/share/doc/keepsight").exists());
    // dpkg -r keeps conffiles by design; purge removes them and the service's user.
    run(Command::new("dpkg").args(["-P", "keepsight"]));
    assert!(
        !Path::new("/etc/keepsight").exists(),
        "configs left after dpkg -P"
    );
    assert!(
        Command::new("getent")
            .args(["passwd", "keepsight"])
            .output()
            .unwrap()
            .stdout
            .is_empty()
    );
    if let Err(e) = result {
        std::panic::resume_unwind(e);
    }
}
