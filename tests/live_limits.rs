//! The `--live` server's limits against real WebSocket clients (tungstenite; what the server
//! sends parsed by the `foxglove` crate's protocol types): refusal beyond `live.max_clients`
//! with a close frame naming it, a client that stops reading disconnected without holding
//! the others, 100 hostile clients with the supervisor's resident memory bounded while the
//! run converges, malformed clients counted and logged only a few times, and the warning for
//! a bind beyond loopback. Each case checks summary.json `live`.

use foxglove::websocket::ws_protocol::server::ServerMessage;
use foxglove::websocket::ws_protocol::server::status::Level;
use keepsight_e2e::live_clients::{
    Connected, connect, connect_served, live_addr, raw_connection, send_garbage, stalled_client,
    subscribe, vm_rss_kib,
};
use keepsight_e2e::{SHORT_START, Sandbox};
use serde_json::Value;
use std::process::{Child, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};
use tungstenite::Message;
use tungstenite::protocol::frame::coding::CloseCode;

/// The bound the issue sets for the supervisor with 100 hostile clients connected.
const RSS_LIMIT_KIB: u64 = 64 * 1024;

fn start_run(sb: &Sandbox, name: &str, live: &str, sets: &[&str]) -> (Child, std::path::PathBuf) {
    let out = sb.out.path().join(name);
    let stderr = std::fs::File::create(sb.out.path().join(format!("{name}.stderr"))).unwrap();
    let mut cmd = sb.keepsight();
    // INFO too: the server's lines about clients (connected, left) are rate-limited as well.
    cmd.env("RUST_LOG", "info")
        .args(["run", "configs/paper.toml", "--out"])
        .arg(&out)
        .args(["--set", "scenario.timing=\"realtime\""])
        .args(["--set", "supervisor.progress=false"]);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let child = cmd
        .args(["--live", live])
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap();
    (child, out)
}

fn interrupt(mut run: Child) {
    // SAFETY: a signal to the run this test started.
    unsafe { libc::kill(run.id() as i32, libc::SIGINT) };
    assert_eq!(run.wait().unwrap().code(), Some(130));
}

