//! The publisher's side of a case as a state machine: which message to send next, when the
//! case is done, when to resend, and the request-acknowledge rate. No I/O.

use crate::transport::TransportError;
use std::time::{Duration, Instant};

/// Resend the current message when its acknowledgement is this late.
pub const ACK_TIMEOUT: Duration = Duration::from_millis(500);
/// Give up after this many resends of one message in a row.
pub const MAX_CONSECUTIVE_RESENDS: u32 = 20;

/// How many messages a case sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Budget {
    /// Messages sent first and not recorded (at least 1).
    pub warmup: u64,
    /// Measured messages before the case may end on time.
    pub min_messages: u64,
    /// The case ends after this many measured messages.
    pub max_messages: u64,
    /// The case ends once this much time has passed and `min_messages` are measured.
    pub min_duration: Duration,
    /// The case ends after this much time in any case.
    pub max_duration: Duration,
}

impl Budget {
    /// The full bench's budget: 2 s and at least 2,000 messages per case.
    pub fn full() -> Self {
        Budget {
            warmup: 200,
            min_messages: 2_000,
            max_messages: 200_000,
            min_duration: Duration::from_secs(2),
            max_duration: Duration::from_secs(8),
        }
    }

    /// `--quick`: 0.2 s and at least 200 messages per case.
    pub fn quick() -> Self {
        Budget {
            warmup: 20,
            min_messages: 200,
            max_messages: 20_000,
            min_duration: Duration::from_millis(200),
            max_duration: Duration::from_secs(2),
        }
    }
}

/// What the publisher does next.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Next {
    /// Send (or resend) this sequence number.
    Send(u64),
    /// Keep waiting for the acknowledgement.
    Wait,
    /// The case is complete: send the end marker.
    Finish,
    /// Give up.
    Abort(String),
}

/// The publisher's progress through a case.
#[derive(Debug, Clone)]
pub struct Pacer {
    budget: Budget,
    current: u64,
    sent_at: Instant,
    measure_start: Option<Instant>,
    finished_at: Option<Instant>,
    measured: u64,
    resends: u64,
    consecutive_resends: u32,
}

impl Pacer {
    /// A case that starts with message 0 (not yet sent).
    pub fn new(budget: Budget, now: Instant) -> Self {
        Pacer {
            budget: Budget {
                warmup: budget.warmup.max(1),
                ..budget
            },
            current: 0,
            sent_at: now,
            measure_start: None,
            finished_at: None,
            measured: 0,
            resends: 0,
            consecutive_resends: 0,
        }
    }

    /// The sequence number in flight.
    pub fn current(&self) -> u64 {
        self.current
    }

    /// Notes that the current message was sent at `now`.
    pub fn sent(&mut self, now: Instant) {
        self.sent_at = now;
    }

    /// An acknowledgement of `seq` arrived at `now`.
    pub fn on_ack(&mut self, seq: u64, now: Instant) -> Next {
        if seq != self.current || self.finished_at.is_some() {
            return Next::Wait;
        }
        self.consecutive_resends = 0;
        if seq + 1 == self.budget.warmup {
            self.measure_start = Some(now);
        } else if seq >= self.budget.warmup {
            self.measured += 1;
        }
        let elapsed = self.measure_start.map_or(Duration::ZERO, |s| now - s);
        let b = &self.budget;
        let done = self.measured >= b.max_messages
            || (self.measured >= b.min_messages && elapsed >= b.min_duration)
            || (self.measured > 0 && elapsed >= b.max_duration);
        if done {
            self.finished_at = Some(now);
            Next::Finish
        } else {
            self.current += 1;
            Next::Send(self.current)
        }
    }

    /// Nothing arrived; decides at `now` whether to resend.
    pub fn on_idle(&mut self, now: Instant) -> Next {
        if self.finished_at.is_some() || now - self.sent_at < ACK_TIMEOUT {
            return Next::Wait;
        }
        self.resends += 1;
        self.consecutive_resends += 1;
        if self.consecutive_resends > MAX_CONSECUTIVE_RESENDS {
            return Next::Abort(format!(
                "no acknowledgement of message {} after {} resends",
                self.current, MAX_CONSECUTIVE_RESENDS
            ));
        }
        Next::Send(self.current)
    }

    /// Messages acknowledged after the warm-up.
    pub fn measured(&self) -> u64 {
        self.measured
    }

    /// Resends so far.
    pub fn resends(&self) -> u64 {
        self.resends
    }

    /// Measured messages per second of the finished case.
    pub fn messages_per_s(&self) -> Option<f64> {
        let (start, end) = (self.measure_start?, self.finished_at?);
        let s = (end - start).as_secs_f64();
        (s > 0.0 && self.measured > 0).then(|| self.measured as f64 / s)
    }
}

/// Carries out `next` with `send`; returns whether the case is finished.
pub fn apply(
    next: Next,
    pacer: &mut Pacer,
    send: &mut dyn FnMut(u64) -> Result<(), TransportError>,
) -> Result<bool, TransportError> {
    match next {
        Next::Send(seq) => {
            send(seq)?;
            pacer.sent(Instant::now());
            Ok(false)
        }
        Next::Wait => Ok(false),
        Next::Finish => Ok(true),
        Next::Abort(why) => Err(TransportError::Stalled(why)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn budget() -> Budget {
        Budget {
            warmup: 2,
            min_messages: 3,
            max_messages: 5,
            min_duration: Duration::from_millis(10),
            max_duration: Duration::from_secs(1),
        }
    }

    #[test]
    fn counts_after_warmup_and_stops_at_max() {
        let t0 = Instant::now();
        let mut p = Pacer::new(budget(), t0);
        let mut t = t0;
        let mut sent = vec![0];
        loop {
            t += Duration::from_micros(100);
            match p.on_ack(p.current(), t) {
                Next::Send(s) => sent.push(s),
                Next::Finish => break,
                other => panic!("{other:?}"),
            }
        }
        // 2 warm-up messages, then max 5 measured (min_duration not reached).
        assert_eq!(sent, (0..7).collect::<Vec<_>>());
        assert_eq!(p.measured(), 5);
        let rate = p.messages_per_s().unwrap();
        assert!((rate - 10_000.0).abs() < 1.0, "{rate}");
        assert_eq!(p.on_ack(6, t), Next::Wait);
    }

    #[test]
    fn stops_on_time_once_min_messages_are_in() {
        let t0 = Instant::now();
        let mut p = Pacer::new(budget(), t0);
        let step = Duration::from_millis(4);
        let mut t = t0;
        let mut acks = 0;
        while p.on_ack(p.current(), t) != Next::Finish {
            t += step;
            acks += 1;
        }
        // warm-up ends at ack 1 (t = 4 ms); 3 measured by 16 ms >= 10 ms.
        assert_eq!((acks, p.measured()), (4, 3));
    }

    #[test]
    fn stale_acks_wait_and_silence_resends_then_aborts() {
        let t0 = Instant::now();
        let mut p = Pacer::new(budget(), t0);
        p.sent(t0);
        assert_eq!(p.on_ack(7, t0), Next::Wait);
        assert_eq!(p.on_idle(t0 + Duration::from_millis(100)), Next::Wait);
        let mut t = t0;
        for _ in 0..MAX_CONSECUTIVE_RESENDS {
            t += ACK_TIMEOUT;
            assert_eq!(p.on_idle(t), Next::Send(0));
            p.sent(t);
        }
        t += ACK_TIMEOUT;
        assert!(matches!(p.on_idle(t), Next::Abort(_)));
        assert_eq!(p.resends(), u64::from(MAX_CONSECUTIVE_RESENDS) + 1);
    }
}
