//! What the peers offer: the pure bookkeeping behind the carrier's `offers()` listing, fed
//! by the peers' offer messages and their liveliness (a peer that goes away takes its offers
//! with it).

use iceoryx2_bb_elementary::generation::Generation;
use iceoryx2_link_backend::service_description::ServiceDescriptor;
use iceoryx2_link_carrier::PeerId;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Peers whose offers a table holds at once (bounded memory whatever a network sends).
pub const MAX_PEERS: usize = 16;

/// One peer's whole offer set, as it is sent on the wire (JSON).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct OfferMessage {
    /// The offering peer's id (its Zenoh session id).
    pub peer: [u8; PeerId::LENGTH],
    /// Every service the peer exports.
    pub offers: Vec<ServiceDescriptor>,
}

/// The peers' current offers, with a generation that moves on every change.
#[derive(Debug, Default)]
pub struct PeerTable {
    offers: BTreeMap<PeerId, Vec<ServiceDescriptor>>,
    generation: u64,
}

impl PeerTable {
    /// Takes in a peer's offer set; returns whether anything changed. A new peer beyond
    /// [`MAX_PEERS`] is ignored.
    pub fn update(&mut self, message: OfferMessage) -> bool {
        let peer = PeerId::new(message.peer);
        if self.offers.get(&peer) == Some(&message.offers) {
            return false;
        }
        if !self.offers.contains_key(&peer) && self.offers.len() >= MAX_PEERS {
            return false;
        }
        self.offers.insert(peer, message.offers);
        self.generation += 1;
        true
    }

    /// Forgets a peer that went away; returns whether it had offers.
    pub fn remove(&mut self, peer: &PeerId) -> bool {
        let had = self.offers.remove(peer).is_some();
        if had {
            self.generation += 1;
        }
        had
    }

    /// Calls `each` for every (peer, descriptor) pair.
    pub fn for_each(&self, mut each: impl FnMut(PeerId, &ServiceDescriptor)) {
        for (peer, descriptors) in &self.offers {
            for d in descriptors {
                each(*peer, d);
            }
        }
    }

    /// The table's generation (moves whenever the listing changed).
    pub fn generation(&self) -> Generation {
        Generation::At(self.generation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(peer: u8, n: usize) -> OfferMessage {
        OfferMessage {
            peer: [peer; PeerId::LENGTH],
            offers: serde_json::from_str::<Vec<ServiceDescriptor>>("[]")
                .unwrap()
                .into_iter()
                .cycle()
                .take(n)
                .collect(),
        }
    }

    #[test]
    fn the_generation_moves_only_on_change() {
        let mut t = PeerTable::default();
        let g0 = t.generation();
        assert!(t.update(message(1, 0)));
        let g1 = t.generation();
        assert!(!g1.unchanged_since(g0));
        assert!(!t.update(message(1, 0)), "the same set again is no change");
        assert!(t.generation().unchanged_since(g1));
        assert!(t.remove(&PeerId::new([1; PeerId::LENGTH])));
        assert!(!t.generation().unchanged_since(g1));
        assert!(!t.remove(&PeerId::new([1; PeerId::LENGTH])), "already gone");
        for p in 0..=MAX_PEERS as u8 + 4 {
            t.update(message(p, 0));
        }
        let mut n = 0;
        t.offers.keys().for_each(|_| n += 1);
        assert_eq!(n, MAX_PEERS, "bounded");
    }
}