fn summary(out: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// Reads `ws` until it closes; the close frame, if one came.
fn close_frame(ws: &mut keepsight_e2e::live_clients::Socket) -> Option<(CloseCode, String)> {
    loop {
        match ws.read() {
            Ok(Message::Close(f)) => return f.map(|f| (f.code, f.reason.to_string())),
            Ok(_) => {}
            Err(_) => return None,
        }
    }
}

#[test]
fn beyond_max_clients_one_is_refused_and_a_client_that_stops_reading_does_not_hold_the_others() {
    let sb = Sandbox::new();
    let sets = [
        "live.max_clients=2",
        "live.slow_client_timeout_ms=1000",
        "live.queue_messages=64",
    ];
    let (mut run, out) = start_run(&sb, "limits", "127.0.0.1:0", &sets);
    let addr = live_addr(&sb, &mut run, Duration::from_secs(60));

    // A good client reads the image; it must keep getting frames while another stalls.
    let (mut good, channels) = connect_served(&addr);
    let image: Vec<_> = channels
        .iter()
        .filter(|(_, t)| t == "/camera/image")
        .cloned()
        .collect();
    subscribe(&mut good, &image).unwrap();
    let stalled = stalled_client(&addr).expect("the second client is served");

    // The third is refused, and told why.
    let Connected::Refused(Some(frame)) = connect(&addr) else {
        panic!("a third client was served with live.max_clients = 2");
    };
    assert_eq!(frame.code, CloseCode::Again);
    assert!(
        frame.reason.contains("live.max_clients"),
        "{}",
        frame.reason
    );

    // The good client keeps receiving frames in every second while the other one stalls,
    // until the stalled one is disconnected (1 s without taking data) and its slot is free.
    let start = Instant::now();
    let mut seconds_with_frames = [false; 5];
    while start.elapsed() < Duration::from_secs(5) {
        if let Message::Binary(b) = good.read().unwrap()
            && b[0] == 1
        {
            seconds_with_frames[start.elapsed().as_secs().min(4) as usize] = true;
        }
    }
    assert!(
        seconds_with_frames.iter().all(|s| *s),
        "{seconds_with_frames:?}"
    );
    drop(stalled);
    let (_again, _) = connect_served(&addr);
    drop(good);
    interrupt(run);

    let live = &summary(&out)["live"];
    assert_eq!(live["max_clients"], 2, "{live}");
    assert_eq!(live["clients_accepted"], 3, "{live}");
    assert_eq!(live["clients_refused"], 1, "{live}");
    assert_eq!(live["clients_disconnected_slow"], 1, "{live}");
    assert!(
        live["messages_dropped"]["queue_full"].as_u64().unwrap() > 0,
        "{live}"
    );
    assert!(live["messages_sent"].as_u64().unwrap() > 0, "{live}");
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn a_hundred_hostile_clients_keep_the_supervisor_under_64_mib_and_the_run_converges() {
    let sb = Sandbox::new();
    let max = keepsight_config::MAX_LIVE_CLIENTS;
    let sets = [
        format!("live.max_clients={max}"),
        // They stay connected (stalled) for the whole run.
        "live.slow_client_timeout_ms=600000".to_owned(),
        SHORT_START.to_owned(),
    ];
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    let (mut run, out) = start_run(&sb, "hostile", "127.0.0.1:0", &sets);
    let addr = live_addr(&sb, &mut run, Duration::from_secs(60));
    let pid = run.id();
    let done = Arc::new(AtomicBool::new(false));
    let peak = Arc::new(AtomicU64::new(0));
    let sampler = {
        let (done, peak) = (done.clone(), peak.clone());
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                if let Some(kib) = vm_rss_kib(pid) {
                    peak.fetch_max(kib, Ordering::Relaxed);
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        })
    };
    let mut stalled = Vec::new();
    let mut refused = 0;
    for _ in 0..100 {
        match stalled_client(&addr) {
            Ok(ws) => stalled.push(ws),
            Err(frame) => {
                let frame = frame.expect("a refusal has a close frame");
                assert_eq!(frame.code, CloseCode::Again);
                refused += 1;
            }
        }
    }
    assert_eq!(stalled.len(), max as usize);
    assert_eq!(refused, 100 - max as usize);
    let status = run.wait().unwrap();
    done.store(true, Ordering::Relaxed);
    sampler.join().unwrap();
    drop(stalled);

    let peak_kib = peak.load(Ordering::Relaxed);
    eprintln!(
        "supervisor VmRSS peak with {max} stalled clients and {refused} refused: {peak_kib} KiB"
    );
    assert!(
        peak_kib > 0 && peak_kib <= RSS_LIMIT_KIB,
        "VmRSS peak {peak_kib} KiB"
    );
    let s = summary(&out);
    assert_eq!(status.code(), Some(0), "{s}");
    assert_eq!(s["converged"], true);
    let live = &s["live"];
    assert_eq!(live["clients_accepted"], max, "{live}");
    assert_eq!(live["clients_refused"], 100 - max, "{live}");
    assert!(
        live["messages_dropped"]["queue_full"].as_u64().unwrap() > 0,
        "{live}"
    );
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

#[test]
fn malformed_clients_are_counted_and_logged_a_few_times_and_a_network_bind_warns() {
    let sb = Sandbox::new();
    let (mut run, out) = start_run(&sb, "garbage", "0.0.0.0:0", &[]);
    let addr = live_addr(&sb, &mut run, Duration::from_secs(60));

    // 1 111 malformed messages from one client: a few answers, then it is disconnected.
    let (mut ws, _) = connect_served(&addr);
    let sent = send_garbage(&mut ws, 1111);
    assert!(sent >= 100, "the server took {sent} messages");
    let mut statuses = 0;
    let closed = loop {
        match ws.read() {
            Ok(Message::Close(f)) => break f,
            Ok(m @ Message::Text(_)) => {
                if let Ok(ServerMessage::Status(st)) = ServerMessage::try_from(&m) {
                    assert_eq!(st.level, Level::Error);
                    statuses += 1;
                }
            }
            Ok(_) => {}
            Err(e) => panic!("no close frame: {e}"),
        }
    };
    let closed = closed.expect("a close frame");
    assert_eq!(closed.code, CloseCode::Policy);
    assert!(closed.reason.contains("invalid"), "{}", closed.reason);
    assert!((1..=3).contains(&statuses), "{statuses} status answers");

    // An oversized message, a plain HTTP request and a connection that never speaks.
    let (mut big, _) = connect_served(&addr);
    let _ = big.send(Message::Text("x".repeat(200_000).into()));
    // A close frame (policy) if it arrives before the connection ends; never a normal end.
    let ended = close_frame(&mut big);
    assert!(
        ended.as_ref().is_none_or(|(c, _)| *c == CloseCode::Policy),
        "{ended:?}"
    );
    let _http = raw_connection(&addr, b"GET / HTTP/1.1\r\nHost: x\r\n\r\n");
    let _silent = raw_connection(&addr, b"");
    std::thread::sleep(Duration::from_secs(6));
    interrupt(run);

    let live = &summary(&out)["live"];
    assert_eq!(live["loopback"], false, "{live}");
    assert!(live["client_errors"].as_u64().unwrap() >= 101, "{live}");
    assert_eq!(live["clients_disconnected_invalid"], 2, "{live}");
    assert_eq!(live["handshakes_failed"], 2, "{live}");
    let stderr = std::fs::read_to_string(sb.out.path().join("garbage.stderr")).unwrap();
    let live_lines = stderr
        .lines()
        .filter(|l| l.contains("WARN live: ") || l.contains("INFO live: "))
        .count() as u64;
    assert!(live_lines <= 8, "{live_lines} lines:\n{stderr}");
    assert_eq!(live["client_log_lines"], live_lines, "{live}");
    let warnings = stderr
        .lines()
        .filter(|l| l.contains("is not a loopback address"))
        .count();
    assert_eq!(warnings, 1, "{stderr}");
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}

/// The paired comparison docs/benchmarks.md reports (a benchmark, not a test of speed:
/// machines are noisy, so it asserts only that every run converged): capture -> command of
/// the realtime paper run (short start) with `--live` and no client, against the same with
/// 100 hostile clients (`live.max_clients` = 32 served and stalled, 68 refused), the two
/// alternated `KEEPSIGHT_LIVE_BENCH_PAIRS` times (default 5).
#[test]
#[ignore = "a benchmark: cargo test --release -p keepsight-e2e --test live_limits -- --ignored --nocapture"]
fn bench_capture_to_command_with_hostile_live_clients() {
    let pairs: usize = std::env::var("KEEPSIGHT_LIVE_BENCH_PAIRS")
        .ok()
        .and_then(|p| p.parse().ok())
        .unwrap_or(5);
    let max = keepsight_config::MAX_LIVE_CLIENTS;
    let max_set = format!("live.max_clients={max}");
    let sets = [
        max_set.as_str(),
        "live.slow_client_timeout_ms=600000",
        SHORT_START,
    ];
    let mut rows = Vec::new();
    for pair in 0..pairs {
        for hostile in [false, true] {
            let sb = Sandbox::new();
            let (mut run, out) = start_run(&sb, "bench", "127.0.0.1:0", &sets);
            let addr = live_addr(&sb, &mut run, Duration::from_secs(60));
            let crowd = hostile.then(|| keepsight_e2e::live_clients::hostile_crowd(&addr, 100));
            let status = run.wait().unwrap();
            drop(crowd);
            let s = summary(&out);
            assert_eq!(status.code(), Some(0), "{s}");
            let c2c = &s["latency"]["capture_to_command"];
            let mem = &s["memory"]["supervisor"]["rss_max_mb"];
            rows.push(format!(
                "| {pair} | {} | {:.3} | {:.3} | {} | {mem:.1} |",
                if hostile { "100 hostile" } else { "none" },
                c2c["p50_ms"].as_f64().unwrap(),
                c2c["p99_ms"].as_f64().unwrap(),
                c2c["count"],
            ));
        }
    }
    eprintln!(
        "| pair | live clients | capture->command p50 ms | p99 ms | frames | supervisor RSS max MB |"
    );
    eprintln!("|---|---|---|---|---|---|");
    for r in rows {
        eprintln!("{r}");
    }
}
