//! The channels and the connected clients' queues: the relay publishes into the hub, each
//! client's session takes from its own queue. At most `live.max_clients` queues exist.

use super::queue::{ClientQueue, Outgoing};
use bytes::Bytes;
use keepsight_mcap::Channel;
use std::sync::{Arc, Mutex};

/// Channels and clients.
#[derive(Debug)]
pub struct Hub {
    channels: Vec<(u64, Channel)>,
    clients: Mutex<Vec<Arc<ClientQueue>>>,
}

impl Hub {
    /// A hub serving `channels`, numbered from 1 in that order.
    pub fn new(channels: impl IntoIterator<Item = Channel>) -> Hub {
        Hub {
            channels: (1..).zip(channels).collect(),
            clients: Mutex::default(),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<Arc<ClientQueue>>> {
        self.clients.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The channels with their ids.
    pub fn channels(&self) -> &[(u64, Channel)] {
        &self.channels
    }

    /// Whether `id` is an advertised channel.
    pub fn has_channel(&self, id: u64) -> bool {
        self.channels.iter().any(|(i, _)| *i == id)
    }

    /// Registers a new client's queue unless `max_clients` are connected; returns it and the
    /// number of clients now connected.
    pub fn admit(
        &self,
        max_clients: usize,
        make: impl FnOnce() -> ClientQueue,
    ) -> Option<(Arc<ClientQueue>, usize)> {
        let mut clients = self.lock();
        if clients.len() >= max_clients {
            return None;
        }
        let q = Arc::new(make());
        clients.push(q.clone());
        Some((q, clients.len()))
    }

    /// Removes a client's queue.
    pub fn remove(&self, queue: &Arc<ClientQueue>) {
        self.lock().retain(|q| !Arc::ptr_eq(q, queue));
    }

    /// Clients connected now.
    pub fn client_count(&self) -> usize {
        self.lock().len()
    }

    /// Queues `data` of channel `c` for every client subscribed to it (one shared copy);
    /// returns the messages dropped from full queues to make room.
    pub fn publish(&self, c: Channel, log_ns: u64, data: &[u8]) -> u64 {
        let Some(&(id, _)) = self.channels.iter().find(|(_, ch)| *ch == c) else {
            return 0;
        };
        let clients = self.lock();
        let mut payload: Option<Bytes> = None;
        let mut dropped = 0;
        for q in clients.iter() {
            if q.subscription(id).is_none() {
                continue;
            }
            let p = payload.get_or_insert_with(|| Bytes::copy_from_slice(data));
            dropped += q.offer(id, log_ns, p);
        }
        dropped
    }

    /// Queues `item` for every client; returns the messages dropped.
    pub fn broadcast(&self, item: &Outgoing) -> u64 {
        self.lock().iter().map(|q| q.push(item.clone())).sum()
    }

    /// Wakes every client's session (after a batch).
    pub fn wake_all(&self) {
        for q in self.lock().iter() {
            q.wake();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn at_most_max_clients_are_admitted_and_a_freed_slot_is_reused() {
        let hub = Hub::new([Channel::Image]);
        let make = || ClientQueue::new(4, 1 << 20);
        let (a, n) = hub.admit(2, make).unwrap();
        assert_eq!(n, 1);
        let (_b, n) = hub.admit(2, make).unwrap();
        assert_eq!(n, 2);
        assert!(hub.admit(2, make).is_none());
        hub.remove(&a);
        assert!(hub.admit(2, make).is_some());
    }

    #[test]
    fn a_message_is_copied_once_for_all_its_subscribers() {
        let hub = Hub::new([Channel::Image, Channel::PosePlant]);
        let make = || ClientQueue::new(1, 1 << 20);
        let (a, _) = hub.admit(4, make).unwrap();
        let (b, _) = hub.admit(4, make).unwrap();
        let (c, _) = hub.admit(4, make).unwrap();
        a.subscribe(1, 1).unwrap();
        b.subscribe(9, 1).unwrap();
        c.subscribe(1, 2).unwrap();
        assert_eq!(hub.publish(Channel::Image, 5, &[1, 2, 3]), 0);
        let (Some(Outgoing::Data { payload: pa, .. }), Some(Outgoing::Data { payload: pb, .. })) =
            (a.pop(), b.pop())
        else {
            panic!("both subscribers got it")
        };
        assert_eq!(pa.as_ptr(), pb.as_ptr());
        assert!(c.is_empty(), "not subscribed to the image");
        // Queues of one message: the second publish drops the first (counted).
        hub.publish(Channel::PosePlant, 1, &[0]);
        assert_eq!(hub.publish(Channel::PosePlant, 2, &[0]), 1);
        assert!(!hub.has_channel(3));
        assert_eq!(hub.broadcast(&Outgoing::Time(3)), 1);
    }
}
