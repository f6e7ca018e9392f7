//! `scripts/package` and the systemd unit.
//!
//! - The unit's sandbox: `systemd-analyze security` (systemd's own scoring) rates
//!   deploy/keepsight.service 3.0 or better.
//! - End to end (root only: it installs into the system): the two .debs are built; the robot's
//!   holds what runs a robot and no test tool, keepsight-tools the rest; the robot's installs
//!   (`dpkg -i`); `keepsight run /etc/keepsight/paper.toml` converges with the installed
//!   binaries (finding their siblings in /usr/bin); booted in a container with systemd as
//!   init, the installed unit runs the scenario to convergence inside its whole sandbox (a
//!   system call its filter does not allow kills the service), writes a run directory other
//!   users cannot read, and its link and live server work over the network; the tools install
//!   on top; `dpkg -r` removes every file each installed (`dpkg -P` the configs too).
//!   Skipped with the reason when not root or when dpkg is missing.

#[path = "package/nspawn.rs"]
mod nspawn;

use keepsight_e2e::workspace;
use std::os::unix::fs::MetadataExt;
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

/// What runs a robot: the keepsight package's /usr/bin, exactly.
const ROBOT_BINARIES: [&str; 9] = [
    "keepsight",
    "keepsight-media",
    "keepsight-camera",
    "keepsight-camera-video",
    "keepsight-controller",
    "keepsight-link",
    "keepsight-motor-driver",
    "keepsight-plant-sim",
    "keepsight-pose-estimator",
];

/// Test and bench tools: keepsight-tools' /usr/bin, exactly.
const TOOLS_BINARIES: [&str; 4] = [
    "keepsight-bench",
    "keepsight-bench-peer",
    "keepsight-ipc-probe",
    "keepsight-motor-emulator",
];

/// The highest `systemd-analyze security` exposure the unit may have.
const MAX_EXPOSURE: f64 = 3.0;

/// The overall exposure from `systemd-analyze security` output
/// ("→ Overall exposure level for keepsight.service: 1.5 OK 🙂").
fn overall_exposure(report: &str) -> Option<f64> {
    let line = report
        .lines()
        .find(|l| l.contains("Overall exposure level for keepsight.service:"))?;
    line.rsplit(':')
        .next()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

#[test]
fn systemd_analyze_security_rates_the_unit_3_or_better() {
    let probe = Command::new("systemd-analyze").arg("--version").output();
    if !probe.is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: systemd-analyze is not installed (scripts/setup installs systemd)");
        return;
    }
    let unit = workspace().join("deploy/keepsight.service");
    let out = Command::new("systemd-analyze")
        .args(["security", "--offline=true", "--no-pager"])
        .arg(&unit)
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&out.stdout);
    let exposure = overall_exposure(&report).unwrap_or_else(|| {
        panic!(
            "no overall rating in: {report}{}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    assert!(
        exposure <= MAX_EXPOSURE,
        "exposure {exposure} > {MAX_EXPOSURE}:\n{report}"
    );
    // What the issue names, present and not weakened (the rating alone could hide one).
    for (setting, want) in [
        ("NoNewPrivileges=", "✓"),
        ("ProtectSystem=", "✓"),
        ("ProtectHome=", "✓"),
        ("PrivateTmp=", "✓"),
        ("CapabilityBoundingSet=~CAP_SYS_ADMIN", "✓"),
        ("SystemCallFilter=~@privileged", "✓"),
        ("RestrictAddressFamilies=~AF_PACKET", "✓"),
        ("RestrictAddressFamilies=~AF_NETLINK", "✓"),
    ] {
        let line = report
            .lines()
            .find(|l| l.split_whitespace().nth(1) == Some(setting))
            .unwrap_or_else(|| panic!("{setting} not rated:\n{report}"));
        assert!(line.starts_with(want), "{line}");
    }
    let text = std::fs::read_to_string(&unit).unwrap();
    for line in [
        "UMask=0027",
        "DevicePolicy=closed",
        "DeviceAllow=char-video4linux rw",
    ] {
        assert!(text.lines().any(|l| l == line), "{line} missing");
    }
}

#[test]
fn the_rating_is_read_from_systemd_analyze_output() {
    let report = "  NAME   DESCRIPTION   EXPOSURE\n✗ UMask=  Files ...  0.1\n\n\
                  → Overall exposure level for keepsight.service: 9.2 UNSAFE 😨\n";
    assert_eq!(overall_exposure(report), Some(9.2));
    assert_eq!(overall_exposure("no rating"), None);
}

/// The files of `deb` (`./usr/bin/keepsight`, ...), directories left out.
fn deb_files(deb: &Path) -> Vec<String> {
    run(Command::new("dpkg-deb").arg("--contents").arg(deb))
        .lines()
        .filter(|l| !l.starts_with('d'))
        .filter_map(|l| l.split_whitespace().nth(5).map(str::to_owned))
        .collect()
}

/// The binaries a package installs, sorted.
fn binaries_of(files: &[String]) -> Vec<String> {
    let mut bins: Vec<String> = files
        .iter()
        .filter_map(|f| f.strip_prefix("./usr/bin/").map(str::to_owned))
        .collect();
    bins.sort();
    bins
}

fn sorted(names: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    v.sort();
    v
}

/// The robot's package: what runs a robot, no test tool, its configs as conffiles.
fn check_robot_package(deb: &Path) {
    let files = deb_files(deb);
    assert_eq!(binaries_of(&files), sorted(&ROBOT_BINARIES), "{files:?}");
    for f in [
        "./etc/keepsight/paper.toml",
        "./etc/keepsight/real-robot.toml",
        "./lib/systemd/system/keepsight.service",
        "./usr/share/doc/keepsight/deploy.md",
        "./usr/share/doc/keepsight/copyright",
    ] {
        assert!(files.iter().any(|x| x == f), "{f}: {files:?}");
    }
    assert!(
        !files.iter().any(|f| f.contains("hil-")),
        "the HIL configs need the emulator: {files:?}"
    );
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
        .arg(deb)
        .arg("conffiles"));
    assert!(
        conffiles.lines().all(|l| l.starts_with("/etc/keepsight/")),
        "{conffiles}"
    );
    assert_eq!(
        conffiles.lines().count(),
        files.iter().filter(|f| f.starts_with("./etc/")).count()
    );
}

