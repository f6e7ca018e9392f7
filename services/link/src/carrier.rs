//! A Zenoh carrier for iceoryx2's link tunnel: how the tunnel's offers and byte channels
//! travel between hosts.
//!
//! iceoryx2 0.10 publishes one (`iceoryx2-integrations-zenoh-link-carrier`), but it asks for
//! iceoryx2's default features, whose console logger cannot be built together with the
//! `tracing` logger every keepsight process uses (iceoryx2's build stops with "Cannot enable
//! both 'console' and 'tracing' features simultaneously"). So keepsight keeps iceoryx2's
//! link and tunnel (discovery, resolution, the relays and their wire format) and supplies
//! only this carrier, on the `zenoh` crate:
//!
//! - every carrier holds a liveliness token `keepsight/link/peer/<id>`;
//! - it puts its whole offer set ([`OfferMessage`], JSON) on `keepsight/link/offers/<id>`
//!   whenever it changes, when a peer appears, and once a second;
//! - a service's frames go on `keepsight/link/data/<topic>/<pubsub|event>/<service
//!   hash>/<types checksum>`, each prefixed with the sender's id (the topic in the key lets
//!   Zenoh's access control name topics);
//! - each topic crosses one way ([`LinkPolicy`]): the carrier announces and sends the topics
//!   this host publishes, and takes in only those it imports, through the [`Gate`], which
//!   counts whatever else peers put.

use crate::gate::{DATA_ROOT, Gate};
use crate::peers::{OfferMessage, PeerTable};
use crate::traffic::Traffic;
use iceoryx2::service::service_hash::ServiceHash;
use iceoryx2_bb_elementary::generation::Generation;
use iceoryx2_link_backend::service_description::{ServiceDescriptor, ServiceTypes};
use iceoryx2_link_carrier::{Announcement, Carrier, Channel, Frame, Offer, PeerId};
use keepsight_config::LinkDirection;
use std::collections::BTreeMap;
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::Wait;
use zenoh::sample::{Locality, SampleKind};

const ROOT: &str = "keepsight/link";
/// How often a carrier repeats its offers (a peer that missed one learns them by then).
const REPEAT_OFFERS_EVERY: Duration = Duration::from_secs(1);

/// Why the carrier failed.
#[derive(Debug, thiserror::Error)]
pub enum CarrierError {
    /// A Zenoh call failed.
    #[error("zenoh: {0}")]
    Zenoh(String),
}

fn zenoh_error(e: impl std::fmt::Display) -> CarrierError {
    CarrierError::Zenoh(e.to_string())
}

/// Called (on a Zenoh thread) whenever a frame or a change of the peers' offers arrived.
pub type Wake = Arc<dyn Fn() + Send + Sync>;

fn signal(wake: &Wake) {
    wake();
}

/// The offers this carrier announces, and how to put them.
struct OwnOffers {
    session: zenoh::Session,
    key: String,
    message: Mutex<OfferMessage>,
}

impl OwnOffers {
    fn put(&self) {
        let bytes = serde_json::to_vec(&*self.message.lock().expect("not poisoned"))
            .expect("descriptors serialize");
        if let Err(e) = self.session.put(&self.key, bytes).wait() {
            tracing::warn!(error = %e, "could not put the link's offers");
        }
    }
}

/// Which way each linked topic crosses, and the token samples taken in must carry.
#[derive(Debug, Clone, Default)]
pub struct LinkPolicy {
    /// topic -> direction; a topic not named crosses neither way.
    pub directions: BTreeMap<String, LinkDirection>,
    /// The run's token (`None`: admit any, a ground station's mirror).
    pub token: Option<[u64; 2]>,
}

impl LinkPolicy {
    /// The direction of service `name` (a topic or its event service).
    pub fn direction(&self, name: &str) -> Option<LinkDirection> {
        self.directions.get(name).copied()
    }
}

