//! The carrier's one door for data from the network. Every frame a peer puts on a data key
//! arrives here (one Zenoh subscriber on `keepsight/link/data/**`, frames from other
//! sessions only) and goes in only onto a channel this host imports, whole, with this run's
//! token. Anything else is rejected: counted per topic and per peer (`summary.json`'s
//! `network_samples_rejected`) and named once per topic and peer in the log.

use crate::traffic::Traffic;
use iceoryx2_link_backend::service_description::PublishSubscribeTypes;
use iceoryx2_link_backend::wire::publish_subscribe::fits;
use iceoryx2_link_carrier::PeerId;
use keepsight_config::LINKABLE_TOPICS;
use keepsight_runtime::network_rejections::NetworkRejections;
use std::collections::HashMap;
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

/// Where the data channels' keys start: `keepsight/link/data/<topic>/<kind>/<hash>/<types>`.
pub const DATA_ROOT: &str = "keepsight/link/data";
/// Frames a channel queues before it drops new ones (the relay drains it every wake).
const CHANNEL_CAPACITY: usize = 256;
/// Peers counted apart per topic; more fold into [`OTHER_PEERS`] (bounded memory whatever
/// ids a sender claims).
pub const MAX_PEERS_PER_TOPIC: usize = 16;
/// The peer label of the peers beyond [`MAX_PEERS_PER_TOPIC`].
pub const OTHER_PEERS: &str = "other-peers";
/// The topic label of a key that names no linkable topic.
pub const OTHER_TOPIC: &str = "other";
/// The peer label of a frame too short to name its sender.
pub const UNKNOWN_PEER: &str = "unknown";

/// Why a frame was not let in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// This host does not take the topic in (it publishes it, or it is not linked).
    NotImported,
    /// The frame does not fit the service's types.
    Malformed,
    /// The frame's sample does not carry this run's token.
    WrongToken,
}

impl Rejection {
    fn reason(self) -> &'static str {
        match self {
            Rejection::NotImported => "this host does not take the topic in from the network",
            Rejection::Malformed => "the frame does not fit the topic's message",
            Rejection::WrongToken => "the sample does not carry this run's token",
        }
    }
}

