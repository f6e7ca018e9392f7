//! Real WebSocket clients of a `keepsight run --live` server (tungstenite), well-behaved and
//! hostile, for the live tests and the soak. Everything the server sends is parsed with the
//! `foxglove` crate's own protocol types (`ServerMessage`), and subscriptions are built with
//! them, so the server is checked against Foxglove's reading of the protocol, not ours.

use crate::Sandbox;
use foxglove::websocket::ws_protocol::JsonMessage;
use foxglove::websocket::ws_protocol::client::{Subscribe, Subscription};
use foxglove::websocket::ws_protocol::server::ServerMessage;
use serde_json::Value;
use std::io::Write;
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::{Child, Command};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::protocol::CloseFrame;
use tungstenite::{Message, WebSocket};

/// A client's socket (boxed: it is large, and hostile crowds hold hundreds).
pub type Socket = Box<WebSocket<TcpStream>>;

/// The `--live` address of the sandbox's one run, from `keepsight ls --json`, once it is
/// there (panics after `timeout`, or when the run ends first).
pub fn live_addr(sb: &Sandbox, run: &mut Child, timeout: Duration) -> String {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(a) = listed_live_addr(&mut sb.keepsight()) {
            return a;
        }
        assert!(Instant::now() < deadline, "no live run with --live");
        assert!(run.try_wait().unwrap().is_none(), "the run ended");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The `--live` address `ls` (the command given, with its `KEEPSIGHT_IPC_DIR`) lists for
/// the first run, with `0.0.0.0` read as loopback.
fn listed_live_addr(keepsight: &mut Command) -> Option<String> {
    let out = keepsight.args(["ls", "--json"]).output().ok()?;
    let ls: Value = serde_json::from_slice(&out.stdout).ok()?;
    let a = ls["runs"][0]["live_addr"].as_str()?;
    Some(a.replace("0.0.0.0", "127.0.0.1"))
}

/// What connecting gave.
pub enum Connected {
    /// Served: the socket, after `serverInfo` and `advertise` (the advertised channels).
    Served(Socket, Vec<(u64, String)>),
    /// Refused after the handshake, with the server's close frame.
    Refused(Option<CloseFrame>),
}

/// Connects the way Foxglove does (offering `foxglove.websocket.v1` and `foxglove.sdk.v1`)
/// and reads up to the channel advertisement, or the close frame of a refusal. Every step
/// has a timeout; the reason when one fails.
pub fn try_connect(addr: &str) -> Result<Connected, String> {
    let sock: std::net::SocketAddr = addr.parse().map_err(|e| format!("{addr}: {e}"))?;
    let stream = TcpStream::connect_timeout(&sock, Duration::from_secs(2))
        .map_err(|e| format!("connect: {e}"))?;
    stream
        .set_read_timeout(Some(Duration::from_secs(20)))
        .and_then(|_| stream.set_write_timeout(Some(Duration::from_secs(20))))
        .map_err(|e| e.to_string())?;
    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1, foxglove.sdk.v1".parse().unwrap(),
    );
    let (mut ws, _) = tungstenite::client(req, stream).map_err(|e| format!("handshake: {e}"))?;
    loop {
        match ws.read() {
            Ok(Message::Close(frame)) => return Ok(Connected::Refused(frame)),
            Ok(m @ Message::Text(_)) => {
                if let Ok(ServerMessage::Advertise(a)) = ServerMessage::try_from(&m) {
                    let channels = a
                        .channels
                        .iter()
                        .map(|c| (c.id, c.topic.to_string()))
                        .collect();
                    return Ok(Connected::Served(Box::new(ws), channels));
                }
            }
            Ok(_) => {}
            Err(tungstenite::Error::ConnectionClosed) => return Ok(Connected::Refused(None)),
            Err(e) => return Err(format!("reading from the live server: {e}")),
        }
    }
}

/// [`try_connect`], panicking on failure.
pub fn connect(addr: &str) -> Connected {
    try_connect(addr).unwrap_or_else(|e| panic!("{addr}: {e}"))
}

/// Connects and expects to be served.
pub fn connect_served(addr: &str) -> (Socket, Vec<(u64, String)>) {
    match connect(addr) {
        Connected::Served(ws, channels) => (ws, channels),
        Connected::Refused(f) => panic!("refused: {f:?}"),
    }
}

/// Subscribes to `channels` (subscription id = channel id + 100).
pub fn subscribe(ws: &mut Socket, channels: &[(u64, String)]) -> tungstenite::Result<()> {
    let sub = Subscribe::new(
        channels
            .iter()
            .map(|(id, _)| Subscription::new(*id as u32 + 100, *id)),
    );
    ws.send(Message::Text(sub.to_string().into()))
}

/// A hostile client: connects, subscribes to every channel and never reads again. `Err`
/// when it was refused (with the close frame).
pub fn stalled_client(addr: &str) -> Result<Socket, Option<CloseFrame>> {
    match connect(addr) {
        Connected::Served(mut ws, channels) => {
            subscribe(&mut ws, &channels).expect("subscribing");
            Ok(ws)
        }
        Connected::Refused(frame) => Err(frame),
    }
}