/// The carrier of one link: a Zenoh session and what the peers offer.
pub struct ZenohCarrier {
    session: zenoh::Session,
    id: PeerId,
    own: Arc<OwnOffers>,
    announced: BTreeMap<ServiceHash, ServiceDescriptor>,
    peers: Arc<Mutex<PeerTable>>,
    policy: Arc<LinkPolicy>,
    gate: Arc<Gate>,
    _token: zenoh::liveliness::LivelinessToken,
    _offer_subscriber: zenoh::pubsub::Subscriber<()>,
    _data_subscriber: zenoh::pubsub::Subscriber<()>,
    _peer_subscriber: zenoh::pubsub::Subscriber<()>,
    _repeater: std::thread::JoinHandle<()>,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Keeps of a peer's offer message the services this host imports.
fn imported_offers(mut message: OfferMessage, policy: &LinkPolicy) -> OfferMessage {
    message
        .offers
        .retain(|d| policy.direction(d.name.as_str()) == Some(LinkDirection::Import));
    message
}

fn offer_subscriber(
    session: &zenoh::Session,
    id: PeerId,
    (peers, wake, policy): (Arc<Mutex<PeerTable>>, Wake, Arc<LinkPolicy>),
) -> Result<zenoh::pubsub::Subscriber<()>, CarrierError> {
    session
        .declare_subscriber(format!("{ROOT}/offers/*"))
        .allowed_origin(Locality::Remote)
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes();
            match serde_json::from_slice::<OfferMessage>(&bytes) {
                Ok(m) if m.peer == *id.as_bytes() => {}
                Ok(m) => {
                    let m = imported_offers(m, &policy);
                    if peers.lock().expect("not poisoned").update(m) {
                        signal(&wake);
                    }
                }
                Err(e) => {
                    tracing::debug!(key = %sample.key_expr(), error = %e, "ignored an offer message that does not parse")
                }
            }
        })
        .wait()
        .map_err(zenoh_error)
}

fn peer_subscriber(
    session: &zenoh::Session,
    id: PeerId,
    (peers, wake, own): (Arc<Mutex<PeerTable>>, Wake, Arc<OwnOffers>),
) -> Result<zenoh::pubsub::Subscriber<()>, CarrierError> {
    session
        .liveliness()
        .declare_subscriber(format!("{ROOT}/peer/*"))
        .history(true)
        .callback(move |sample| {
            let Some(peer) = peer_of_key(sample.key_expr().as_str()) else {
                return;
            };
            if peer == id {
                return;
            }
            match sample.kind() {
                // A new peer: tell it our offers now rather than within a second.
                SampleKind::Put => own.put(),
                SampleKind::Delete => {
                    tracing::info!(peer = %peer, "a link peer went away");
                    if peers.lock().expect("not poisoned").remove(&peer) {
                        signal(&wake);
                    }
                }
            }
        })
        .wait()
        .map_err(zenoh_error)
}

/// Every data frame from another session goes through the gate.
fn data_subscriber(
    session: &zenoh::Session,
    gate: Arc<Gate>,
    wake: Wake,
) -> Result<zenoh::pubsub::Subscriber<()>, CarrierError> {
    session
        .declare_subscriber(format!("{DATA_ROOT}/**"))
        .allowed_origin(Locality::Remote)
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes();
            if gate.admit(sample.key_expr().as_str(), &bytes) {
                signal(&wake);
            }
        })
        .wait()
        .map_err(zenoh_error)
}

fn repeater(own: &Arc<OwnOffers>) -> Result<std::thread::JoinHandle<()>, CarrierError> {
    std::thread::Builder::new()
        .name("link-offers".into())
        .spawn({
            let own = Arc::downgrade(own);
            move || {
                while let Some(own) = own.upgrade() {
                    own.put();
                    drop(own);
                    std::thread::sleep(REPEAT_OFFERS_EVERY);
                }
            }
        })
        .map_err(zenoh_error)
}

