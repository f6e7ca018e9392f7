//! One accepted client: `serverInfo` and `advertise`, then its subscriptions (read) and its
//! queue (written) until it leaves, is too slow, sends too many invalid messages or the run
//! ends. Every way it ends is counted; the client hears why in a close frame when it still
//! reads.

use super::Shared;
use super::hub::Hub;
use super::queue::{ClientQueue, Outgoing};
use super::report::{DropReason, LiveStats};
use super::wire;
use foxglove::websocket::ws_protocol::client::ClientMessage;
use futures_util::stream::{SplitSink, SplitStream};
use futures_util::{SinkExt, StreamExt};
use std::net::SocketAddr;
use std::time::Duration;
use tokio::net::TcpStream;
use tokio::sync::watch;
use tokio::time::timeout;
use tokio_tungstenite::WebSocketStream;
use tokio_tungstenite::tungstenite::protocol::CloseFrame;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
use tokio_tungstenite::tungstenite::{Error as WsError, Message};

/// Invalid messages after which a client is disconnected.
pub const INVALID_MESSAGES_MAX: u32 = 100;
/// Invalid messages a client gets a `status` answer for (the rest are only counted).
pub const STATUS_ANSWERS_MAX: u32 = 3;
/// How long a close frame may take to go out.
const CLOSE_TIMEOUT: Duration = Duration::from_millis(500);

type Ws = WebSocketStream<TcpStream>;

/// How a session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// The client closed or the connection broke.
    Left,
    /// The client took no data for `live.slow_client_timeout_ms`.
    Slow,
    /// The client sent too many invalid messages, or broke the WebSocket protocol.
    Invalid,
    /// The server is stopping (the run ended).
    Stopped,
}

/// Serves one accepted client until it ends; counts and logs how.
pub async fn serve(
    ws: Ws,
    peer: SocketAddr,
    queue: &ClientQueue,
    shared: &Shared,
    mut stop: watch::Receiver<bool>,
) {
    let (mut tx, mut rx) = ws.split();
    let slow = shared.limits.slow_timeout;
    let hello = async {
        tx.feed(shared.server_info.clone()).await?;
        tx.feed(shared.advertise.clone()).await?;
        tx.flush().await
    };
    let ending = match timeout(slow, hello).await {
        Err(_) => Ending::Slow,
        Ok(Err(_)) => Ending::Left,
        Ok(Ok(())) => tokio::select! {
            e = read_loop(&mut rx, queue, shared, peer) => e,
            e = write_loop(&mut tx, queue, shared) => e,
            _ = stop.wait_for(|s| *s) => Ending::Stopped,
        },
    };
    finish((&mut tx, &mut rx), ending, queue, shared, peer).await;
}

async fn read_loop(
    rx: &mut SplitStream<Ws>,
    queue: &ClientQueue,
    shared: &Shared,
    peer: SocketAddr,
) -> Ending {
    let mut invalid = 0u32;
    while let Some(msg) = rx.next().await {
        let msg = match msg {
            Ok(Message::Close(_)) => return Ending::Left,
            Ok(m @ (Message::Text(_) | Message::Binary(_))) => m,
            Ok(_) => continue,
            Err(WsError::ConnectionClosed | WsError::AlreadyClosed | WsError::Io(_)) => {
                return Ending::Left;
            }
            Err(e) => {
                LiveStats::add(&shared.stats.client_errors, 1);
                shared.log.warn(format_args!("client {peer}: {e}"));
                return Ending::Invalid;
            }
        };
        let Err(reason) = handle(&msg, queue, &shared.hub) else {
            continue;
        };
        invalid += 1;
        LiveStats::add(&shared.stats.client_errors, 1);
        shared.log.warn(format_args!("client {peer}: {reason}"));
        if invalid <= STATUS_ANSWERS_MAX {
            shared.stats.dropped(
                DropReason::QueueFull,
                queue.push(Outgoing::Text(wire::status_error(&reason))),
            );
            queue.wake();
        }
        if invalid >= INVALID_MESSAGES_MAX {
            return Ending::Invalid;
        }
    }
    Ending::Left
}

/// Applies one client message: subscriptions change; anything else is refused (the reason).
pub fn handle(msg: &Message, queue: &ClientQueue, hub: &Hub) -> Result<(), String> {
    match ClientMessage::try_from(msg) {
        Ok(ClientMessage::Subscribe(s)) => {
            let mut first_error = Ok(());
            for sub in s.subscriptions {
                let r = if hub.has_channel(sub.channel_id) {
                    queue.subscribe(sub.id, sub.channel_id)
                } else {
                    Err(format!("subscribe: no channel {}", sub.channel_id))
                };
                first_error = first_error.and(r);
            }
            first_error
        }
        Ok(ClientMessage::Unsubscribe(u)) => u
            .subscription_ids
            .into_iter()
            .map(|id| queue.unsubscribe(id))
            .fold(Ok(()), Result::and),
        Ok(other) => Err(format!(
            "{}: not supported (this server only serves subscriptions)",
            op_name(&other)
        )),
        Err(e) => Err(format!("invalid message: {e}")),
    }
}

