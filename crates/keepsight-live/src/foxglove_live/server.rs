//! The accept loop on its own thread (one tokio current-thread runtime for every client):
//! a bounded number of pending handshakes, each within [`HANDSHAKE_TIMEOUT`]; a client beyond
//! `live.max_clients` completes the handshake and is refused with a close frame that names
//! the limit.

use super::queue::{ClientQueue, QUEUE_BYTES_MAX};
use super::report::LiveStats;
use super::{Shared, session, wire};
use futures_util::StreamExt;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio::task::JoinSet;
use tokio::time::timeout;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{HeaderValue, StatusCode};
use tokio_tungstenite::tungstenite::protocol::CloseFrame;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;

/// A connection must complete its WebSocket handshake within this.
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// Connections in their handshake at once; more are closed at once (counted as refused).
pub const PENDING_HANDSHAKES_MAX: usize = 64;
/// The kernel's send buffer per client (it holds what a client did not read yet).
pub const SEND_BUFFER_BYTES: usize = 256 << 10;
/// How long a refused client has to read its close frame.
const REFUSE_TIMEOUT: Duration = Duration::from_secs(1);
/// How long clients have to hear "the run ended" when the server stops.
const STOP_TIMEOUT: Duration = Duration::from_secs(2);

/// Runs the server on `listener` until `stop` turns true.
pub fn run(listener: std::net::TcpListener, shared: Arc<Shared>, stop: watch::Receiver<bool>) {
    let rt = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            tracing::error!("live: cannot start the server's runtime: {e}");
            return;
        }
    };
    rt.block_on(accept_loop(listener, shared, stop));
}

async fn accept_loop(
    listener: std::net::TcpListener,
    shared: Arc<Shared>,
    stop: watch::Receiver<bool>,
) {
    let mut stopped = stop.clone();
    let listener = match TcpListener::from_std(listener) {
        Ok(l) => l,
        Err(e) => {
            tracing::error!("live: cannot listen: {e}");
            return;
        }
    };
    let pending = Arc::new(AtomicUsize::new(0));
    let mut tasks = JoinSet::new();
    loop {
        tokio::select! {
            _ = stopped.wait_for(|s| *s) => break,
            accepted = listener.accept() => match accepted {
                Ok((stream, peer)) => {
                    while tasks.try_join_next().is_some() {}
                    if pending.load(Ordering::Relaxed) >= PENDING_HANDSHAKES_MAX {
                        LiveStats::add(&shared.stats.clients_refused, 1);
                        shared.log.warn(format_args!(
                            "refused {peer}: {PENDING_HANDSHAKES_MAX} handshakes pending"
                        ));
                        continue;
                    }
                    pending.fetch_add(1, Ordering::Relaxed);
                    let c = Connection { peer, shared: shared.clone(), pending: pending.clone() };
                    tasks.spawn(c.serve(stream, stop.clone()));
                }
                Err(e) => {
                    shared.log.warn(format_args!("accept failed: {e}"));
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        }
    }
    drop(listener);
    let _ = timeout(STOP_TIMEOUT, async {
        while tasks.join_next().await.is_some() {}
    })
    .await;
    tasks.abort_all();
    shared.log.finish();
}

struct Connection {
    peer: SocketAddr,
    shared: Arc<Shared>,
    pending: Arc<AtomicUsize>,
}

impl Connection {
    async fn serve(self, stream: TcpStream, stop: watch::Receiver<bool>) {
        let Connection {
            peer,
            shared,
            pending,
        } = self;
        let _ = stream.set_nodelay(true);
        let _ = socket2::SockRef::from(&stream).set_send_buffer_size(SEND_BUFFER_BYTES);
        let handshake = tokio_tungstenite::accept_hdr_async_with_config(
            stream,
            negotiate,
            Some(wire::ws_config()),
        );
        let ws = timeout(HANDSHAKE_TIMEOUT, handshake).await;
        pending.fetch_sub(1, Ordering::Relaxed);
        let ws = match ws {
            Ok(Ok(ws)) => ws,
            failed => {
                LiveStats::add(&shared.stats.handshakes_failed, 1);
                let why = match failed {
                    Ok(Err(e)) => e.to_string(),
                    _ => format!("none within {} s", HANDSHAKE_TIMEOUT.as_secs()),
                };
                shared.log.warn(format_args!(
                    "connection from {peer}: no WebSocket handshake: {why}"
                ));
                return;
            }
        };
        let limits = &shared.limits;
        let make = || ClientQueue::new(limits.queue_messages, QUEUE_BYTES_MAX);
        let Some((queue, n)) = shared.hub.admit(limits.max_clients, make) else {
            refuse(ws, peer, &shared).await;
            return;
        };
        LiveStats::add(&shared.stats.clients_accepted, 1);
        shared.log.info(format_args!(
            "client {peer} connected ({n} of live.max_clients = {})",
            limits.max_clients
        ));
        session::serve(ws, peer, &queue, &shared, stop).await;
        shared.hub.remove(&queue);
    }
}

/// Answers the handshake with the subprotocol this server speaks, or 400 naming them.
#[allow(clippy::result_large_err)] // the signature tungstenite's callback has
fn negotiate(req: &Request, mut res: Response) -> Result<Response, ErrorResponse> {
    let offered = req
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .flat_map(|h| h.to_str().unwrap_or_default().split(','));
    match wire::select_subprotocol(offered) {
        Some(p) => {
            res.headers_mut()
                .insert("sec-websocket-protocol", HeaderValue::from_static(p));
            Ok(res)
        }
        None => {
            let mut e = ErrorResponse::new(Some(format!(
                "expected a Sec-WebSocket-Protocol of {}",
                wire::SUBPROTOCOLS.join(" or ")
            )));
            *e.status_mut() = StatusCode::BAD_REQUEST;
            Err(e)
        }
    }
}

/// Refuses a client over `live.max_clients`: a close frame (1013, try again later) that
/// names the limit, then the connection ends.
async fn refuse(
    mut ws: tokio_tungstenite::WebSocketStream<TcpStream>,
    peer: SocketAddr,
    shared: &Shared,
) {
    LiveStats::add(&shared.stats.clients_refused, 1);
    let max = shared.limits.max_clients;
    shared.log.warn(format_args!(
        "refused client {peer}: {max} clients connected (live.max_clients)"
    ));
    let frame = CloseFrame {
        code: CloseCode::Again,
        reason: format!("keepsight: {max} clients connected, the limit (live.max_clients)").into(),
    };
    let _ = timeout(REFUSE_TIMEOUT, async {
        if ws.close(Some(frame)).await.is_ok() {
            while let Some(Ok(_)) = ws.next().await {}
        }
    })
    .await;
}