/// `n` hostile clients at `addr`, one after the other: the served ones stalled (returned),
/// the refused ones counted. Connections that fail (the server stopped, ...) end it early.
pub fn hostile_crowd(addr: &str, n: usize) -> (Vec<Socket>, usize) {
    let (mut stalled, mut refused) = (Vec::new(), 0);
    for _ in 0..n {
        match try_connect(addr) {
            Ok(Connected::Served(mut ws, channels)) => {
                if subscribe(&mut ws, &channels).is_err() {
                    break;
                }
                stalled.push(ws);
            }
            Ok(Connected::Refused(_)) => refused += 1,
            Err(_) => break,
        }
    }
    (stalled, refused)
}

/// The garbage a hostile client sends, `i`-th message: not JSON, an unknown op, binary
/// junk, a subscription to a channel that does not exist, an unsupported operation.
pub fn garbage(i: usize) -> Message {
    match i % 5 {
        0 => Message::Text(format!("{{not json {i}").into()),
        1 => Message::Text(format!(r#"{{"op":"launch","n":{i}}}"#).into()),
        2 => Message::Binary(vec![0xee, (i % 251) as u8, 3, 4].into()),
        3 => Message::Text(
            format!(r#"{{"op":"subscribe","subscriptions":[{{"id":{i},"channelId":99999}}]}}"#)
                .into(),
        ),
        _ => Message::Text(r#"{"op":"getParameters","parameterNames":["x"]}"#.into()),
    }
}

/// Sends `n` garbage messages (stopping when the server closes); returns how many went out.
pub fn send_garbage(ws: &mut Socket, n: usize) -> usize {
    for i in 0..n {
        if ws.send(garbage(i)).is_err() {
            return i;
        }
    }
    n
}

/// Opens a TCP connection that never completes a WebSocket handshake (sends `bytes`).
pub fn raw_connection(addr: &str, bytes: &[u8]) -> TcpStream {
    let mut s = TcpStream::connect(addr).unwrap();
    let _ = s.write_all(bytes);
    s
}

/// The resident set (`VmRSS`) of `pid`, KiB.
pub fn vm_rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// What [`harass`] did to a run's live server.
#[derive(Debug, Default, Clone)]
pub struct Harassment {
    /// The supervisor's largest `VmRSS` seen, KiB.
    pub peak_rss_kib: u64,
    /// Whether the run's `--live` address was found.
    pub found_server: bool,
    /// Clients served (then stalled, or sending garbage).
    pub served: usize,
    /// Clients refused.
    pub refused: usize,
    /// Malformed messages sent.
    pub garbage_sent: usize,
}

/// Harasses the `--live` server of the one run under `ipc_dir` (supervisor `pid`) until
/// `done`: rounds of one client sending 1 111 malformed messages and 40 clients that
/// subscribe to everything and stop reading (the served ones are held open until the server
/// drops them), and the supervisor's `VmRSS` sampled every 50 ms throughout. Nothing here
/// panics: the run may be killed at any time.
pub fn harass(ipc_dir: PathBuf, pid: u32, done: &AtomicBool) -> Harassment {
    let peak = AtomicU64::new(0);
    let mut h = std::thread::scope(|scope| {
        scope.spawn(|| {
            while !done.load(Ordering::Relaxed) {
                if let Some(kib) = vm_rss_kib(pid) {
                    peak.fetch_max(kib, Ordering::Relaxed);
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        });
        harass_rounds(&ipc_dir, done)
    });
    h.peak_rss_kib = peak.load(Ordering::Relaxed);
    h
}

fn harass_rounds(ipc_dir: &std::path::Path, done: &AtomicBool) -> Harassment {
    let mut h = Harassment::default();
    let addr = loop {
        if done.load(Ordering::Relaxed) {
            return h;
        }
        let mut ls = Command::new(crate::bin_dir().join("keepsight"));
        ls.env("KEEPSIGHT_IPC_DIR", ipc_dir);
        if let Some(a) = listed_live_addr(&mut ls) {
            break a;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    h.found_server = true;
    let mut held: Vec<Socket> = Vec::new();
    while !done.load(Ordering::Relaxed) {
        match try_connect(&addr) {
            Ok(Connected::Served(mut ws, _)) => {
                h.served += 1;
                h.garbage_sent += send_garbage(&mut ws, 1111);
            }
            Ok(Connected::Refused(_)) => h.refused += 1,
            Err(_) => {}
        }
        let (stalled, refused) = hostile_crowd(&addr, 40);
        h.served += stalled.len();
        h.refused += refused;
        held.extend(stalled);
        if held.len() > 200 {
            held.drain(..100);
        }
        for _ in 0..10 {
            if done.load(Ordering::Relaxed) {
                break;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
    h
}
