//! The link's loop: iceoryx2's [`Link`] over the tunnel and the Zenoh carrier, woken by the
//! local publishers of the linked topics (outbound) and by the carrier (inbound), with a
//! discovery pass every [`DISCOVERY_EVERY`].

use crate::carrier::{LinkPolicy, Wake, ZenohCarrier};
use crate::gate::Gate;
use crate::traffic::Traffic;
use iceoryx2::prelude::*;
use iceoryx2_link::Link;
use iceoryx2_link_tunnel::Tunnel;
use keepsight_ipc::{
    Credentials, Ipc, IpcError, LoopExit, Participant, RunNamespace, TopicListener, WaitInput,
    Wake as LoopWake, mirror_config, run_wait_loop,
};
use keepsight_msgs::topics::SMALL_MESSAGE_QOS;
use std::ops::ControlFlow;
use std::sync::Arc;
use std::sync::mpsc;
use std::time::Duration;

/// How often the link looks for services that appeared or went away, on either side.
pub const DISCOVERY_EVERY: Duration = Duration::from_millis(100);
/// The event service the carrier notifies when something arrived (never linked itself).
const WAKE_SERVICE: &str = "link/wake";

/// iceoryx2's link over the tunnel over Zenoh.
type TunnelLink = Link<Ipc, Tunnel<ZenohCarrier>>;

/// A running link of one namespace.
pub struct Pump {
    link: TunnelLink,
    topics: Vec<TopicListener>,
    wake: TopicListener,
    traffic: Traffic,
    gate: Arc<Gate>,
}

/// Why the link could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum PumpError {
    /// A port of the namespace.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The link's own iceoryx2 node.
    #[error("creating the link's node: {0}")]
    Node(String),
    /// The carrier.
    #[error(transparent)]
    Carrier(#[from] crate::carrier::CarrierError),
}

impl Pump {
    /// Links the topics of `policy` in `ns` over `session`, each the way `policy` says; `me`
    /// is the link service's participant.
    pub fn new(
        me: &Participant,
        ns: &RunNamespace,
        session: &zenoh::Session,
        policy: LinkPolicy,
    ) -> Result<Pump, PumpError> {
        let topics: Vec<String> = policy.directions.keys().cloned().collect();
        let qos = SMALL_MESSAGE_QOS;
        // Mirrors of the other side's topics are created with these defaults, so keepsight's
        // own ports open them as if they had created them.
        let config = mirror_config(ns, &qos);
        let node = NodeBuilder::new()
            .name(&"link-bridge".try_into().expect("a valid node name"))
            .config(&config)
            .create::<Ipc>()
            .map_err(|e| PumpError::Node(e.to_string()))?;
        let wake = spawn_waker(ns.clone())?;
        let traffic = Traffic::default();
        let carrier = ZenohCarrier::open(session.clone(), wake, traffic.clone(), policy)?;
        let gate = carrier.gate();
        let allowed = topics.clone();
        let link = Link::new(node, Tunnel::new(carrier, &config))
            .with_filter(move |name: &ServiceName| allowed.iter().any(|t| t == name.as_str()));
        let listeners = topics
            .iter()
            .map(|t| me.topic_listener(t, &qos))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Pump {
            link,
            topics: listeners,
            wake: me.topic_listener(WAKE_SERVICE, &qos)?,
            traffic,
            gate,
        })
    }

    /// The carrier's gate: what it rejected from the network so far.
    pub fn gate(&self) -> Arc<Gate> {
        self.gate.clone()
    }

    /// What crossed the link so far, per topic.
    pub fn traffic(&self) -> &Traffic {
        &self.traffic
    }

    /// Moves samples until a stop signal, or until `on_tick` (called every
    /// [`DISCOVERY_EVERY`], after discovery) breaks.
    pub fn run(
        &mut self,
        mut on_tick: impl FnMut(&Traffic) -> ControlFlow<()>,
    ) -> Result<LoopExit, IpcError> {
        let Pump {
            link,
            topics,
            wake,
            traffic,
            ..
        } = self;
        let mut inputs: Vec<WaitInput<'_, usize>> = topics
            .iter()
            .enumerate()
            .map(|(i, l)| WaitInput::new(i, l))
            .collect();
        inputs.push(WaitInput::new(usize::MAX, &*wake));
        link_discover(link);
        run_wait_loop(&inputs, Some(DISCOVERY_EVERY), |w| {
            match w {
                LoopWake::Tick => {
                    link_discover(link);
                    link_propagate(link);
                    return on_tick(traffic);
                }
                LoopWake::Data(_)
                | LoopWake::Deadline(_)
                | LoopWake::PublisherDied(_)
                | LoopWake::Rehearse(_) => link_propagate(link),
            }
            ControlFlow::Continue(())
        })
    }
}

/// The carrier's wake: Zenoh calls it on its own threads, and an iceoryx2 notifier must stay
/// on the thread that made it, so a thread of its own notifies [`WAKE_SERVICE`] for it (wakes
/// that come while one is pending coalesce). The thread ends with the last clone of the wake.
fn spawn_waker(ns: RunNamespace) -> Result<Wake, PumpError> {
    let (tx, rx) = mpsc::sync_channel::<()>(1);
    let (ready_tx, ready_rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("link-wake".into())
        .spawn(move || {
            let ports =
                Participant::join_with(&ns, "link-wake", Credentials::default()).and_then(|p| {
                    p.topic_notifier(WAKE_SERVICE, &SMALL_MESSAGE_QOS)
                        .map(|n| (p, n))
                });
            match ports {
                Ok((_participant, notifier)) => {
                    let _ = ready_tx.send(Ok(()));
                    while rx.recv().is_ok() {
                        let _ = notifier.notify();
                    }
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                }
            }
        })
        .map_err(|e| PumpError::Node(e.to_string()))?;
    ready_rx
        .recv()
        .map_err(|e| PumpError::Node(e.to_string()))??;
    Ok(Arc::new(move || {
        let _ = tx.try_send(());
    }))
}

fn link_discover(link: &mut TunnelLink) {
    if let Err(e) = link.discover() {
        tracing::warn!(error = %e, "link discovery failed");
    }
}

fn link_propagate(link: &mut TunnelLink) {
    if let Err(e) = link.propagate() {
        tracing::debug!(error = %e, "link propagation failed for some services");
    }
}
