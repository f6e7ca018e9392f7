//! Soak test: realtime runs with random SIGKILL / SIGSTOP / SIGCONT of random services (and
//! of the supervisor itself) at random times, for `KEEPSIGHT_SOAK_MINUTES` minutes. Not part
//! of the default suite: without the variable it prints why it skipped. `scripts/soak N` runs
//! it for N minutes.
//!
//! Every run must end with a complete, parseable record that agrees with its exit code, leave
//! no process and no shared memory behind, and the robot must never move on a command older
//! than the plant's watchdog allows (checked live by an observer on `plant/state`). Each run
//! also serves `--live` to hostile WebSocket clients (`live_clients::harass`: crowds that
//! subscribe to everything and stop reading, malformed messages): the supervisor's `VmRSS`
//! must stay under 64 MiB and summary.json `live` must count them.

use keepsight_e2e::{SHORT_START, Sandbox, live_clients, processes_mentioning};
use keepsight_ipc::{Participant, RunNamespace, Subscriber, WaitInput, run_wait_loop};
use keepsight_msgs::{PlantState, topics};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

const PAPER: &str = "configs/paper.toml";
/// `plant.watchdog_ms` of paper.toml.
const WATCHDOG_MS: f64 = 200.0;
/// Longest braking from the paper config's speeds: 0.3 m/s at 2 m/s^2 and 1 rad/s at
/// 8 rad/s^2 take 150 ms and 125 ms.
const BRAKE_MS: f64 = 150.0;
/// One plant step plus scheduling slack on a loaded 2-core machine.
const SLACK_MS: f64 = 1.0 + 50.0;
/// Longest a single run may take (the scenario needs ~17 s plus restarts and stops).
const RUN_TIMEOUT: Duration = Duration::from_secs(120);
/// The supervisor's resident memory bound with hostile `--live` clients (issue 25).
const LIVE_RSS_LIMIT_KIB: u64 = 64 * 1024;

/// What a fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Action {
    Kill,
    StopContinue,
}

/// One injected fault, for the report.
#[derive(Debug, Clone)]
struct Injected {
    target: String,
    action: Action,
    at_s: f64,
    stopped_ms: u64,
}

/// The service processes (name, pid) that are children of `supervisor`.
fn children_of(supervisor: i32) -> Vec<(String, i32)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        let Some((head, rest)) = stat.rsplit_once(')') else {
            continue;
        };
        let comm = head.split_once('(').map(|(_, c)| c).unwrap_or("");
        let fields: Vec<&str> = rest.split_whitespace().collect();
        if fields.len() > 1 && fields[0] != "Z" && fields[1].parse::<i32>().ok() == Some(supervisor)
        {
            out.push((comm.to_owned(), pid));
        }
    }
    out
}

fn signal(pid: i32, sig: i32) {
    // SAFETY: kill(2) has no memory-safety preconditions.
    unsafe {
        libc::kill(pid, sig);
    }
}

