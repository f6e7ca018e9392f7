//! `keepsight run --live ADDR`: the run served over the Foxglove WebSocket protocol
//! (`foxglove.websocket.v1`, through the `foxglove` crate's server) with the recording's
//! channel set and encoders ([`keepsight_mcap::Channel`], [`keepsight_mcap::encoder`]), so
//! Foxglove shows the same channels live as it shows from a `--record` file. Frames are
//! served lossless (`/camera/image`).
//!
//! The server is unauthenticated: anyone who can reach ADDR sees the run. It binds to
//! loopback unless another address is given explicitly.

use crate::error::LiveError;
use foxglove::websocket::Capability;
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use keepsight_config::Config;
use keepsight_ipc::{Credentials, Participant, RunNamespace, Subscriber, Wake, run_wait_loop};
use keepsight_mcap::Channel;
use keepsight_mcap::encoder::{Encoder, Item};
use keepsight_mcap::writer::{ChannelSink, WriteError};
use keepsight_msgs::{ControlStatus, PlantState, PoseEstimate, VelocityCommand, topics};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::ops::ControlFlow;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the live view drains its subscribers.
const POLL: Duration = Duration::from_millis(10);

/// The recording's channels, as raw Foxglove channels of one server context.
struct LiveChannels(BTreeMap<Channel, Arc<RawChannel>>);

impl ChannelSink for LiveChannels {
    fn write(
        &mut self,
        c: Channel,
        log_ns: u64,
        _publish_ns: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        if let Some(ch) = self.0.get(&c) {
            ch.log_with_meta(
                data,
                PartialMetadata {
                    log_time: Some(log_ns),
                },
            );
        }
        Ok(())
    }
}

/// A running live view.
pub struct LiveServer {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    server: Option<foxglove::WebSocketServerHandle>,
    /// The server and the channels only hold weak references to their context.
    _ctx: Arc<Context>,
}

impl LiveServer {
    /// Binds `addr`, announces the channels and starts relaying the run of `ns`.
    pub fn start(
        addr: SocketAddr,
        ns: &RunNamespace,
        credentials: Credentials,
        config: &Config,
    ) -> Result<LiveServer, LiveError> {
        let ctx = Context::new();
        let mut channels = BTreeMap::new();
        for c in Channel::set(false) {
            let spec = c.spec();
            let ch = ChannelBuilder::new(spec.topic)
                .schema(Schema::new(
                    spec.schema_name,
                    spec.schema_encoding,
                    spec.schema_data,
                ))
                .message_encoding(spec.message_encoding)
                .context(&ctx)
                .build_raw()
                .map_err(|e| LiveError::Failed(format!("--live: channel {}: {e}", spec.topic)))?;
            channels.insert(c, ch);
        }
        let server = WebSocketServer::new()
            .name("keepsight")
            .bind(addr.ip().to_string(), addr.port())
            .capabilities([Capability::Time])
            .context(&ctx)
            .start_blocking()
            .map_err(|e| LiveError::Failed(format!("--live: {addr}: {e}")))?;
        let bound = SocketAddr::new(addr.ip(), server.port());
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = crossbeam::channel::bounded(1);
        let thread = {
            let (ns, stop, mut config) = (ns.clone(), stop.clone(), config.clone());
            // The live view announces the lossless image channel, whatever the recording uses.
            config.record.frames = keepsight_config::FrameStorage::Lossless;
            std::thread::Builder::new()
                .name("live-view".into())
                .spawn(move || {
                    relay(
                        &ns,
                        credentials,
                        &config,
                        LiveChannels(channels),
                        &stop,
                        &ready_tx,
                    )
                })
                .map_err(|e| LiveError::Failed(format!("--live: cannot start its thread: {e}")))?
        };
        ready_rx
            .recv()
            .unwrap_or_else(|_| Err("the live view ended before it was ready".into()))
            .map_err(|e| LiveError::Failed(format!("--live: {e}")))?;
        tracing::info!(addr = %bound, "serving the run live (Foxglove WebSocket, unauthenticated)");
        Ok(LiveServer {
            addr: bound,
            stop,
            thread: Some(thread),
            server: Some(server),
            _ctx: ctx,
        })
    }

    /// The address the server listens on (the port the OS chose for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if let Some(s) = self.server.take() {
            drop(s.stop());
        }
    }
}

fn relay(
    ns: &RunNamespace,
    credentials: Credentials,
    config: &Config,
    mut sink: LiveChannels,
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
    let _ = run_wait_loop::<()>(&[], Some(POLL), |wake| {
        if wake != Wake::Tick || stop.load(Ordering::SeqCst) {
            return ControlFlow::Break(());
        }
        let _ = frames.drain(|f| {
            counters.queued.fetch_add(1, Ordering::AcqRel);
            items.push(Item::Frame {
                header: *f.header(),
                pixels: f.pixels().to_vec(),
            });
        });
        let _ = poses.drain(|m| items.push(Item::Pose(*m)));
        let _ = commands.drain(|m| items.push(Item::Command(*m)));
        let _ = states.drain(|m| items.push(Item::State(*m)));
        let _ = status.drain(|m| items.push(Item::Status(*m)));
        for item in items.drain(..) {
            let _ = encoder.write(&mut sink, item);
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
