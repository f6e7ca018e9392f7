//! One client's outgoing queue and subscriptions: bounded in messages (`live.queue_messages`)
//! and in bytes ([`QUEUE_BYTES_MAX`]); when full, the oldest message goes (counted). The
//! payloads are shared ([`Bytes`]): a frame queued for several clients is stored once, and
//! since every queue holds the newest messages of what its client subscribed to, the
//! queues of stalled clients hold the same frames.

use bytes::Bytes;
use std::collections::{BTreeMap, VecDeque};
use std::sync::Mutex;
use tokio::sync::Notify;

/// Bytes of payload one client's queue may hold (about 13 frames of 640 x 480).
pub const QUEUE_BYTES_MAX: usize = 4 << 20;

/// Subscriptions one client may hold (the server has about 20 channels).
pub const SUBSCRIPTIONS_MAX: usize = 256;

/// What waits to be sent to a client.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outgoing {
    /// A channel's message for subscription `sub_id`.
    Data {
        /// The client's subscription id.
        sub_id: u32,
        /// Log time, ns.
        log_ns: u64,
        /// The encoded message (shared with other clients' queues).
        payload: Bytes,
    },
    /// A server time message (`Capability::Time`), ns.
    Time(u64),
    /// A JSON text message (a `status` answer to the client).
    Text(String),
}

impl Outgoing {
    fn bytes(&self) -> usize {
        match self {
            Outgoing::Data { payload, .. } => payload.len(),
            Outgoing::Time(_) => 8,
            Outgoing::Text(t) => t.len(),
        }
    }
}

#[derive(Debug, Default)]
struct State {
    /// Channel id -> subscription id.
    subs: BTreeMap<u64, u32>,
    items: VecDeque<Outgoing>,
    bytes: usize,
    closed: bool,
}

/// A client's queue, shared by the relay (which pushes) and the client's session (which
/// pops and sends).
#[derive(Debug)]
pub struct ClientQueue {
    state: Mutex<State>,
    notify: Notify,
    limit_messages: usize,
    limit_bytes: usize,
}

