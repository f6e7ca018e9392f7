//! Firmware side: finds the host's packets in its byte stream.

use super::{ADDRESS_MAX, ADDRESS_MIN, Request, crc16};

/// Finds packets in the host's byte stream: a read is `[address, command]`, a write
/// `[address, command, data..., crc16]`. A byte that cannot start a packet (not an address,
/// a command this codec does not know) is dropped alone; a write whose CRC does not match is
/// dropped whole (it is not executed and gets no answer). The controller also drops a
/// partial packet after a 10 ms pause: the caller then calls [`PacketParser::reset`].
#[derive(Debug, Clone, Default)]
pub struct PacketParser {
    buf: Vec<u8>,
    dropped: u64,
}

/// One packet found by [`PacketParser`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packet {
    /// Address it was sent to.
    pub address: u8,
    /// The request.
    pub request: Request,
}

enum Scan {
    Packet(Packet, usize),
    Drop(usize),
    NeedMore,
}

impl PacketParser {
    /// Feeds bytes; `on_packet` gets every valid packet, in order.
    pub fn push(&mut self, bytes: &[u8], mut on_packet: impl FnMut(Packet)) {
        self.buf.extend_from_slice(bytes);
        loop {
            match self.scan() {
                Scan::Packet(p, used) => {
                    on_packet(p);
                    self.buf.drain(..used);
                }
                Scan::Drop(n) => {
                    self.buf.drain(..n);
                    self.dropped += n as u64;
                }
                Scan::NeedMore => break,
            }
        }
    }

    fn scan(&self) -> Scan {
        let Some(&address) = self.buf.first() else {
            return Scan::NeedMore;
        };
        if !(ADDRESS_MIN..=ADDRESS_MAX).contains(&address) {
            return Scan::Drop(1);
        }
        let Some(&code) = self.buf.get(1) else {
            return Scan::NeedMore;
        };
        if let Some(request) = Request::read_from_code(code) {
            return Scan::Packet(Packet { address, request }, 2);
        }
        let Some(n) = Request::write_data_len(code) else {
            return Scan::Drop(1);
        };
        let total = 2 + n + 2;
        if self.buf.len() < total {
            return Scan::NeedMore;
        }
        let received = u16::from_be_bytes([self.buf[total - 2], self.buf[total - 1]]);
        if crc16(&self.buf[..total - 2]) != received {
            return Scan::Drop(total);
        }
        match Request::write_from_parts(code, &self.buf[2..2 + n]) {
            Some(request) => Scan::Packet(Packet { address, request }, total),
            None => Scan::Drop(total),
        }
    }

    /// Drops a partial packet (the inter-byte timeout passed).
    pub fn reset(&mut self) {
        self.dropped += self.buf.len() as u64;
        self.buf.clear();
    }

    /// Bytes dropped so far: not part of a valid packet, or of one cut by a pause.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Bytes of a partial packet held.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }
}