/// Watches `plant/state` of the run started by `supervisor` under `base` and returns the
/// watchdog violations it saw: states in which the robot moved on a command older than the
/// watchdog + braking allow.
fn observe(base: PathBuf, supervisor: i32, done: Arc<AtomicBool>) -> (u64, Vec<String>) {
    let prefix = format!("run-{supervisor}-");
    let started = Instant::now();
    let run_id = loop {
        if done.load(Ordering::Relaxed) || started.elapsed() > Duration::from_secs(30) {
            return (0, vec![]);
        }
        let found = std::fs::read_dir(&base)
            .into_iter()
            .flatten()
            .flatten()
            .find_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                name.starts_with(&prefix).then_some(name)
            });
        if let Some(id) = found {
            break id;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    // Join only once the plant publishes, so the observer never creates the topic itself.
    let Ok(ns) = RunNamespace::with_base(&run_id, &base) else {
        return (0, vec![]);
    };
    let me = loop {
        if done.load(Ordering::Relaxed) {
            return (0, vec![]);
        }
        if ns.nodes().iter().any(|n| n.name == "plant" && n.alive)
            && let Ok(me) = Participant::join(&ns, "soak-observer")
        {
            break me;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let Ok(states) = me.subscriber(topics::PLANT_STATE) else {
        return (0, vec![]);
    };
    check_states(&states, &done)
}

fn check_states(states: &Subscriber<PlantState>, done: &AtomicBool) -> (u64, Vec<String>) {
    let limit_ns = ((WATCHDOG_MS + BRAKE_MS + SLACK_MS) * 1e6) as u64;
    let mut seen = 0u64;
    let mut violations = Vec::new();
    let mut silent_ticks = 0u32;
    let inputs = [WaitInput::new((), states)];
    let _ = run_wait_loop(&inputs, Some(Duration::from_millis(20)), |_| {
        let _ = states.drain(|s| {
            seen += 1;
            let moving = s.v_mps != 0.0 || s.omega_radps != 0.0;
            let age_ns = s.time_ns.saturating_sub(s.applied_time_ns);
            if moving && s.applied_command_seq != u64::MAX && age_ns > limit_ns {
                violations.push(format!(
                    "state {} moved (v {:.3} m/s, omega {:.3} rad/s) on a command applied {:.0} ms earlier",
                    s.seq,
                    s.v_mps,
                    s.omega_radps,
                    age_ns as f64 * 1e-6
                ));
            }
        });
        // Leave as soon as the plant is gone (the run is ending) so the supervisor can
        // remove the namespace; a stopped plant keeps its publisher.
        silent_ticks = if states.publisher_count() == 0 {
            silent_ticks + 1
        } else {
            0
        };
        if done.load(Ordering::Relaxed) || silent_ticks >= 2 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    (seen, violations)
}

/// The sender id the soak's hostile Zenoh peer puts in front of its frames.
const INTRUDER_ID: &str = "f5f5f5f5f5f5f5f5f5f5f5f5f5f5f5f5";

/// Ends the hostile Zenoh peer (on SIGTERM it stops forging and prints its report).
fn stop_intruder(intruder: Child) -> serde_json::Value {
    signal(intruder.id() as i32, libc::SIGTERM);
    keepsight_e2e::link_hosts::report(intruder.wait_with_output().unwrap())
}

/// The hostile Zenoh peer on the run's link (tests/link_hostile.rs): nothing it forged was
/// executed, and what reached the link was counted as rejected (a killed link loses at
/// most its last half second of counts).
fn check_intrusion(r: &serde_json::Value, dir: &Path) -> Vec<String> {
    let mut problems = Vec::new();
    let s = summary_of(dir);
    let puts = r["puts"]["command"].as_u64().unwrap_or(0);
    let counted = s["network_samples_rejected"]["control/command"][INTRUDER_ID]
        .as_u64()
        .unwrap_or(0);
    eprintln!("soak: the hostile Zenoh peer forged {puts} commands, {counted} counted as rejected");
    if !s.is_null() && (counted > puts || (puts > 100 && counted == 0)) {
        problems.push(format!(
            "{counted} of {puts} forged commands counted as rejected from the network"
        ));
    }
    let trajectory = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap_or_default();
    if keepsight_e2e::link_hosts::forged_rows(&trajectory) > 0 {
        problems.push("the plant executed a forged command".into());
    }
    problems
}

/// `summary.json` of a run directory (`null` when missing or not JSON).
fn summary_of(dir: &Path) -> serde_json::Value {
    std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

/// The `--live` server under hostile clients (`live_clients::harass`): the supervisor's
/// memory stays bounded, and a finished run's summary.json counts the clients while the log
/// lines about them stay within the rate limit (5 per 30 s window and one counting line).
fn check_live(h: &live_clients::Harassment, s: &serde_json::Value) -> Vec<String> {
    let mut problems = Vec::new();
    if h.peak_rss_kib > LIVE_RSS_LIMIT_KIB {
        problems.push(format!(
            "supervisor VmRSS reached {} KiB with hostile live clients ({h:?})",
            h.peak_rss_kib
        ));
    }
    if s.is_null() || !h.found_server {
        return problems;
    }
    let live = &s["live"];
    let count = |k: &str| live[k].as_u64().unwrap_or(0);
    if h.served + h.refused > 0 && count("clients_accepted") + count("clients_refused") == 0 {
        problems.push(format!(
            "summary.json live counts no client ({h:?}): {live}"
        ));
    }
    let windows = s["wall_time_s"].as_f64().unwrap_or(0.0) / 30.0 + 2.0;
    let lines = live["client_log_lines"].as_u64().unwrap_or(u64::MAX);
    if lines as f64 > windows * 6.0 + 1.0 {
        problems.push(format!("{lines} log lines about live clients: {live}"));
    }
    problems
}

/// Checks what one finished run left; returns the problems found.
fn check_record(dir: &Path, exit: Option<i32>) -> Vec<String> {
    let mut problems = Vec::new();
    let s = summary_of(dir);
    if s.is_null() {
        problems.push("summary.json missing or not JSON".into());
        return problems;
    }
    for key in [
        "converged",
        "final_position_error_m",
        "final_heading_error_deg",
        "max_abs_phi_deg",
        "fov_violation_frames",
        "path_length_m",
        "sim_time_s",
        "wall_time_s",
        "frames",
        "mode_switches",
    ] {
        if s.get(key).is_none() {
            problems.push(format!("summary.json lacks `{key}`"));
        }
    }
    let converged = s["converged"].as_bool();
    let expected_exit = match converged {
        Some(true) => Some(0),
        _ => Some(1),
    };
    if exit != expected_exit {
        problems.push(format!("exit code {exit:?} but converged = {converged:?}"));
    }
    match std::fs::read_to_string(dir.join("trajectory.csv")) {
        Err(e) => problems.push(format!("trajectory.csv: {e}")),
        Ok(text) => {
            let mut lines = text.lines();
            if !lines
                .next()
                .is_some_and(|h| h.starts_with("t_s,x,y,psi,r,theta,phi,mode,v,omega"))
            {
                problems.push("trajectory.csv: bad header".into());
            }
            let mut rows = 0usize;
            let mut last_t = f64::NEG_INFINITY;
            for (i, line) in lines.enumerate() {
                rows += 1;
                let f: Vec<&str> = line.split(',').collect();
                let numeric_ok = f.len() >= 10
                    && f.iter()
                        .enumerate()
                        .filter(|(j, _)| *j != 7 && *j < 10)
                        .all(|(_, v)| v.parse::<f64>().is_ok_and(f64::is_finite));
                if !numeric_ok {
                    problems.push(format!("trajectory.csv row {} malformed: {line}", i + 2));
                    break;
                }
                let t: f64 = f[0].parse().unwrap();
                if t < last_t {
                    problems.push(format!("trajectory.csv row {}: time goes back", i + 2));
                    break;
                }
                last_t = t;
            }
            if rows == 0 {
                problems.push("trajectory.csv has no rows".into());
            }
        }
    }
    if converged == Some(true) {
        let pos = s["final_position_error_m"]
            .as_f64()
            .unwrap_or(f64::INFINITY);
        let head = s["final_heading_error_deg"]
            .as_f64()
            .unwrap_or(f64::INFINITY);
        if pos > 0.02 || head.abs() > 2.0 {
            problems.push(format!("converged with final errors {pos} m, {head} deg"));
        }
    }
    if let Ok(text) = std::fs::read_to_string(dir.join("latency.csv")) {
        // A frame is identified by its camera epoch (restarts) and its sequence number.
        let header: Vec<&str> = text.lines().next().unwrap_or("").split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name);
        let (Some(epoch), Some(seq)) = (col("frame_epoch"), col("frame_seq")) else {
            problems.push(format!(
                "latency.csv: header lacks frame_epoch/frame_seq: {header:?}"
            ));
            return problems;
        };
        let mut ids = std::collections::HashSet::new();
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let id = format!(
                "{}/{}",
                f.get(epoch).unwrap_or(&""),
                f.get(seq).unwrap_or(&"")
            );
            if !ids.insert(id.clone()) {
                problems.push(format!("latency.csv: frame `{id}` appears twice"));
                break;
            }
        }
    }
    problems
}

#[test]
fn soak_random_kills_and_stops() {
    let Some(minutes) = std::env::var("KEEPSIGHT_SOAK_MINUTES")
        .ok()
        .and_then(|m| m.parse::<f64>().ok())
    else {
        eprintln!("soak: skipped (set KEEPSIGHT_SOAK_MINUTES=N or run scripts/soak N)");
        return;
    };
    let seed: u64 = std::env::var("KEEPSIGHT_SOAK_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_secs()
        });
    eprintln!("soak: {minutes} min, seed {seed}");
    let mut rng = StdRng::seed_from_u64(seed);
    let end = Instant::now() + Duration::from_secs_f64(minutes * 60.0);
    let mut runs = 0u32;
    let mut failures: Vec<String> = Vec::new();
    let mut injected: BTreeMap<(String, Action), u32> = BTreeMap::new();
    let mut exits: BTreeMap<String, u32> = BTreeMap::new();
    let mut states_checked = 0u64;
    while Instant::now() < end {
        runs += 1;
        let sb = Sandbox::new();
        let dir = sb.out.path().join("run");
        let link_port = keepsight_e2e::link_hosts::free_port();
        let mut child: Child = sb
            .keepsight()
            .args(["run", PAPER, "--out"])
            .arg(&dir)
            .args(["--set", "supervisor.progress=false"])
            .args(["--set", "scenario.timing=\"realtime\""])
            .args(["--set", SHORT_START])
            // The link on loopback, with a hostile Zenoh peer on it for the whole run.
            .args(["--set", "link.enabled=true", "--set"])
            .arg(format!("link.listen=[\"tcp/127.0.0.1:{link_port}\"]"))
            .args(["--live", "127.0.0.1:0"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let sup = child.id() as i32;
        let done = Arc::new(AtomicBool::new(false));
        let observer = {
            let base = sb.ipc.path().to_path_buf();
            let done = done.clone();
            std::thread::spawn(move || observe(base, sup, done))
        };
        // Hostile Foxglove clients for the whole run.
        let harasser = {
            let (base, done) = (sb.ipc.path().to_path_buf(), done.clone());
            std::thread::spawn(move || live_clients::harass(base, sup as u32, &done))
        };
        let started = Instant::now();
        let intruder = keepsight_e2e::link_hosts::intruder(
            &format!("tcp/127.0.0.1:{link_port}"),
            INTRUDER_ID,
            None,
            &["--listen-s", "5", "--attack-s", "600", "--rate-hz", "100"],
        )
        .spawn()
        .unwrap();
        let mut faults: Vec<Injected> = Vec::new();
        let mut next_fault = Duration::from_secs_f64(rng.random_range(1.0..6.0));
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break Some(status);
            }
            if started.elapsed() > RUN_TIMEOUT {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            if started.elapsed() >= next_fault && faults.len() < 4 {
                let services = children_of(sup);
                let target = if rng.random_bool(0.1) {
                    Some(("keepsight".to_owned(), sup))
                } else if services.is_empty() {
                    None
                } else {
                    // The plant (restart policy `never`) ends the run when killed, so it is
                    // only stopped and continued.
                    Some(services[rng.random_range(0..services.len())].clone())
                };
                if let Some((name, pid)) = target {
                    let kill_ok = name != "keepsight" && !name.contains("plant");
                    let action = if kill_ok && rng.random_bool(0.4) {
                        Action::Kill
                    } else {
                        Action::StopContinue
                    };
                    let mut stopped_ms = 0;
                    match action {
                        Action::Kill => signal(pid, libc::SIGKILL),
                        Action::StopContinue => {
                            stopped_ms = rng.random_range(20..2500);
                            signal(pid, libc::SIGSTOP);
                            std::thread::sleep(Duration::from_millis(stopped_ms));
                            signal(pid, libc::SIGCONT);
                        }
                    }
                    *injected.entry((name.clone(), action)).or_default() += 1;
                    faults.push(Injected {
                        target: name,
                        action,
                        at_s: started.elapsed().as_secs_f64(),
                        stopped_ms,
                    });
                }
                next_fault =
                    started.elapsed() + Duration::from_secs_f64(rng.random_range(0.5..6.0));
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        done.store(true, Ordering::Relaxed);
        let (seen, violations) = observer.join().unwrap();
        let intrusion = stop_intruder(intruder);
        let harassed = harasser.join().unwrap();
        states_checked += seen;
        let mut stderr = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut stderr);
        }
        let exit = status.and_then(|s| s.code());
        *exits.entry(format!("{exit:?}")).or_default() += 1;
        let mut problems = match status {
            None => vec![format!("did not end within {RUN_TIMEOUT:?}")],
            Some(_) => check_record(&dir, exit),
        };
        let stop_reason = summary_of(&dir)["stop_reason"]
            .as_str()
            .unwrap_or("")
            .to_owned();
        if stop_reason == "interrupted" {
            problems.push("the run ended `interrupted` although nobody asked it to stop".into());
        }
        // Stopping and continuing (a debugger, Ctrl-Z + fg) must not cost the run its goal.
        if faults.iter().all(|f| f.action == Action::StopContinue) && exit != Some(0) {
            problems.push(format!(
                "only stop/continue faults, yet not converged ({stop_reason})"
            ));
        }
        problems.extend(violations.into_iter().take(3));
        problems.extend(check_intrusion(&intrusion, &dir));
        problems.extend(check_live(&harassed, &summary_of(&dir)));
        std::thread::sleep(Duration::from_millis(200));
        let alive = processes_mentioning(&format!("run-{sup}-"));
        if !alive.is_empty() {
            problems.push(format!("processes left running: {alive:?}"));
            for pid in alive {
                signal(pid, libc::SIGKILL);
            }
        }
        let left = sb.leftovers();
        if !left.is_empty() {
            problems.push(format!("left behind: {left:?}"));
        }
        let summary = summary_of(&dir);
        eprintln!(
            "soak run {runs}: exit {exit:?}, converged {}, stop {}, {} states observed, live clients {} served {} refused {} garbage, supervisor VmRSS peak {} KiB, faults {:?}",
            summary["converged"],
            summary["stop_reason"],
            seen,
            harassed.served,
            harassed.refused,
            harassed.garbage_sent,
            harassed.peak_rss_kib,
            faults
                .iter()
                .map(|f| format!(
                    "{}:{:?}@{:.1}s/{}ms",
                    f.target, f.action, f.at_s, f.stopped_ms
                ))
                .collect::<Vec<_>>()
        );
        if !problems.is_empty() {
            let msg = format!(
                "run {runs} (faults {faults:?}): {}\nstderr: {}",
                problems.join("; "),
                stderr.lines().rev().take(5).collect::<Vec<_>>().join(" | ")
            );
            eprintln!("soak FAILURE: {msg}");
            failures.push(msg);
        }
    }
    let total: u32 = injected.values().sum();
    eprintln!(
        "soak: {runs} runs, {total} faults injected, {} failures",
        failures.len()
    );
    for ((target, action), n) in &injected {
        eprintln!("soak:   {target} {action:?}: {n}");
    }
    eprintln!(
        "soak: exit codes {exits:?}; {states_checked} plant states checked against the watchdog"
    );
    assert!(
        failures.is_empty(),
        "{} failing runs:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
