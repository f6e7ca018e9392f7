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
use std::process::Child;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::protocol::CloseFrame;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// A client's socket.
pub type Socket = WebSocket<MaybeTlsStream<TcpStream>>;

/// The `--live` address of the sandbox's one run, from `keepsight ls --json`, once it is
/// there (panics after `timeout`, or when the run ends first).
pub fn live_addr(sb: &Sandbox, run: &mut Child, timeout: Duration) -> String {
    let deadline = Instant::now() + timeout;
    loop {
        let out = sb.keepsight().args(["ls", "--json"]).output().unwrap();
        let ls: Value = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
        if let Some(a) = ls["runs"][0]["live_addr"].as_str() {
            return a.replace("0.0.0.0", "127.0.0.1");
        }
        assert!(Instant::now() < deadline, "no live run with --live: {ls}");
        assert!(run.try_wait().unwrap().is_none(), "the run ended");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// What connecting gave.
pub enum Connected {
    /// Served: the socket, after `serverInfo` and `advertise` (the advertised channels).
    Served(Socket, Vec<(u64, String)>),
    /// Refused after the handshake, with the server's close frame.
    Refused(Option<CloseFrame>),
}

/// Connects the way Foxglove does (offering `foxglove.websocket.v1` and `foxglove.sdk.v1`)
/// and reads up to the channel advertisement, or the close frame of a refusal.
pub fn connect(addr: &str) -> Connected {
    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1, foxglove.sdk.v1".parse().unwrap(),
    );
    let (mut ws, _) = tungstenite::connect(req).expect("the WebSocket handshake");
    if let MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    }
    loop {
        match ws.read() {
            Ok(Message::Close(frame)) => return Connected::Refused(frame),
            Ok(m @ Message::Text(_)) => {
                if let Ok(ServerMessage::Advertise(a)) = ServerMessage::try_from(&m) {
                    let channels = a
                        .channels
                        .iter()
                        .map(|c| (c.id, c.topic.to_string()))
                        .collect();
                    return Connected::Served(ws, channels);
                }
            }
            Ok(_) => {}
            Err(tungstenite::Error::ConnectionClosed) => return Connected::Refused(None),
            Err(e) => panic!("reading from the live server: {e}"),
        }
    }
}

/// Connects and expects to be served.
pub fn connect_served(addr: &str) -> (Socket, Vec<(u64, String)>) {
    match connect(addr) {
        Connected::Served(ws, channels) => (ws, channels),
        Connected::Refused(f) => panic!("refused: {f:?}"),
    }
}

/// Subscribes to `channels` (subscription id = channel id + 100).
pub fn subscribe(ws: &mut Socket, channels: &[(u64, String)]) {
    let sub = Subscribe::new(
        channels
            .iter()
            .map(|(id, _)| Subscription::new(*id as u32 + 100, *id)),
    );
    ws.send(Message::Text(sub.to_string().into())).unwrap();
}

/// A hostile client: connects, subscribes to every channel and never reads again. `None`
/// when it was refused (with the close frame).
pub fn stalled_client(addr: &str) -> Result<Socket, Option<CloseFrame>> {
    match connect(addr) {
        Connected::Served(mut ws, channels) => {
            subscribe(&mut ws, &channels);
            Ok(ws)
        }
        Connected::Refused(frame) => Err(frame),
    }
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
