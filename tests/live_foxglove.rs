//! `keepsight run --live ADDR`: a WebSocket client connects to a live realtime run the way
//! Foxglove does (offering `foxglove.websocket.v1` and its successor `foxglove.sdk.v1`; the
//! `foxglove` crate's server negotiates the latter), sees the recording's channel set
//! advertised, subscribes to the image and a pose channel and decodes one message of each.

use foxglove::Decode;
use keepsight_e2e::Sandbox;
use serde_json::{Value, json};
use std::process::Stdio;
use std::time::{Duration, Instant};
use tungstenite::Message;
use tungstenite::client::IntoClientRequest;

#[test]
fn a_foxglove_client_receives_the_image_and_a_pose_live() {
    let sb = Sandbox::new();
    let mut run = sb
        .keepsight()
        .args(["run", "configs/paper.toml", "--out"])
        .arg(sb.out.path().join("live"))
        .args([
            "--set",
            "scenario.timing=\"realtime\"",
            "--set",
            "supervisor.progress=false",
        ])
        .args(["--live", "127.0.0.1:0"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The bound address (the OS picked the port) is in the run-info, as `ls` shows it.
    let deadline = Instant::now() + Duration::from_secs(60);
    let addr = loop {
        let out = sb.keepsight().args(["ls", "--json"]).output().unwrap();
        let ls: Value = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
        if let Some(a) = ls["runs"][0]["live_addr"].as_str() {
            break a.to_owned();
        }
        assert!(Instant::now() < deadline, "no live run with --live: {ls}");
        assert!(run.try_wait().unwrap().is_none(), "the run ended");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(
        addr.starts_with("127.0.0.1:") && !addr.ends_with(":0"),
        "{addr}"
    );

    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1, foxglove.sdk.v1".parse().unwrap(),
    );
    let (mut ws, resp) = tungstenite::connect(req).unwrap();
    assert_eq!(resp.headers()["Sec-WebSocket-Protocol"], "foxglove.sdk.v1");

    // serverInfo, then the advertised channels: the recording's set.
    let mut channels: Vec<Value> = Vec::new();
    while !channels.iter().any(|c| c["topic"] == "/camera/image") {
        if let Message::Text(t) = ws.read().unwrap() {
            let v: Value = serde_json::from_str(&t).unwrap();
            if v["op"] == "advertise" {
                channels.extend(v["channels"].as_array().unwrap().iter().cloned());
            }
        }
    }
    let expected = keepsight_mcap::Channel::set(false);
    for c in &expected {
        let spec = c.spec();
        let ad = channels
            .iter()
            .find(|a| a["topic"] == spec.topic)
            .unwrap_or_else(|| panic!("{} not advertised", spec.topic));
        assert_eq!(ad["schemaName"], spec.schema_name.as_str());
        assert_eq!(ad["encoding"], spec.message_encoding.as_str());
    }
    assert_eq!(
        channels.len(),
        expected.len(),
        "the same channels as the recording"
    );
    let id = |topic: &str| channels.iter().find(|c| c["topic"] == topic).unwrap()["id"].clone();
    let sub = json!({"op": "subscribe", "subscriptions": [
        {"id": 1, "channelId": id("/camera/image")},
        {"id": 2, "channelId": id("/robot/pose/plant")},
    ]});
    ws.send(Message::Text(sub.to_string().into())).unwrap();

    let (mut image, mut pose) = (None, None);
    let deadline = Instant::now() + Duration::from_secs(20);
    while image.is_none() || pose.is_none() {
        assert!(Instant::now() < deadline, "no image and pose within 20 s");
        let Message::Binary(b) = ws.read().unwrap() else {
            continue;
        };
        // The server also sends time messages (opcode 2, it has the `time` capability).
        if b[0] == 2 {
            continue;
        }
        // MessageData: opcode 1, subscription id (u32 LE), log time (u64 LE), payload.
        assert_eq!(b[0], 1);
        let sub_id = u32::from_le_bytes(b[1..5].try_into().unwrap());
        let payload = &b[13..];
        match sub_id {
            1 => image = Some(foxglove::messages::RawImage::decode(payload).unwrap()),
            2 => pose = Some(foxglove::messages::PoseInFrame::decode(payload).unwrap()),
            other => panic!("unknown subscription {other}"),
        }
    }
    let image = image.unwrap();
    assert_eq!(
        (image.width, image.height, image.encoding.as_str()),
        (640, 480, "mono8")
    );
    assert_eq!(image.data.len(), 640 * 480);
    let pose = pose.unwrap();
    assert_eq!(pose.frame_id, "world");
    let p = pose.pose.unwrap().position.unwrap();
    assert!(
        p.x.is_finite() && p.y.is_finite() && (p.x, p.y) != (0.0, 0.0),
        "{p:?}"
    );
    drop(ws);

    // SAFETY: kill of the run this test started.
    unsafe { libc::kill(run.id() as i32, libc::SIGINT) };
    assert_eq!(run.wait().unwrap().code(), Some(130));
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}
