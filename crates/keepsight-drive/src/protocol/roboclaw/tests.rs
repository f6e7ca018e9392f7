use super::*;
use crate::protocol::DecodeError;
use proptest::prelude::*;

/// The bitwise CRC16 exactly as the RoboClaw manual prints it (its reference C routine).
fn manual_crc16(packet: &[u8]) -> u16 {
    let mut crc: u16 = 0;
    for &byte in packet {
        crc ^= u16::from(byte) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
    }
    crc
}

fn all_reads() -> Vec<Request> {
    vec![
        Request::ReadSerialTimeout,
        Request::ReadEncoder(Motor::M1),
        Request::ReadEncoder(Motor::M2),
        Request::ReadSpeed(Motor::M1),
        Request::ReadSpeed(Motor::M2),
        Request::ReadVersion,
        Request::ReadMainBattery,
        Request::ReadBuffers,
        Request::ReadEncoders,
        Request::ReadSpeeds,
        Request::ReadTemperature,
        Request::ReadStatus,
    ]
}

#[test]
fn crc_known_answers() {
    // The catalogue check value of CRC-16/XMODEM (poly 0x1021, init 0).
    assert_eq!(crc16(b"123456789"), 0x31C3);
    assert_eq!(manual_crc16(b"123456789"), 0x31C3);
    assert_eq!(crc16(&[0x80, 78]), manual_crc16(&[0x80, 78]));
}

#[test]
fn a_read_is_address_and_command_alone() {
    // The manual: "Send: [Address, Command]"; the CRC comes back with the reply.
    for r in all_reads() {
        assert!(!r.is_write(), "{r:?}");
        assert_eq!(r.encode(0x80), vec![0x80, r.code()], "{r:?}");
        assert_eq!(r.encode(0x87), vec![0x87, r.code()], "{r:?}");
    }
    assert_eq!(
        all_reads().iter().map(Request::code).collect::<Vec<_>>(),
        vec![15, 16, 17, 18, 19, 21, 24, 47, 78, 79, 82, 90]
    );
}

#[test]
fn write_frames_carry_their_crc() {
    let p = Request::SpeedM1M2 {
        m1: 1000,
        m2: -1000,
    }
    .encode(0x80);
    assert_eq!(
        &p[..10],
        &[0x80, 37, 0, 0, 0x03, 0xE8, 0xFF, 0xFF, 0xFC, 0x18]
    );
    assert_eq!(p.len(), 12);
    assert_eq!(u16::from_be_bytes([p[10], p[11]]), manual_crc16(&p[..10]));
    let t = Request::SetSerialTimeout { tenths: 3 }.encode(0x81);
    assert_eq!(&t[..3], &[0x81, 14, 3]);
    assert_eq!(u16::from_be_bytes([t[3], t[4]]), manual_crc16(&t[..3]));
    let d = Request::DutyM1M2 {
        m1: -32767,
        m2: 16384,
    }
    .encode(0x80);
    assert_eq!(&d[..6], &[0x80, 34, 0x80, 0x01, 0x40, 0x00]);
    let a = Request::SpeedAccelM1M2 {
        accel: 0x0001_0000,
        m1: -1,
        m2: 2,
    }
    .encode(0x80);
    assert_eq!(
        &a[..14],
        &[0x80, 40, 0, 1, 0, 0, 0xFF, 0xFF, 0xFF, 0xFF, 0, 0, 0, 2]
    );
    let s = Request::SpeedAccel {
        motor: Motor::M2,
        accel: 5,
        counts_per_s: 7,
    }
    .encode(0x80);
    assert_eq!(&s[..10], &[0x80, 39, 0, 0, 0, 5, 0, 0, 0, 7]);
    let r = Request::ResetEncoders.encode(0x80);
    assert_eq!(r.len(), 4);
    assert_eq!(u16::from_be_bytes([r[2], r[3]]), manual_crc16(&[0x80, 20]));
}

