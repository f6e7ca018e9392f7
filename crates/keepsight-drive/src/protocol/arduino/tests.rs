use super::*;
use proptest::prelude::*;

#[test]
fn commands_on_the_wire() {
    assert_eq!(
        Command::Motors {
            left: 12,
            right: -7
        }
        .encode(),
        b"m 12 -7\r"
    );
    assert_eq!(Command::GetBaud.encode(), b"b\r");
    assert_eq!(Command::ReadEncoders.encode(), b"e\r");
    assert_eq!(Command::ResetEncoders.encode(), b"r\r");
    assert_eq!(
        Command::UpdatePid {
            kp: 20,
            kd: 12,
            ki: 0,
            ko: 50
        }
        .encode(),
        b"u 20:12:0:50\r"
    );
}

#[test]
fn the_pid_frame_is_33_ms() {
    // `const int PID_INTERVAL = 1000 / PID_RATE;` with PID_RATE 30.
    assert_eq!(PID_INTERVAL_MS, 33);
    assert!((ticks_per_frame(1000.0) - 33.0).abs() < 1e-12);
    assert!((counts_per_s(100.0) - 3_030.303_030_303).abs() < 1e-6);
}

#[test]
fn replies_as_the_firmware_prints_them() {
    assert_eq!(Reply::parse(b"OK\r"), Ok(Reply::Ok));
    assert_eq!(
        Reply::parse(b"-1024 77\r"),
        Ok(Reply::Counts {
            left: -1024,
            right: 77
        })
    );
    assert_eq!(Reply::parse(b"57600\r"), Ok(Reply::Value(57_600)));
    assert_eq!(Reply::parse(b" 57600\r"), Ok(Reply::Value(57_600)));
    assert_eq!(Reply::parse(b"Invalid Command\r"), Ok(Reply::Invalid));
    for bad in [
        &b"O K"[..],
        b"1 2 3",
        b"1  2",
        b"+1 2",
        b"1 2x",
        b"",
        b"- 3",
        b"  5",
    ] {
        assert!(
            Reply::parse(bad).is_err(),
            "{:?}",
            String::from_utf8_lossy(bad)
        );
    }
    for r in [
        Reply::Ok,
        Reply::Value(-3),
        Reply::Counts { left: 1, right: -2 },
        Reply::Invalid,
    ] {
        let wire = r.encode();
        assert!(wire.ends_with(b"\r\n"));
        assert_eq!(Reply::parse(&wire[..wire.len() - 1]), Ok(r));
    }
}

#[test]
fn reader_splits_and_resynchronises_after_garbage() {
    let mut r = ReplyReader::default();
    let mut got = Vec::new();
    let mut stream = b"OK\r\n".to_vec();
    stream.extend(std::iter::repeat_n(b'#', 100)); // an overlong line is dropped
    stream.extend(b"\r\n5 -6\r\nO".iter());
    r.push(&stream, |x| got.push(x));
    r.push(b"K\r\n", |x| got.push(x));
    assert_eq!(
        got,
        vec![
            Ok(Reply::Ok),
            Ok(Reply::Counts { left: 5, right: -6 }),
            Ok(Reply::Ok)
        ]
    );
}

fn lines(bytes: &[u8]) -> Vec<CommandLine> {
    let mut p = FirmwareParser::default();
    bytes.iter().filter_map(|&b| p.push(b)).collect()
}

fn line(cmd: u8, argv1: &str, argv2: &str) -> CommandLine {
    CommandLine {
        cmd,
        argv1: argv1.into(),
        argv2: argv2.into(),
    }
}