impl ClientQueue {
    /// A queue of at most `limit_messages` messages and `limit_bytes` bytes of payload.
    pub fn new(limit_messages: usize, limit_bytes: usize) -> ClientQueue {
        ClientQueue {
            state: Mutex::default(),
            notify: Notify::new(),
            limit_messages: limit_messages.max(1),
            limit_bytes,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Subscribes `sub_id` to `channel_id`; the reason when the client may not.
    pub fn subscribe(&self, sub_id: u32, channel_id: u64) -> Result<(), String> {
        let mut s = self.lock();
        if s.subs.values().any(|&id| id == sub_id) {
            return Err(format!("subscription id {sub_id} is already in use"));
        }
        if s.subs.contains_key(&channel_id) {
            return Err(format!("channel {channel_id} is already subscribed"));
        }
        if s.subs.len() >= SUBSCRIPTIONS_MAX {
            return Err(format!("more than {SUBSCRIPTIONS_MAX} subscriptions"));
        }
        s.subs.insert(channel_id, sub_id);
        Ok(())
    }

    /// Ends subscription `sub_id`; the reason when there is no such subscription.
    pub fn unsubscribe(&self, sub_id: u32) -> Result<(), String> {
        let mut s = self.lock();
        let before = s.subs.len();
        s.subs.retain(|_, id| *id != sub_id);
        if s.subs.len() == before {
            return Err(format!("no subscription {sub_id}"));
        }
        Ok(())
    }

    /// The client's subscription to `channel_id`, if any.
    pub fn subscription(&self, channel_id: u64) -> Option<u32> {
        self.lock().subs.get(&channel_id).copied()
    }

    /// Queues `payload` of `channel_id` when the client subscribed to it; returns how many
    /// older messages were dropped to make room.
    pub fn offer(&self, channel_id: u64, log_ns: u64, payload: &Bytes) -> u64 {
        let mut s = self.lock();
        let Some(&sub_id) = s.subs.get(&channel_id) else {
            return 0;
        };
        let item = Outgoing::Data {
            sub_id,
            log_ns,
            payload: payload.clone(),
        };
        self.push_locked(&mut s, item)
    }

    /// Queues a message every client gets (time, status); returns the messages dropped.
    pub fn push(&self, item: Outgoing) -> u64 {
        let mut s = self.lock();
        self.push_locked(&mut s, item)
    }

    fn push_locked(&self, s: &mut State, item: Outgoing) -> u64 {
        if s.closed {
            return 0;
        }
        let mut dropped = 0;
        while !s.items.is_empty()
            && (s.items.len() >= self.limit_messages || s.bytes + item.bytes() > self.limit_bytes)
        {
            let old = s.items.pop_front().expect("not empty");
            s.bytes -= old.bytes();
            dropped += 1;
        }
        s.bytes += item.bytes();
        s.items.push_back(item);
        dropped
    }

    /// Wakes the session (after a batch of pushes).
    pub fn wake(&self) {
        self.notify.notify_one();
    }

    /// The oldest queued message, if any.
    pub fn pop(&self) -> Option<Outgoing> {
        let mut s = self.lock();
        let item = s.items.pop_front()?;
        s.bytes -= item.bytes();
        Some(item)
    }

    /// Waits for the next message.
    pub async fn next(&self) -> Outgoing {
        loop {
            if let Some(item) = self.pop() {
                return item;
            }
            self.notify.notified().await;
        }
    }

    /// Messages and payload bytes queued now.
    #[cfg(test)]
    pub fn len(&self) -> (usize, usize) {
        let s = self.lock();
        (s.items.len(), s.bytes)
    }

    /// Whether nothing is queued.
    #[cfg(test)]
    pub fn is_empty(&self) -> bool {
        self.len().0 == 0
    }

    /// Removes and returns the queued `status` answers ([`Outgoing::Text`]), oldest first,
    /// leaving the rest queued: what a client disconnected for invalid messages is still told.
    pub fn take_texts(&self) -> Vec<String> {
        let mut s = self.lock();
        let mut texts = Vec::new();
        let mut kept = VecDeque::with_capacity(s.items.len());
        for item in std::mem::take(&mut s.items) {
            match item {
                Outgoing::Text(t) => {
                    s.bytes -= t.len();
                    texts.push(t);
                }
                other => kept.push_back(other),
            }
        }
        s.items = kept;
        texts
    }

    /// Closes the queue (nothing more is queued) and returns how many messages it discarded.
    pub fn close(&self) -> u64 {
        let mut s = self.lock();
        s.closed = true;
        s.subs.clear();
        s.bytes = 0;
        let n = s.items.len() as u64;
        s.items.clear();
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(n: usize) -> Bytes {
        Bytes::from(vec![7u8; n])
    }

    #[test]
    fn status_answers_are_taken_out_and_the_rest_stays_queued() {
        let q = ClientQueue::new(8, 1 << 20);
        q.push(Outgoing::Text("first".into()));
        q.push(Outgoing::Time(5));
        q.push(Outgoing::Text("second".into()));
        assert_eq!(q.take_texts(), ["first", "second"]);
        assert_eq!(q.len(), (1, 8));
        assert!(matches!(q.pop(), Some(Outgoing::Time(5))));
        assert!(q.take_texts().is_empty());
    }

    #[test]
    fn only_subscribed_channels_are_queued() {
        let q = ClientQueue::new(8, 1 << 20);
        assert_eq!(q.offer(3, 1, &data(10)), 0);
        assert!(q.is_empty());
        q.subscribe(11, 3).unwrap();
        q.offer(3, 1, &data(10));
        q.offer(4, 2, &data(10));
        assert_eq!(q.len(), (1, 10));
        let Some(Outgoing::Data { sub_id, log_ns, .. }) = q.pop() else {
            panic!("a data message");
        };
        assert_eq!((sub_id, log_ns), (11, 1));
        q.unsubscribe(11).unwrap();
        q.offer(3, 3, &data(10));
        assert!(q.is_empty());
    }

    #[test]
    fn a_full_queue_drops_its_oldest_messages_and_counts_them() {
        let q = ClientQueue::new(4, 1 << 20);
        q.subscribe(1, 0).unwrap();
        let dropped: u64 = (0..10).map(|t| q.offer(0, t, &data(1))).sum();
        assert_eq!(dropped, 6);
        let kept: Vec<u64> = std::iter::from_fn(|| q.pop())
            .map(|m| match m {
                Outgoing::Data { log_ns, .. } => log_ns,
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(kept, vec![6, 7, 8, 9], "the newest are kept");
    }

    #[test]
    fn the_byte_limit_holds_too_and_the_payloads_are_shared() {
        let q = ClientQueue::new(1000, 1000);
        q.subscribe(1, 0).unwrap();
        let frame = data(300);
        let dropped: u64 = (0..10).map(|t| q.offer(0, t, &frame)).sum();
        assert_eq!(q.len(), (3, 900));
        assert_eq!(dropped, 7);
        // One allocation for the frame, whatever the number of queued copies.
        let Some(Outgoing::Data { payload, .. }) = q.pop() else {
            panic!()
        };
        assert_eq!(payload.as_ptr(), frame.as_ptr());
        // A message larger than the whole limit is still sent, alone.
        q.offer(0, 11, &data(5000));
        assert_eq!(q.len(), (1, 5000));
    }

    #[test]
    fn subscriptions_are_checked() {
        let q = ClientQueue::new(4, 100);
        q.subscribe(1, 5).unwrap();
        assert!(q.subscribe(1, 6).unwrap_err().contains("already in use"));
        assert!(
            q.subscribe(2, 5)
                .unwrap_err()
                .contains("already subscribed")
        );
        assert!(q.unsubscribe(9).unwrap_err().contains("no subscription 9"));
        for i in 0..SUBSCRIPTIONS_MAX as u32 {
            let _ = q.subscribe(100 + i, 100 + u64::from(i));
        }
        assert!(
            q.subscribe(99_999, 99_999)
                .unwrap_err()
                .contains("more than")
        );
    }

    #[test]
    fn a_closed_queue_discards_and_takes_nothing() {
        let q = ClientQueue::new(8, 100);
        q.push(Outgoing::Time(1));
        q.push(Outgoing::Text("x".into()));
        assert_eq!(q.close(), 2);
        q.push(Outgoing::Time(2));
        assert!(q.is_empty());
    }
}