impl ZenohCarrier {
    /// A carrier on `session` crossing topics as `policy` says, calling `wake` whenever
    /// there is something to receive.
    pub fn open(
        session: zenoh::Session,
        wake: Wake,
        traffic: Traffic,
        policy: LinkPolicy,
    ) -> Result<Self, CarrierError> {
        let id = PeerId::new(session.zid().to_le_bytes());
        let own = Arc::new(OwnOffers {
            session: session.clone(),
            key: format!("{ROOT}/offers/{}", hex(id.as_bytes())),
            message: Mutex::new(OfferMessage {
                peer: *id.as_bytes(),
                offers: Vec::new(),
            }),
        });
        let policy = Arc::new(policy);
        let gate = Arc::new(Gate::new(id, policy.token, traffic));
        let peers = Arc::new(Mutex::new(PeerTable::default()));
        let offer_subscriber =
            offer_subscriber(&session, id, (peers.clone(), wake.clone(), policy.clone()))?;
        let data_subscriber = data_subscriber(&session, gate.clone(), wake.clone())?;
        let peer_subscriber = peer_subscriber(&session, id, (peers.clone(), wake, own.clone()))?;
        let token = session
            .liveliness()
            .declare_token(format!("{ROOT}/peer/{}", hex(id.as_bytes())))
            .wait()
            .map_err(zenoh_error)?;
        let repeater = repeater(&own)?;
        Ok(ZenohCarrier {
            session,
            id,
            own,
            announced: BTreeMap::new(),
            peers,
            policy,
            gate,
            _token: token,
            _offer_subscriber: offer_subscriber,
            _data_subscriber: data_subscriber,
            _peer_subscriber: peer_subscriber,
            _repeater: repeater,
        })
    }

    /// A handle on the gate (its counts stay readable while the link runs).
    pub fn gate(&self) -> Arc<Gate> {
        self.gate.clone()
    }
}

fn peer_of_key(key: &str) -> Option<PeerId> {
    let text = key.rsplit('/').next()?;
    if text.len() != 2 * PeerId::LENGTH {
        return None;
    }
    let mut bytes = [0u8; PeerId::LENGTH];
    for (i, b) in bytes.iter_mut().enumerate() {
        *b = u8::from_str_radix(text.get(2 * i..2 * i + 2)?, 16).ok()?;
    }
    Some(PeerId::new(bytes))
}

/// The key of a service's channel: its hash and a checksum of its types, so peers that
/// disagree on the types never exchange frames.
fn channel_key(descriptor: &ServiceDescriptor) -> String {
    const CRC: crc::Crc<u64> = crc::Crc::<u64>::new(&crc::CRC_64_ECMA_182);
    let types = serde_json::to_vec(&descriptor.types).expect("types serialize");
    let kind = match descriptor.types {
        ServiceTypes::Event => "event",
        ServiceTypes::PublishSubscribe(_) => "pubsub",
    };
    format!(
        "{DATA_ROOT}/{}/{kind}/{}/{:016x}",
        descriptor.name.as_str(),
        hex(descriptor.hash.as_str().as_bytes()),
        CRC.checksum(&types)
    )
}

impl Carrier for ZenohCarrier {
    type AnnouncementError = CarrierError;
    type ListError = std::convert::Infallible;
    type ChannelError = CarrierError;
    type Channel = ZenohChannel;

    fn announce(&mut self, announcement: Announcement) -> Result<(), CarrierError> {
        match announcement {
            // Only what this host publishes is offered: the other side never imports a
            // topic from a host that does not produce it.
            Announcement::Offered { descriptor }
                if self.policy.direction(descriptor.name.as_str())
                    == Some(LinkDirection::Export) =>
            {
                self.announced.insert(descriptor.hash, descriptor);
            }
            Announcement::Offered { .. } => return Ok(()),
            Announcement::Withdrawn { hash } => {
                self.announced.remove(&hash);
            }
        }
        self.own.message.lock().expect("not poisoned").offers =
            self.announced.values().cloned().collect();
        self.own.put();
        Ok(())
    }

