//! `keepsight run --live ADDR`: the run served over the Foxglove WebSocket protocol
//! (<https://github.com/foxglove/ws-protocol>; every message encoded and parsed by the
//! `foxglove` crate's protocol types, [`wire`]) with the recording's channel set and
//! encoders ([`keepsight_mcap::Channel`], [`keepsight_mcap::encoder`]), so Foxglove shows
//! the same channels live as it shows from a `--record` file. Frames are served lossless
//! (`/camera/image`).
//!
//! The server is unauthenticated: anyone who can reach ADDR sees the run. It binds to
//! loopback unless another address is given explicitly, and warns when it is not loopback.
//! Whatever clients do, it is bounded (docs/live.md): `live.max_clients` clients, each with
//! a queue of `live.queue_messages` messages (the oldest dropped and counted when full), a
//! client that takes no data for `live.slow_client_timeout_ms` disconnected, invalid client
//! messages answered a few times and counted, their log lines rate-limited
//! ([`client_log`]); [`LiveReport`] is what summary.json `live` states.

mod client_log;
mod hub;
mod queue;
mod report;
mod server;
mod session;
mod wire;

pub use report::{DropReason, LiveReport};

use crate::error::LiveError;
use client_log::ClientLog;
use hub::Hub;
use keepsight_config::Config;
use keepsight_ipc::{Credentials, Participant, RunNamespace, Subscriber, Wake, run_wait_loop};
use keepsight_mcap::Channel;
use keepsight_mcap::encoder::{Encoder, Item};
use keepsight_mcap::writer::{ChannelSink, WriteError};
use keepsight_msgs::{ControlStatus, PlantState, PoseEstimate, VelocityCommand, topics};
use queue::Outgoing;
use report::{LiveStats, ServerFacts};
use std::net::SocketAddr;
use std::ops::ControlFlow;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;
use tokio_tungstenite::tungstenite::Message;

/// How often the live view drains its subscribers.
const POLL: Duration = Duration::from_millis(10);

/// The configured limits.
#[derive(Debug, Clone)]
struct Limits {
    max_clients: usize,
    queue_messages: usize,
    slow_timeout: Duration,
}

/// What the relay thread and the server thread share.
struct Shared {
    hub: Hub,
    stats: LiveStats,
    log: ClientLog,
    limits: Limits,
    server_info: Message,
    advertise: Message,
}

/// The relay's sink: each channel message into the queues of the clients subscribed to it.
struct HubSink<'a> {
    shared: &'a Shared,
    newest_ns: u64,
}

impl ChannelSink for HubSink<'_> {
    fn write(
        &mut self,
        c: Channel,
        log_ns: u64,
        _publish_ns: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        let dropped = self.shared.hub.publish(c, log_ns, data);
        self.shared.stats.dropped(DropReason::QueueFull, dropped);
        self.newest_ns = self.newest_ns.max(log_ns);
        Ok(())
    }
}

/// A running live view.
pub struct LiveServer {
    facts: ServerFacts,
    bound: SocketAddr,
    shared: Arc<Shared>,
    stop_relay: Arc<AtomicBool>,
    stop_server: tokio::sync::watch::Sender<bool>,
    relay: Option<JoinHandle<()>>,
    server: Option<JoinHandle<()>>,
}