#[test]
fn the_firmware_parser_is_as_lenient_as_the_firmware() {
    assert_eq!(
        lines(b"m 1 2\re\r\r"),
        vec![line(b'm', "1", "2"), line(b'e', "", ""), line(0, "", "")]
    );
    // A missing argument is 0; two spaces skip argv1; a third argument is appended to argv2.
    let l = &lines(b"m 10\r")[0];
    assert_eq!((l.cmd, l.arg1(), l.arg2()), (b'm', 10, 0));
    let l = &lines(b"m  5\r")[0];
    assert_eq!((l.arg1(), l.arg2()), (0, 5));
    let l = &lines(b"m 1 2 3\r")[0];
    assert_eq!((l.arg1(), l.arg2()), (1, 23));
    // The last letter before the first space is the command; a CR LF host's `\n` is
    // replaced by the next letter.
    assert_eq!(lines(b"xe\r")[0].cmd, b'e');
    assert_eq!(lines(b"e\r\ne\r")[1].cmd, b'e');
    assert_eq!(lines(b"\n\r")[0].cmd, b'\n');
    // Arguments keep 15 bytes.
    let l = &lines(b"m 12345678901234567890 1\r")[0];
    assert_eq!(l.argv1, b"123456789012345");
    assert_eq!(l.arg2(), 1);
}

#[test]
fn atoi_is_avr_libc_s() {
    assert_eq!(atoi(b"42"), 42);
    assert_eq!(atoi(b"-42x7"), -42);
    assert_eq!(atoi(b"+7"), 7);
    assert_eq!(atoi(b"\t 9"), 9);
    assert_eq!(atoi(b"abc"), 0);
    assert_eq!(atoi(b""), 0);
    assert_eq!(atoi(b"1\x002"), 1);
    // A 16-bit int.
    assert_eq!(atoi(b"32767"), 32_767);
    assert_eq!(atoi(b"40000"), -25_536);
    assert_eq!(atoi(b"-32768"), -32_768);
}

#[test]
fn pid_arguments_split_like_strtok() {
    assert_eq!(split_pid_args(b"20:12:0:50"), vec![20, 12, 0, 50]);
    assert_eq!(split_pid_args(b"::20::12:"), vec![20, 12]);
    assert_eq!(split_pid_args(b"1:2:3:4:5"), vec![1, 2, 3, 4]);
    assert!(split_pid_args(b"").is_empty());
}

proptest! {
    #[test]
    fn random_bytes_never_panic_and_a_valid_line_after_them_parses(
        junk in proptest::collection::vec(any::<u8>(), 0..200),
        left in -32_768i32..=32_767, right in -32_768i32..=32_767,
    ) {
        let mut r = ReplyReader::default();
        r.push(&junk, |_| {});
        let mut got = Vec::new();
        // One terminator ends whatever the junk left open; the next line is intact.
        let mut tail = b"\n".to_vec();
        tail.extend(Reply::Counts { left: left.into(), right: right.into() }.encode());
        r.push(&tail, |x| got.push(x));
        prop_assert_eq!(got.last().cloned(), Some(Ok(Reply::Counts { left: left.into(), right: right.into() })));

        let mut p = FirmwareParser::default();
        for &b in &junk {
            p.push(b);
        }
        let mut tail = b"\r".to_vec();
        tail.extend(Command::Motors { left, right }.encode());
        let last = tail.iter().filter_map(|&b| p.push(b)).last().unwrap();
        prop_assert_eq!((last.cmd, last.arg1(), last.arg2()), (b'm', left, right));
    }

    #[test]
    fn truncated_reply_is_never_accepted_as_the_full_one(left in 10i64..1_000_000, right in 10i64..1_000_000, cut in 1usize..6) {
        let wire = Reply::Counts { left, right }.encode();
        let cut = cut.min(wire.len() - 1);
        let mut r = ReplyReader::default();
        let mut got = Vec::new();
        r.push(&wire[..wire.len() - cut], |x| got.push(x));
        // Without its newline nothing is delivered.
        prop_assert!(got.is_empty());
    }

    #[test]
    fn atoi_matches_a_16_bit_wrap(v in any::<i32>()) {
        prop_assert_eq!(atoi(v.to_string().as_bytes()), i32::from(v as i16));
    }
}