    fn generation(&self) -> Generation {
        self.peers.lock().expect("not poisoned").generation()
    }

    fn offers(&self, callback: &mut dyn FnMut(Offer)) -> Result<(), Self::ListError> {
        let table = self.peers.lock().expect("not poisoned");
        table.for_each(|peer, descriptor| {
            callback(Offer {
                peer,
                descriptor: descriptor.clone(),
            })
        });
        Ok(())
    }

    fn open_channel(
        &mut self,
        descriptor: &ServiceDescriptor,
    ) -> Result<ZenohChannel, CarrierError> {
        let label = match descriptor.types {
            ServiceTypes::Event => format!("{} (event)", descriptor.name.as_str()),
            ServiceTypes::PublishSubscribe(_) => descriptor.name.as_str().to_owned(),
        };
        let key = channel_key(descriptor);
        let way = match self.policy.direction(descriptor.name.as_str()) {
            Some(LinkDirection::Export) => Way::Out(
                self.session
                    .declare_publisher(key.clone())
                    .wait()
                    .map_err(zenoh_error)?,
            ),
            Some(LinkDirection::Import) => {
                let types = match &descriptor.types {
                    ServiceTypes::PublishSubscribe(t) => Some(t.clone()),
                    ServiceTypes::Event => None,
                };
                Way::In(self.gate.open(&key, &label, types), self.gate.clone())
            }
            None => Way::Neither,
        };
        Ok(ZenohChannel {
            id: self.id,
            key,
            label,
            traffic: self.gate.traffic(),
            way,
        })
    }
}

/// Which way a channel moves frames.
enum Way {
    /// This host's topic: frames go out, nothing comes in.
    Out(zenoh::pubsub::Publisher<'static>),
    /// The other host's topic: what the gate let in comes out of the inbox.
    In(Receiver<Vec<u8>>, Arc<Gate>),
    /// Not a linked topic: nothing moves.
    Neither,
}

/// The byte channel of one service.
pub struct ZenohChannel {
    id: PeerId,
    key: String,
    label: String,
    traffic: Traffic,
    way: Way,
}

impl Drop for ZenohChannel {
    fn drop(&mut self) {
        if let Way::In(_, gate) = &self.way {
            gate.close(&self.key);
        }
    }
}

/// A frame that could not be sent.
#[derive(Debug, thiserror::Error)]
#[error("zenoh put failed: {0}")]
pub struct SendError(String);

impl Channel for ZenohChannel {
    type Error = SendError;

    fn send(&mut self, frame: Frame<'_>) -> Result<(), SendError> {
        let Way::Out(publisher) = &self.way else {
            return Ok(()); // a topic this host takes in is never sent back out
        };
        let mut bytes =
            Vec::with_capacity(PeerId::LENGTH + frame.header.len() + frame.payload.len());
        bytes.extend_from_slice(self.id.as_bytes());
        bytes.extend_from_slice(frame.header);
        bytes.extend_from_slice(frame.payload);
        self.traffic.sent(&self.label, bytes.len());
        publisher
            .put(bytes)
            .wait()
            .map_err(|e| SendError(e.to_string()))
    }

    fn receive<R>(&mut self, on_frame: impl FnOnce(&[u8]) -> R) -> Result<Option<R>, SendError> {
        let Way::In(inbox, _) = &self.way else {
            return Ok(None);
        };
        Ok(inbox.try_recv().ok().map(|bytes| on_frame(&bytes)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_peer_id_round_trips_through_its_key() {
        let id = PeerId::new(*b"0123456789abcdef");
        let key = format!("{ROOT}/peer/{}", hex(id.as_bytes()));
        assert_eq!(peer_of_key(&key), Some(id));
        assert_eq!(peer_of_key("keepsight/link/peer/zz"), None);
        assert_eq!(
            peer_of_key(&format!("{ROOT}/peer/{}", "g".repeat(32))),
            None
        );
    }
}