/// The tools' package: the test and bench tools and the HIL configs, needing keepsight.
fn check_tools_package(deb: &Path) {
    let files = deb_files(deb);
    assert_eq!(binaries_of(&files), sorted(&TOOLS_BINARIES), "{files:?}");
    for f in [
        "./etc/keepsight/hil-roboclaw.toml",
        "./etc/keepsight/hil-arduino.toml",
        "./usr/share/doc/keepsight-tools/copyright",
    ] {
        assert!(files.iter().any(|x| x == f), "{f}: {files:?}");
    }
    let control = run(Command::new("dpkg-deb")
        .arg("--field")
        .arg(deb)
        .arg("Depends"));
    assert!(control.starts_with("keepsight (= 0."), "{control}");
}

/// The container's driver: the paper scenario in lockstep under the unit (realtime priority
/// and memory locking asked for), then a realtime run whose link and live server listen on
/// loopback, asked over the link by `keepsight ls --connect` while it runs. The unit's own
/// sandbox applies; only its ExecStart changes (a drop-in), Restart is off, and a system
/// call outside the filter kills the service (SystemCallErrorNumber reset) instead of
/// failing with EPERM, so none goes unnoticed.
const DRIVER: &str = r#"#!/bin/sh
phase() {
    mkdir -p /run/systemd/system/keepsight.service.d
    cat > /run/systemd/system/keepsight.service.d/test.conf <<EOF
[Service]
ExecStart=
ExecStart=/usr/bin/keepsight run /etc/keepsight/paper.toml --out /var/lib/keepsight/$1 --set supervisor.progress=false $2
Restart=no
SystemCallErrorNumber=
EOF
    systemctl daemon-reload
    systemctl reset-failed keepsight.service 2>/dev/null
}
finish() {
    while systemctl is-active -q keepsight.service; do sleep 0.2; done
    systemctl show keepsight.service -p Result -p ExecMainCode -p ExecMainStatus > /result/$1.status
}
phase lockstep "--set supervisor.realtime_priority=50 --set supervisor.lock_memory=true"
systemctl start --wait keepsight.service
finish lockstep
phase linked "--set 'scenario.timing=\"realtime\"' --set 'scenario.start={x=-1.5455,y=-0.4141,psi_deg=15.0}' --set link.enabled=true --set 'link.listen=[\"tcp/127.0.0.1:7447\"]' --live 127.0.0.1:8765"
systemctl start keepsight.service
end=$(( $(date +%s) + 30 ))
while [ "$(date +%s)" -lt "$end" ]; do
    keepsight ls --json --connect tcp/127.0.0.1:7447 > /result/ls.json 2> /result/ls.err \
        && [ "$(grep -o '"state":"running"' /result/ls.json | wc -l)" -eq 5 ] && break
    sleep 0.5
done
bash -c 'exec 3<>/dev/tcp/127.0.0.1/8765' && echo open > /result/live.txt
finish linked
journalctl -b --no-pager > /result/journal.txt
"#;