#[test]
fn replies_decode_and_reject_bad_crc() {
    let req = Request::ReadEncoders;
    let wire = Reply::Encoders {
        m1: 7,
        m2: u32::MAX,
    }
    .encode(0x80, &req);
    assert_eq!(Some(wire.len()), req.reply_len(&wire));
    assert_eq!(
        Reply::decode(0x80, &req, &wire),
        Ok(Reply::Encoders {
            m1: 7,
            m2: u32::MAX
        })
    );
    // The CRC covers the address and the command: the same bytes for another address or
    // another command are rejected.
    assert!(matches!(
        Reply::decode(0x81, &req, &wire),
        Err(DecodeError::Crc { .. })
    ));
    assert!(matches!(
        Reply::decode(0x80, &Request::ReadSpeeds, &wire),
        Err(DecodeError::Crc { .. })
    ));
    let mut flipped = wire.clone();
    flipped[3] ^= 0x10;
    assert!(matches!(
        Reply::decode(0x80, &req, &flipped),
        Err(DecodeError::Crc { .. })
    ));
    assert!(matches!(
        Reply::decode(0x80, &req, &wire[..5]),
        Err(DecodeError::Truncated { got: 5, want: 10 })
    ));
    assert_eq!(
        Reply::decode(0x80, &Request::ResetEncoders, &[ACK]),
        Ok(Reply::Ack)
    );
    assert!(Reply::decode(0x80, &Request::ResetEncoders, &[0x00]).is_err());
    let st = Request::ReadStatus;
    let wire = Reply::Status(0x0000_0100).encode(0x80, &st);
    assert_eq!(Reply::decode(0x80, &st, &wire), Ok(Reply::Status(0x100)));
}

#[test]
fn a_speed_is_a_signed_value_with_its_direction_byte() {
    let s = Request::ReadSpeed(Motor::M2);
    let wire = Reply::Speed {
        counts_per_s: -420,
        status: 1,
    }
    .encode(0x80, &s);
    // Two's complement, not magnitude and sign: -420 = 0xFFFFFE5C.
    assert_eq!(&wire[..5], &[0xFF, 0xFF, 0xFE, 0x5C, 1]);
    assert_eq!(
        Reply::decode(0x80, &s, &wire),
        Ok(Reply::Speed {
            counts_per_s: -420,
            status: 1
        })
    );
    let both = Reply::Speeds { m1: -3, m2: 4 }.encode(0x80, &Request::ReadSpeeds);
    assert_eq!(&both[..8], &[0xFF, 0xFF, 0xFF, 0xFD, 0, 0, 0, 4]);
}

#[test]
fn the_version_text_ends_at_its_nul() {
    let v = Request::ReadVersion;
    let text = "USB Roboclaw 2x15a v4.1.34\n";
    let wire = Reply::Version(text.into()).encode(0x80, &v);
    assert_eq!(wire.len(), text.len() + 1 + 2);
    assert_eq!(wire[text.len()], 0);
    // Unknown length until the NUL has come.
    assert_eq!(v.reply_len(&wire[..10]), None);
    assert_eq!(v.reply_len(&wire[..text.len() + 1]), Some(wire.len()));
    assert_eq!(
        Reply::decode(0x80, &v, &wire),
        Ok(Reply::Version(text.into()))
    );
    // No NUL within 48 bytes: not a version reply.
    let junk = vec![b'x'; 60];
    assert_eq!(v.reply_len(&junk), Some(VERSION_MAX_LEN + 2));
    assert!(Reply::decode(0x80, &v, &junk[..VERSION_MAX_LEN + 2]).is_err());
    // A text too long for the reply is cut to 47 bytes and its NUL.
    let long = Reply::Version("y".repeat(100)).encode(0x80, &v);
    assert_eq!(long.len(), VERSION_MAX_LEN + 2);
    assert!(matches!(
        Reply::decode(0x80, &v, &long),
        Ok(Reply::Version(t)) if t.len() == VERSION_MAX_LEN - 1
    ));
}

#[test]
fn parser_finds_packets_after_noise_and_drops_a_corrupt_write_whole() {
    let mut stream = vec![0x00, 0x13, 0x80]; // noise, and an address with a bad command after it
    stream.push(0xEE);
    let good = Request::SpeedM1M2 { m1: 5, m2: 6 }.encode(0x80);
    let mut bad = Request::SpeedM1M2 {
        m1: i32::from_be_bytes([0x80, 16, 0, 0]),
        m2: 6,
    }
    .encode(0x80);
    // The corrupt write's data holds `80 10` (a read of encoder M1): dropped with it.
    bad[11] ^= 1;
    stream.extend(&bad);
    stream.extend(&good);
    stream.extend(Request::ReadStatus.encode(0x82));
    let mut got = Vec::new();
    let mut parser = PacketParser::default();
    for chunk in stream.chunks(3) {
        parser.push(chunk, |p| got.push(p));
    }
    assert_eq!(
        got,
        vec![
            Packet {
                address: 0x80,
                request: Request::SpeedM1M2 { m1: 5, m2: 6 }
            },
            Packet {
                address: 0x82,
                request: Request::ReadStatus
            },
        ]
    );
}