/// The topic label of a data key: the linked topic it names (` (event)` for its
/// notifications), or [`OTHER_TOPIC`].
pub fn topic_label(key: &str) -> String {
    let parsed = key
        .strip_prefix(DATA_ROOT)
        .and_then(|rest| rest.strip_prefix('/'))
        .and_then(|rest| {
            let mut parts = rest.rsplitn(3, '/');
            let (_types, _hash, front) = (parts.next()?, parts.next()?, parts.next()?);
            front.rsplit_once('/')
        });
    match parsed {
        Some((topic, "pubsub")) if LINKABLE_TOPICS.contains(&topic) => topic.to_owned(),
        Some((topic, "event")) if LINKABLE_TOPICS.contains(&topic) => format!("{topic} (event)"),
        _ => OTHER_TOPIC.to_owned(),
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Checks a frame (the bytes after the sender id) against the channel's types and the run's
/// token (`None`: any token, a ground station's mirror).
pub fn check_frame(
    frame: &[u8],
    types: Option<&PublishSubscribeTypes>,
    token: Option<[u64; 2]>,
) -> Result<(), Rejection> {
    let Some(types) = types else {
        return Ok(()); // an event id; the relay decodes it
    };
    let header_size = types.user_header.size;
    if frame.len() < header_size || !fits(types, header_size, frame.len() - header_size) {
        return Err(Rejection::Malformed);
    }
    let Some(expected) = token else {
        return Ok(());
    };
    // The header is keepsight's SampleOrigin: the token's two words first, little-endian.
    let word = |at: usize| {
        frame
            .get(at..at + 8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
    };
    match (word(0), word(8)) {
        (Some(a), Some(b)) if [a, b] == expected => Ok(()),
        _ => Err(Rejection::WrongToken),
    }
}

/// Rejected frames per topic and peer, bounded.
#[derive(Debug, Default)]
pub struct RejectionTable {
    counts: NetworkRejections,
}

impl RejectionTable {
    /// Counts one frame of `topic` from `peer`; returns whether it is the first of that pair
    /// (to be named in the log).
    pub fn record(&mut self, topic: &str, peer: &str) -> bool {
        let topic = if LINKABLE_TOPICS.iter().any(|t| topic.starts_with(t)) {
            topic
        } else {
            OTHER_TOPIC
        };
        let peers = self.counts.entry(topic.to_owned()).or_default();
        let peer = if peers.contains_key(peer) || peers.len() < MAX_PEERS_PER_TOPIC {
            peer
        } else {
            OTHER_PEERS
        };
        let n = peers.entry(peer.to_owned()).or_default();
        *n += 1;
        *n == 1
    }

    /// The counts so far.
    pub fn counts(&self) -> &NetworkRejections {
        &self.counts
    }
}

struct Inbound {
    label: String,
    types: Option<PublishSubscribeTypes>,
    inbox: SyncSender<Vec<u8>>,
}

/// The door: the channels this host imports, and what it turned away.
pub struct Gate {
    own: PeerId,
    token: Option<[u64; 2]>,
    imports: Mutex<HashMap<String, Inbound>>,
    rejected: Mutex<RejectionTable>,
    traffic: Traffic,
}

impl Gate {
    /// A gate of the carrier `own`, admitting samples with `token` (`None`: any).
    pub fn new(own: PeerId, token: Option<[u64; 2]>, traffic: Traffic) -> Gate {
        Gate {
            own,
            token,
            imports: Mutex::new(HashMap::new()),
            rejected: Mutex::new(RejectionTable::default()),
            traffic,
        }
    }

    /// Opens the inbox of an imported channel on `key`.
    pub fn open(
        &self,
        key: &str,
        label: &str,
        types: Option<PublishSubscribeTypes>,
    ) -> Receiver<Vec<u8>> {
        let (inbox, rx) = std::sync::mpsc::sync_channel(CHANNEL_CAPACITY);
        let inbound = Inbound {
            label: label.to_owned(),
            types,
            inbox,
        };
        self.imports
            .lock()
            .expect("not poisoned")
            .insert(key.to_owned(), inbound);
        rx
    }

    /// Closes the inbox of `key` (its frames are rejected from now on).
    pub fn close(&self, key: &str) {
        self.imports.lock().expect("not poisoned").remove(key);
    }

    /// Takes in the bytes a peer put on `key`: into the channel's inbox when admitted
    /// (returns true: wake the relay), else counted as rejected.
    pub fn admit(&self, key: &str, bytes: &[u8]) -> bool {
        let Some((sender, frame)) = bytes.split_at_checked(PeerId::LENGTH) else {
            self.reject(&topic_label(key), UNKNOWN_PEER, Rejection::Malformed);
            return false;
        };
        let peer = if sender == self.own.as_bytes() {
            // Zenoh delivers only other sessions' frames here: this one lies.
            format!("spoofing-this-host-{}", hex(sender))
        } else {
            hex(sender)
        };
        let imports = self.imports.lock().expect("not poisoned");
        let Some(inbound) = imports.get(key) else {
            drop(imports);
            self.reject(&topic_label(key), &peer, Rejection::NotImported);
            return false;
        };
        if let Err(why) = check_frame(frame, inbound.types.as_ref(), self.token) {
            let label = inbound.label.clone();
            drop(imports);
            self.reject(&label, &peer, why);
            return false;
        }
        self.traffic.received(&inbound.label, bytes.len());
        if let Err(TrySendError::Full(_)) = inbound.inbox.try_send(frame.to_vec()) {
            tracing::debug!(topic = %inbound.label, "a link channel is full; a frame was dropped");
        }
        true
    }

    fn reject(&self, topic: &str, peer: &str, why: Rejection) {
        let first = self
            .rejected
            .lock()
            .expect("not poisoned")
            .record(topic, peer);
        if first {
            tracing::warn!(
                topic,
                peer,
                reason = why.reason(),
                "rejected a sample from the network (counted per topic and peer in \
                 summary.json network_samples_rejected; named once here)"
            );
        }
    }

    /// The link's traffic counters this gate counts into.
    pub fn traffic(&self) -> Traffic {
        self.traffic.clone()
    }

    /// What was rejected so far, per topic and peer.
    pub fn rejections(&self) -> NetworkRejections {
        self.rejected.lock().expect("not poisoned").counts().clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_names_its_topic_or_other() {
        assert_eq!(
            topic_label("keepsight/link/data/control/command/pubsub/abcd/0011"),
            "control/command"
        );
        assert_eq!(
            topic_label("keepsight/link/data/plant/state/event/abcd/0011"),
            "plant/state (event)"
        );
        assert_eq!(
            topic_label("keepsight/link/data/motor/x/pubsub/ab/01"),
            OTHER_TOPIC
        );
        assert_eq!(topic_label("keepsight/link/data/short"), OTHER_TOPIC);
        assert_eq!(topic_label("somewhere/else"), OTHER_TOPIC);
    }

    #[test]
    fn the_table_is_bounded_and_names_each_pair_once() {
        let mut t = RejectionTable::default();
        assert!(t.record("control/command", "aa"));
        assert!(!t.record("control/command", "aa"));
        for i in 0..100 {
            t.record("control/command", &format!("peer{i}"));
        }
        t.record("made/up", "aa");
        let c = t.counts();
        assert_eq!(c["control/command"]["aa"], 2);
        assert_eq!(c["control/command"].len(), MAX_PEERS_PER_TOPIC + 1);
        assert_eq!(
            c["control/command"][OTHER_PEERS],
            100 - (MAX_PEERS_PER_TOPIC as u64 - 1)
        );
        assert_eq!(c[OTHER_TOPIC]["aa"], 1);
    }

    #[test]
    fn a_gate_lets_in_only_imports_and_counts_the_rest() {
        let own = PeerId::new([7; PeerId::LENGTH]);
        let gate = Gate::new(own, None, Traffic::default());
        let key = "keepsight/link/data/vision/pose/event/ab/01";
        let inbox = gate.open(key, "vision/pose (event)", None);
        let mut frame = vec![1u8; PeerId::LENGTH];
        frame.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0, 5]);
        assert!(gate.admit(key, &frame));
        assert_eq!(inbox.try_recv().unwrap().len(), 8);
        let other = "keepsight/link/data/control/command/pubsub/ab/01";
        assert!(!gate.admit(other, &frame));
        assert!(!gate.admit(other, &[0u8; 3]));
        let mut spoof = own.as_bytes().to_vec();
        spoof.push(0);
        assert!(!gate.admit(other, &spoof));
        gate.close(key);
        assert!(!gate.admit(key, &frame));
        let r = gate.rejections();
        assert_eq!(r["control/command"][&hex(&[1; 16])], 1);
        assert_eq!(r["control/command"][UNKNOWN_PEER], 1);
        assert_eq!(
            r["control/command"][&format!("spoofing-this-host-{}", hex(&[7; 16]))],
            1
        );
        assert_eq!(r["vision/pose (event)"][&hex(&[1; 16])], 1);
    }
}
