//! The copying transport's message format, as socket-based middleware does it: a fixed
//! little-endian header (sequence, send stamp, payload length) followed by the payload,
//! serialized into one contiguous buffer before the write and deserialized into an owned
//! message after the read.

/// Header size, bytes.
pub const HEADER_BYTES: usize = 24;

/// The header of one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WireHeader {
    /// Sequence number.
    pub seq: u64,
    /// CLOCK_MONOTONIC at the send, ns.
    pub send_time_ns: u64,
    /// Payload length, bytes.
    pub payload_bytes: u64,
}

impl WireHeader {
    /// The header's bytes.
    pub fn to_bytes(&self) -> [u8; HEADER_BYTES] {
        let mut b = [0u8; HEADER_BYTES];
        b[0..8].copy_from_slice(&self.seq.to_le_bytes());
        b[8..16].copy_from_slice(&self.send_time_ns.to_le_bytes());
        b[16..24].copy_from_slice(&self.payload_bytes.to_le_bytes());
        b
    }

    /// Parses a header.
    pub fn from_bytes(b: &[u8; HEADER_BYTES]) -> Self {
        let word = |i: usize| {
            let mut w = [0u8; 8];
            w.copy_from_slice(&b[i..i + 8]);
            u64::from_le_bytes(w)
        };
        WireHeader {
            seq: word(0),
            send_time_ns: word(8),
            payload_bytes: word(16),
        }
    }
}

/// Serializes `header` and a copy of `payload` into `buf` (cleared first; its capacity is
/// reused).
pub fn serialize_into(buf: &mut Vec<u8>, header: &WireHeader, payload: &[u8]) {
    buf.clear();
    buf.extend_from_slice(&header.to_bytes());
    buf.extend_from_slice(payload);
}

/// Deserializes a received payload into the owned message buffer `msg` (a copy, as a
/// middleware hands an owned message to its callback).
pub fn deserialize_into(msg: &mut Vec<u8>, received: &[u8]) {
    msg.clear();
    msg.extend_from_slice(received);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_payload_round_trip() {
        let h = WireHeader {
            seq: 7,
            send_time_ns: 123_456_789_012,
            payload_bytes: 3,
        };
        let mut buf = vec![9; 100];
        serialize_into(&mut buf, &h, &[1, 2, 3]);
        assert_eq!(buf.len(), HEADER_BYTES + 3);
        let head: [u8; HEADER_BYTES] = buf[..HEADER_BYTES].try_into().unwrap();
        assert_eq!(WireHeader::from_bytes(&head), h);
        let mut msg = Vec::new();
        deserialize_into(&mut msg, &buf[HEADER_BYTES..]);
        assert_eq!(msg, [1, 2, 3]);
    }
}