fn op_name(m: &ClientMessage<'_>) -> &'static str {
    match m {
        ClientMessage::Subscribe(_) => "subscribe",
        ClientMessage::Unsubscribe(_) => "unsubscribe",
        ClientMessage::Advertise(_) => "advertise",
        ClientMessage::Unadvertise(_) => "unadvertise",
        ClientMessage::MessageData(_) => "client message data",
        ClientMessage::GetParameters(_) => "getParameters",
        ClientMessage::SetParameters(_) => "setParameters",
        ClientMessage::SubscribeParameterUpdates(_) => "subscribeParameterUpdates",
        ClientMessage::UnsubscribeParameterUpdates(_) => "unsubscribeParameterUpdates",
        ClientMessage::ServiceCallRequest(_) => "service call",
        ClientMessage::SubscribeConnectionGraph => "subscribeConnectionGraph",
        ClientMessage::UnsubscribeConnectionGraph => "unsubscribeConnectionGraph",
        ClientMessage::FetchAsset(_) => "fetchAsset",
        _ => "this operation",
    }
}

/// Sends the queue, a batch at a time; a client that takes nothing for the slow timeout
/// (its socket full) ends as [`Ending::Slow`].
async fn write_loop(
    tx: &mut SplitSink<Ws, Message>,
    queue: &ClientQueue,
    shared: &Shared,
) -> Ending {
    let slow = shared.limits.slow_timeout;
    loop {
        let mut next = Some(queue.next().await);
        while let Some(item) = next {
            let data = matches!(item, Outgoing::Data { .. });
            for frame in wire::frames(item) {
                match timeout(slow, tx.feed(frame)).await {
                    Err(_) => return Ending::Slow,
                    Ok(Err(_)) => return Ending::Left,
                    Ok(Ok(())) => {}
                }
            }
            if data {
                LiveStats::add(&shared.stats.messages_sent, 1);
            }
            next = queue.pop();
        }
        match timeout(slow, tx.flush()).await {
            Err(_) => return Ending::Slow,
            Ok(Err(_)) => return Ending::Left,
            Ok(Ok(())) => {}
        }
    }
}

async fn finish(
    (tx, rx): (&mut SplitSink<Ws, Message>, &mut SplitStream<Ws>),
    ending: Ending,
    queue: &ClientQueue,
    shared: &Shared,
    peer: SocketAddr,
) {
    // The status answers of a client disconnected for invalid messages go out before the
    // close frame: the read loop can reach the limit before the write loop has sent them.
    let statuses = match ending {
        Ending::Invalid => queue.take_texts(),
        _ => Vec::new(),
    };
    let discarded = queue.close();
    let stats = &shared.stats;
    let (code, reason) = match ending {
        Ending::Left => {
            shared.log.info(format_args!("client {peer} left"));
            return;
        }
        Ending::Slow => {
            LiveStats::add(&stats.clients_disconnected_slow, 1);
            stats.dropped(DropReason::SlowClient, discarded);
            let ms = shared.limits.slow_timeout.as_millis();
            shared.log.warn(format_args!(
                "client {peer} disconnected: it took no data for {ms} ms \
                 (live.slow_client_timeout_ms); {discarded} queued messages dropped"
            ));
            (
                CloseCode::Policy,
                format!("too slow: took no data for {ms} ms"),
            )
        }
        Ending::Invalid => {
            LiveStats::add(&stats.clients_disconnected_invalid, 1);
            stats.dropped(DropReason::InvalidClient, discarded);
            shared.log.warn(format_args!(
                "client {peer} disconnected for invalid messages"
            ));
            (CloseCode::Policy, "too many invalid messages".to_owned())
        }
        Ending::Stopped => (CloseCode::Away, "the run ended".to_owned()),
    };
    let close = Message::Close(Some(CloseFrame {
        code,
        reason: reason.into(),
    }));
    // The close handshake: the client's answer is awaited (what it still sends is read and
    // ignored), so the connection does not end with unread data and a reset that could cost
    // the client the close frame.
    let _ = timeout(CLOSE_TIMEOUT, async {
        for status in statuses {
            if tx.feed(Message::Text(status.into())).await.is_err() {
                return;
            }
        }
        if tx.send(close).await.is_ok() {
            while let Some(Ok(m)) = rx.next().await {
                if m.is_close() {
                    break;
                }
            }
        }
    })
    .await;
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::websocket::ws_protocol::JsonMessage;
    use foxglove::websocket::ws_protocol::client::{Subscribe, Subscription, Unsubscribe};
    use keepsight_mcap::Channel;

    fn text(s: String) -> Message {
        Message::Text(s.into())
    }

    #[test]
    fn subscriptions_built_by_foxglove_are_applied_and_bad_ones_named() {
        let hub = Hub::new([Channel::Image, Channel::PosePlant]);
        let q = ClientQueue::new(8, 1 << 20);
        let sub = Subscribe::new([Subscription::new(10, 1), Subscription::new(11, 2)]);
        handle(&text(sub.to_string()), &q, &hub).unwrap();
        assert_eq!((q.subscription(1), q.subscription(2)), (Some(10), Some(11)));
        let unknown = Subscribe::new([Subscription::new(12, 99)]);
        let e = handle(&text(unknown.to_string()), &q, &hub).unwrap_err();
        assert!(e.contains("no channel 99"), "{e}");
        handle(&text(Unsubscribe::new([10]).to_string()), &q, &hub).unwrap();
        assert_eq!(q.subscription(1), None);
    }

    #[test]
    fn garbage_and_unsupported_operations_are_refused_with_a_reason() {
        let hub = Hub::new([Channel::Image]);
        let q = ClientQueue::new(8, 1 << 20);
        for (m, expect) in [
            (text("not json".into()), "invalid message"),
            (text(r#"{"op":"nonsense"}"#.into()), "invalid message"),
            (Message::Binary(vec![0xff, 1, 2].into()), "invalid message"),
            (
                text(r#"{"op":"getParameters","parameterNames":[]}"#.into()),
                "getParameters: not supported",
            ),
        ] {
            let e = handle(&m, &q, &hub).unwrap_err();
            assert!(e.contains(expect), "{e}");
        }
    }
}