/// Every file and directory under `dir` (itself included) has no permission for others.
fn assert_private(dir: &Path) {
    let mode = std::fs::symlink_metadata(dir).unwrap().mode();
    assert_eq!(mode & 0o007, 0, "{} is {:o}", dir.display(), mode & 0o777);
    if std::fs::symlink_metadata(dir).unwrap().is_dir() {
        for entry in std::fs::read_dir(dir).unwrap() {
            assert_private(&entry.unwrap().path());
        }
    }
}

fn check_unit_in_a_container() {
    if let Some(why) = nspawn::unavailable() {
        eprintln!("skipped the unit in a container: {why}");
        return;
    }
    let boot = nspawn::boot(DRIVER, 240).unwrap();
    let journal = boot.read("journal.txt");
    let context = || format!("journal:\n{journal}");
    for phase in ["lockstep", "linked"] {
        let status = boot.read(&format!("{phase}.status"));
        assert!(
            status.contains("Result=success") && status.contains("ExecMainStatus=0"),
            "{phase}: {status}\n{}",
            context()
        );
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(boot.state.join(phase).join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(summary["converged"], true, "{phase}: {summary}");
        // UMask=0027: nothing of the run directory is readable by other users.
        assert_private(&boot.state.join(phase));
    }
    assert_eq!(
        std::fs::metadata(&boot.state).unwrap().mode() & 0o777,
        0o750,
        "StateDirectoryMode"
    );
    for sign in ["status=31/SYS", "code=killed", "ProcFileDoesNotExist"] {
        assert!(!journal.contains(sign), "{sign}: {}", context());
    }
    let ls: serde_json::Value = serde_json::from_str(&boot.read("ls.json"))
        .unwrap_or_else(|e| panic!("ls over the link: {e}: {}", boot.read("ls.err")));
    let services = ls["runs"][0]["services"].as_array().unwrap();
    assert!(
        services
            .iter()
            .any(|s| s["name"] == "link" && s["state"] == "running"),
        "{ls}"
    );
    assert_eq!(boot.read("live.txt").trim(), "open", "{}", context());
}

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
    // The binaries the test support built (in this test's profile) are current; package them.
    let bins = keepsight_e2e::bin_dir();
    let ws = workspace();
    let out = run(Command::new(ws.join("scripts/package"))
        .current_dir(&ws)
        .env("KEEPSIGHT_SKIP_BUILD", "1")
        .env("KEEPSIGHT_PACKAGE_BIN_DIR", bins));
    let debs: Vec<std::path::PathBuf> = out
        .lines()
        .filter_map(|l| l.strip_prefix("package: target/debian/"))
        .map(|name| ws.join("target/debian").join(name))
        .collect();
    let named = |prefix: &str| {
        debs.iter()
            .find(|d| d.file_name().unwrap().to_string_lossy().starts_with(prefix))
            .unwrap_or_else(|| panic!("no {prefix}*.deb in: {out}"))
            .clone()
    };
    let (robot, tools) = (named("keepsight_0."), named("keepsight-tools_0."));
    assert!(robot.is_file() && tools.is_file(), "{out}");
    if out.contains("lintian") {
        assert!(out.contains("lintian: no errors"), "{out}");
    }
    check_robot_package(&robot);
    check_tools_package(&tools);

    run(Command::new("dpkg").arg("-i").arg(&robot));
    let result = std::panic::catch_unwind(|| {
        assert!(
            run(Command::new("getent").args(["passwd", "keepsight"])).starts_with("keepsight:")
        );
        let groups = run(Command::new("id").args(["-nG", "keepsight"]));
        assert!(
            groups.contains("video") && groups.contains("dialout"),
            "{groups}"
        );
        for b in TOOLS_BINARIES {
            assert!(!Path::new("/usr/bin").join(b).exists(), "{b} installed");
        }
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
        check_unit_in_a_container();
        // The tools go on top of the robot's package, and come off alone.
        run(Command::new("dpkg").arg("-i").arg(&tools));
        assert!(Path::new("/usr/bin/keepsight-ipc-probe").is_file());
        assert!(Path::new("/etc/keepsight/hil-roboclaw.toml").is_file());
        run(Command::new("dpkg").args(["-P", "keepsight-tools"]));
        for b in TOOLS_BINARIES {
            assert!(!Path::new("/usr/bin").join(b).exists(), "{b} left");
        }
        assert!(Path::new("/usr/bin/keepsight").is_file());
    });
    let _ = Command::new("dpkg")
        .args(["-P", "keepsight-tools"])
        .output();
    run(Command::new("dpkg").args(["-r", "keepsight"]));
    for b in ROBOT_BINARIES {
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