impl LiveServer {
    /// Binds `addr` (warning when it is not loopback), announces the channels and starts
    /// relaying the run of `ns` under the limits of `config.live`.
    pub fn start(
        addr: SocketAddr,
        ns: &RunNamespace,
        credentials: Credentials,
        config: &Config,
    ) -> Result<LiveServer, LiveError> {
        let failed = |what: &str, e: &dyn std::fmt::Display| {
            LiveError::Failed(format!("--live: {addr}: {what}: {e}"))
        };
        let listener =
            std::net::TcpListener::bind(addr).map_err(|e| failed("cannot listen", &e))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| failed("cannot listen", &e))?;
        let bound = listener
            .local_addr()
            .map_err(|e| failed("cannot listen", &e))?;
        warn_if_exposed(bound);
        let shared = Arc::new(shared_state(config, ns.run_id())?);
        let stop_relay = Arc::new(AtomicBool::new(false));
        let relay = start_relay(ns, credentials, config, &shared, &stop_relay)?;
        let (stop_server, stop_rx) = tokio::sync::watch::channel(false);
        let server = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("live-server".into())
                .spawn(move || server::run(listener, shared, stop_rx))
                .map_err(|e| failed("cannot start its thread", &e))?
        };
        tracing::info!(
            addr = %bound,
            max_clients = config.live.max_clients,
            "serving the run live (Foxglove WebSocket, unauthenticated)"
        );
        Ok(LiveServer {
            facts: ServerFacts {
                addr: bound.to_string(),
                loopback: bound.ip().is_loopback(),
                max_clients: config.live.max_clients,
                queue_messages: config.live.queue_messages,
            },
            bound,
            shared,
            stop_relay,
            stop_server,
            relay: Some(relay),
            server: Some(server),
        })
    }

    /// The address the server listens on (the port the OS chose for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.bound
    }

    /// The counters so far.
    pub fn report(&self) -> LiveReport {
        let lines = self.shared.log.lines_logged();
        self.shared.stats.report(self.facts.clone(), lines)
    }

    /// Stops relaying, tells every client the run ended, and returns the final counters.
    pub fn stop(mut self) -> LiveReport {
        self.shutdown();
        self.report()
    }

    fn shutdown(&mut self) {
        self.stop_relay.store(true, Ordering::SeqCst);
        if let Some(t) = self.relay.take() {
            let _ = t.join();
        }
        let _ = self.stop_server.send(true);
        if let Some(t) = self.server.take() {
            let _ = t.join();
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// One line on stderr when the server is reachable beyond this host.
fn warn_if_exposed(bound: SocketAddr) {
    if !bound.ip().is_loopback() {
        tracing::warn!(
            "--live {bound} is not a loopback address: anyone who can reach it on the network \
             sees the whole run (the server is unauthenticated); use 127.0.0.1:PORT unless \
             the network is trusted"
        );
    }
}

fn shared_state(config: &Config, run_id: &str) -> Result<Shared, LiveError> {
    let hub = Hub::new(Channel::set(false));
    let advertise =
        wire::advertise(hub.channels()).map_err(|e| LiveError::Failed(format!("--live: {e}")))?;
    Ok(Shared {
        hub,
        stats: LiveStats::default(),
        log: ClientLog::default(),
        limits: Limits {
            max_clients: config.live.max_clients as usize,
            queue_messages: config.live.queue_messages as usize,
            slow_timeout: Duration::from_millis(u64::from(config.live.slow_client_timeout_ms)),
        },
        server_info: wire::server_info(run_id),
        advertise,
    })
}

fn start_relay(
    ns: &RunNamespace,
    credentials: Credentials,
    config: &Config,
    shared: &Arc<Shared>,
    stop: &Arc<AtomicBool>,
) -> Result<JoinHandle<()>, LiveError> {
    let (ready_tx, ready_rx) = crossbeam::channel::bounded(1);
    let (ns, stop, shared, mut config) = (ns.clone(), stop.clone(), shared.clone(), config.clone());
    // The live view announces the lossless image channel, whatever the recording uses.
    config.record.frames = keepsight_config::FrameStorage::Lossless;
    let thread = std::thread::Builder::new()
        .name("live-view".into())
        .spawn(move || relay(&ns, credentials, &config, &shared, &stop, &ready_tx))
        .map_err(|e| LiveError::Failed(format!("--live: cannot start its thread: {e}")))?;
    ready_rx
        .recv()
        .unwrap_or_else(|_| Err("the live view ended before it was ready".into()))
        .map_err(|e| LiveError::Failed(format!("--live: {e}")))?;
    Ok(thread)
}

fn relay(
    ns: &RunNamespace,
    credentials: Credentials,
    config: &Config,
    shared: &Shared,
    stop: &AtomicBool,
    ready: &crossbeam::channel::Sender<Result<(), String>>,
) {
    let opened = (|| {
        let me = Participant::join_with(ns, "live-view", credentials)?;
        let frames = me.frame_subscriber(topics::CAMERA_FRAME)?;
        let poses: Subscriber<PoseEstimate> = me.subscriber(topics::VISION_POSE)?;
        let commands: Subscriber<VelocityCommand> = me.subscriber(topics::CONTROL_COMMAND)?;
        let states: Subscriber<PlantState> = me.subscriber(topics::PLANT_STATE)?;
        let status: Subscriber<ControlStatus> = me.subscriber(topics::CONTROL_STATUS)?;
        Ok::<_, keepsight_ipc::IpcError>((me, frames, poses, commands, states, status))
    })();
    let (_me, frames, poses, commands, states, status) = match opened {
        Ok(ports) => {
            let _ = ready.send(Ok(()));
            ports
        }
        Err(e) => {
            let _ = ready.send(Err(e.to_string()));
            return;
        }
    };
    let counters = Arc::new(keepsight_mcap::take::FrameCounters::default());
    let mut encoder = Encoder::new(config, counters.clone());
    let mut items = Vec::new();
    let mut sink = HubSink {
        shared,
        newest_ns: 0,
    };
    let _ = run_wait_loop::<()>(&[], Some(POLL), |wake| {
        if wake != Wake::Tick || stop.load(Ordering::SeqCst) {
            return ControlFlow::Break(());
        }
        // Nobody connected: the samples are taken (and dropped) without copying a frame.
        let serving = shared.hub.client_count() > 0;
        let _ = frames.drain(|f| {
            if serving {
                counters.queued.fetch_add(1, Ordering::AcqRel);
                items.push(Item::Frame {
                    header: *f.header(),
                    pixels: f.pixels().to_vec(),
                });
            }
        });
        let _ = poses.drain(|m| items.push(Item::Pose(*m)));
        let _ = commands.drain(|m| items.push(Item::Command(*m)));
        let _ = states.drain(|m| items.push(Item::State(*m)));
        let _ = status.drain(|m| items.push(Item::Status(*m)));
        let before_ns = sink.newest_ns;
        for item in items.drain(..) {
            let _ = encoder.write(&mut sink, item);
        }
        if serving && sink.newest_ns > before_ns {
            let dropped = shared.hub.broadcast(&Outgoing::Time(sink.newest_ns));
            shared.stats.dropped(DropReason::QueueFull, dropped);
            shared.hub.wake_all();
        }
        ControlFlow::Continue(())
    });
}

/// Parses `--live ADDR`: `IP:PORT`, or a bare `PORT` for loopback (`127.0.0.1:PORT`). Any
/// other interface must be written out, which is what makes it explicit.
pub fn parse_addr(text: &str) -> Result<SocketAddr, LiveError> {
    if let Ok(port) = text.parse::<u16>() {
        return Ok(SocketAddr::from(([127, 0, 0, 1], port)));
    }
    text.parse().map_err(|_| {
        LiveError::BadInput(format!(
            "--live: {text}: expected IP:PORT, e.g. 127.0.0.1:8765 (loopback); the server is unauthenticated"
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bare_port_is_loopback_and_other_addresses_are_explicit() {
        assert_eq!(parse_addr("8765").unwrap().to_string(), "127.0.0.1:8765");
        assert_eq!(
            parse_addr("0.0.0.0:9000").unwrap().to_string(),
            "0.0.0.0:9000"
        );
        assert!(matches!(
            parse_addr("localhost"),
            Err(LiveError::BadInput(_))
        ));
    }
}
