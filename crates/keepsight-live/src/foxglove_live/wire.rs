//! The Foxglove WebSocket protocol (<https://github.com/foxglove/ws-protocol>, spec.md) as
//! this server speaks it. Every message is encoded by the `foxglove` crate's own protocol
//! types (`foxglove::websocket::ws_protocol`), and every client message parsed by it; this
//! module only picks them and cuts large messages into WebSocket fragments, so a client
//! that stops reading holds at most one fragment of the server's memory in its write
//! buffer, not a whole frame.

use super::queue::Outgoing;
use foxglove::websocket::ws_protocol::server::server_info::Capability;
use foxglove::websocket::ws_protocol::server::{
    Advertise, Channel as AdvertisedChannel, MessageData, ServerInfo, Status, Time,
};
use foxglove::websocket::ws_protocol::{BinaryMessage, JsonMessage, schema::Schema};
use keepsight_mcap::Channel;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::tungstenite::protocol::frame::Frame;
use tokio_tungstenite::tungstenite::protocol::frame::coding::{Data, OpCode};

/// The subprotocols served, preferred first: `foxglove.sdk.v1` (what the `foxglove` crate's
/// own server negotiates) and the ws-protocol spec's `foxglove.websocket.v1`; both carry the
/// same messages.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// Largest WebSocket frame the server sends; larger messages are fragmented.
pub const FRAGMENT_BYTES: usize = 32 << 10;

/// Largest message (and frame) a client may send: subscribe lists are a few hundred bytes.
pub const CLIENT_MESSAGE_BYTES_MAX: usize = 64 << 10;

/// The server's name in `serverInfo`.
pub const SERVER_NAME: &str = "keepsight";

/// The connection settings: small read buffers, bounded client messages, writes buffered
/// up to one fragment.
pub fn ws_config() -> WebSocketConfig {
    WebSocketConfig::default()
        .read_buffer_size(4 << 10)
        .write_buffer_size(16 << 10)
        .max_message_size(Some(CLIENT_MESSAGE_BYTES_MAX))
        .max_frame_size(Some(CLIENT_MESSAGE_BYTES_MAX))
}

/// The subprotocol to answer a client offering `offered` (the comma-separated values of its
/// `Sec-WebSocket-Protocol` headers), if it offered one this server speaks.
pub fn select_subprotocol<'a>(offered: impl IntoIterator<Item = &'a str>) -> Option<&'static str> {
    let offered: Vec<&str> = offered.into_iter().map(str::trim).collect();
    SUBPROTOCOLS.into_iter().find(|p| offered.contains(p))
}

/// `serverInfo`: the name, the time capability (the server sends time messages), the session.
pub fn server_info(session_id: &str) -> Message {
    let info = ServerInfo::new(SERVER_NAME)
        .with_capabilities([Capability::Time])
        .with_session_id(session_id);
    Message::Text(info.to_string().into())
}

/// `advertise` for `channels` (id, channel), schemas inline.
pub fn advertise(channels: &[(u64, Channel)]) -> Result<Message, String> {
    let specs: Vec<_> = channels.iter().map(|(id, c)| (*id, c.spec())).collect();
    let advertised = specs
        .iter()
        .map(|(id, spec)| {
            AdvertisedChannel::builder(*id, spec.topic, spec.message_encoding.as_str())
                .with_schema(Schema::new(
                    spec.schema_name.as_str(),
                    spec.schema_encoding.as_str(),
                    spec.schema_data.as_ref(),
                ))
                .build()
                .map_err(|e| format!("channel {}: {e}", spec.topic))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Message::Text(Advertise::new(advertised).to_string().into()))
}

/// A `status` message at level error, as JSON text.
pub fn status_error(text: &str) -> String {
    Status::error(text).to_string()
}

/// The WebSocket frames that carry `item`: one for small messages, a header fragment and
/// continuation fragments of at most [`FRAGMENT_BYTES`] (slices of the shared payload, not
/// copies) for large ones.
pub fn frames(item: Outgoing) -> Vec<Message> {
    match item {
        Outgoing::Time(t) => vec![Message::Binary(Time::new(t).to_bytes().into())],
        Outgoing::Text(t) => vec![Message::Text(t.into())],
        Outgoing::Data {
            sub_id,
            log_ns,
            payload,
        } => {
            if payload.len() <= FRAGMENT_BYTES {
                let m = MessageData::new(sub_id, log_ns, payload.as_ref());
                return vec![Message::Binary(m.to_bytes().into())];
            }
            let header = MessageData::new(sub_id, log_ns, &[][..]).to_bytes();
            let mut out = vec![Message::Frame(Frame::message(
                header,
                OpCode::Data(Data::Binary),
                false,
            ))];
            let mut at = 0;
            while at < payload.len() {
                let end = (at + FRAGMENT_BYTES).min(payload.len());
                let last = end == payload.len();
                out.push(Message::Frame(Frame::message(
                    payload.slice(at..end),
                    OpCode::Data(Data::Continue),
                    last,
                )));
                at = end;
            }
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bytes::Bytes;
    use foxglove::websocket::ws_protocol::server::ServerMessage;

    #[test]
    fn the_spec_subprotocol_and_the_sdk_one_are_served() {
        assert_eq!(
            select_subprotocol(["foxglove.websocket.v1", " foxglove.sdk.v1"]),
            Some("foxglove.sdk.v1")
        );
        assert_eq!(
            select_subprotocol(["foxglove.websocket.v1"]),
            Some("foxglove.websocket.v1")
        );
        assert_eq!(select_subprotocol(["foxglove.sdk.v1.1", "chat"]), None);
    }

    #[test]
    fn foxglove_parses_what_the_server_sends() {
        let channels = [(1, Channel::Image), (2, Channel::PosePlant)];
        for m in [server_info("s"), advertise(&channels).unwrap()] {
            assert!(ServerMessage::try_from(&m).is_ok(), "{m:?}");
        }
        let ad = advertise(&channels).unwrap();
        let Ok(ServerMessage::Advertise(a)) = ServerMessage::try_from(&ad) else {
            panic!("advertise")
        };
        assert_eq!(a.channels[0].topic, "/camera/image");
        assert!(!a.channels[0].decode_schema().unwrap().is_empty());
        let status = Message::Text(status_error("bad").into());
        assert!(matches!(
            ServerMessage::try_from(&status),
            Ok(ServerMessage::Status(_))
        ));
    }

    #[test]
    fn a_large_message_is_fragmented_without_copying_and_reassembles() {
        let payload = Bytes::from((0..100_000u32).map(|i| i as u8).collect::<Vec<u8>>());
        let frames = frames(Outgoing::Data {
            sub_id: 7,
            log_ns: 42,
            payload: payload.clone(),
        });
        assert_eq!(frames.len(), 1 + 100_000usize.div_ceil(FRAGMENT_BYTES));
        let mut whole = Vec::new();
        for (i, m) in frames.into_iter().enumerate() {
            let Message::Frame(f) = m else { panic!() };
            assert!(f.len() <= FRAGMENT_BYTES + 14);
            if i == 1 {
                assert_eq!(f.payload().as_ptr(), payload.as_ptr(), "a slice");
            }
            whole.extend_from_slice(f.payload());
        }
        let Ok(ServerMessage::MessageData(m)) = ServerMessage::parse_binary(&whole) else {
            panic!("message data")
        };
        assert_eq!((m.subscription_id, m.log_time), (7, 42));
        assert_eq!(m.data.as_ref(), payload.as_ref());
    }
}