fn any_motor() -> impl Strategy<Value = Motor> {
    prop_oneof![Just(Motor::M1), Just(Motor::M2)]
}

fn any_request() -> impl Strategy<Value = Request> {
    prop_oneof![
        any::<u8>().prop_map(|tenths| Request::SetSerialTimeout { tenths }),
        proptest::sample::select(all_reads()),
        Just(Request::ResetEncoders),
        (any::<i16>(), any::<i16>()).prop_map(|(m1, m2)| Request::DutyM1M2 { m1, m2 }),
        (any_motor(), any::<i32>()).prop_map(|(motor, counts_per_s)| Request::Speed {
            motor,
            counts_per_s
        }),
        (any::<i32>(), any::<i32>()).prop_map(|(m1, m2)| Request::SpeedM1M2 { m1, m2 }),
        (any_motor(), any::<u32>(), any::<i32>()).prop_map(|(motor, accel, counts_per_s)| {
            Request::SpeedAccel {
                motor,
                accel,
                counts_per_s,
            }
        }),
        (any::<u32>(), any::<i32>(), any::<i32>())
            .prop_map(|(accel, m1, m2)| Request::SpeedAccelM1M2 { accel, m1, m2 }),
    ]
}

fn reply_for(req: &Request, a: u32, b: u32) -> Reply {
    match req {
        Request::ReadSerialTimeout => Reply::SerialTimeout { tenths: a as u8 },
        Request::ReadEncoder(_) => Reply::Encoder {
            count: a,
            status: b as u8 & 7,
        },
        Request::ReadSpeed(_) => Reply::Speed {
            counts_per_s: a as i32,
            status: u8::from((a as i32) < 0),
        },
        Request::ReadVersion => Reply::Version(format!("v{a}.{b}\n")),
        Request::ReadMainBattery => Reply::MainBattery { tenths_v: a as u16 },
        Request::ReadBuffers => Reply::Buffers {
            m1: a as u8,
            m2: b as u8,
        },
        Request::ReadEncoders => Reply::Encoders { m1: a, m2: b },
        Request::ReadSpeeds => Reply::Speeds {
            m1: a as i32,
            m2: b as i32,
        },
        Request::ReadTemperature => Reply::Temperature { tenths_c: a as u16 },
        Request::ReadStatus => Reply::Status(a),
        _ => Reply::Ack,
    }
}

proptest! {
    #[test]
    fn crate_crc_is_the_manuals(bytes in proptest::collection::vec(any::<u8>(), 0..64)) {
        prop_assert_eq!(crc16(&bytes), manual_crc16(&bytes));
    }

    #[test]
    fn random_bytes_then_a_packet_resynchronise(
        junk in proptest::collection::vec(any::<u8>(), 0..200),
        req in any_request(),
        address in ADDRESS_MIN..=ADDRESS_MAX,
    ) {
        let mut parser = PacketParser::default();
        let mut got = Vec::new();
        parser.push(&junk, |p| got.push(p));
        // The controller clears its buffer after the inter-byte timeout; so does the parser.
        parser.reset();
        parser.push(&req.encode(address), |p| got.push(p));
        prop_assert_eq!(got.last().copied(), Some(Packet { address, request: req }));
        prop_assert_eq!(parser.pending(), 0);
    }

    #[test]
    fn junk_alone_never_panics_and_holds_less_than_one_packet(
        junk in proptest::collection::vec(any::<u8>(), 0..400),
    ) {
        let mut parser = PacketParser::default();
        let mut n = 0;
        parser.push(&junk, |_| n += 1);
        // The longest packet (40) is 16 bytes.
        prop_assert!(parser.pending() < 16);
    }

    #[test]
    fn truncated_or_corrupted_replies_are_rejected(
        req in any_request(), a in any::<u32>(), b in any::<u32>(), cut in 1usize..10, bit in 0u8..8, at in 0usize..64,
    ) {
        let reply = reply_for(&req, a, b);
        let wire = reply.encode(0x80, &req);
        prop_assert_eq!(req.reply_len(&wire), Some(wire.len()));
        prop_assert_eq!(Reply::decode(0x80, &req, &wire), Ok(reply));
        let cut = cut.min(wire.len());
        prop_assert!(Reply::decode(0x80, &req, &wire[..wire.len() - cut]).is_err());
        let mut bad = wire.clone();
        let at = at % bad.len();
        bad[at] ^= 1 << bit;
        // A single flipped bit is always caught (CRC16 detects every 1-bit error; a version
        // text whose NUL is hit changes length and fails too).
        prop_assert!(Reply::decode(0x80, &req, &bad).is_err());
    }
}
