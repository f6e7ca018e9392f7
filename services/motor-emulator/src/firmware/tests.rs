use super::*;
use crate::wheels::WheelFaults;
use keepsight_drive::DiffDrive;
use keepsight_drive::protocol::roboclaw::{Motor, Reply, Request};
use keepsight_msgs::Pose2;

const MS: u64 = 1_000_000;

fn wheels() -> Wheels {
    let g = DiffDrive {
        wheel_radius_m: 0.05,
        wheel_base_m: 0.3,
        counts_per_rev: 4096.0,
    };
    Wheels::new(g, 0.02, WheelFaults::default(), Pose2::default())
}

fn arduino(boot_delay_ms: u64, use_base: bool) -> Firmware {
    Firmware::Arduino(ArduinoFirmware::new(ArduinoSettings {
        baud: 57_600,
        boot_delay_ns: boot_delay_ms * MS,
        use_base,
    }))
}

/// Sends `line` at `t_ms` and returns the reply text.
fn ask(fw: &mut Firmware, w: &mut Wheels, line: &str, t_ms: u64) -> String {
    let mut out = Vec::new();
    fw.on_bytes(line.as_bytes(), t_ms * MS, w, &mut out);
    String::from_utf8(out).unwrap()
}

#[test]
fn arduino_answers_every_command_letter_like_the_firmware() {
    let (mut fw, mut w) = (arduino(0, true), wheels());
    for (line, reply) in [
        ("b\r", "57600\r\n"),
        ("a 0\r", "0\r\n"),
        ("d 13\r", "0\r\n"),
        ("w 13 1\r", "OK\r\n"),
        ("d 13\r", "1\r\n"),
        ("c 13 0\r", "OK\r\n"),
        ("d 13\r", "0\r\n"),
        ("x 3 100\r", "OK\r\n"),
        ("u 20:12:0:50\r", "OK\r\n"),
        ("e\r", "0 0\r\n"),
        ("r\r", "OK\r\n"),
        ("m 10 -10\r", "OK\r\n"),
        // A bare CR, an unknown letter, the `o` of forks, the other branches' letters.
        ("\r", "Invalid Command\r\n"),
        ("q\r", "Invalid Command\r\n"),
        // The last letter before the space is the command: `bogus 1` is `s 1` (servo).
        ("bogus 1\r", "OK\r\n"),
        ("o 10 10\r", "Invalid Command\r\n"),
        ("i\r", "Invalid Command\r\n"),
        ("z 3\r", "Invalid Command\r\n"),
        // The lenient parser: a missing argument is 0, CR LF works.
        ("m 5\r\n", "OK\r\n"),
        ("e\r", "0 0\r\n"),
    ] {
        assert_eq!(ask(&mut fw, &mut w, line, 1), reply, "{line:?}");
    }
}

#[test]
fn arduino_servos_sweep_a_degree_a_millisecond() {
    let (mut fw, mut w) = (arduino(0, true), wheels());
    assert_eq!(ask(&mut fw, &mut w, "t 0\r", 0), "90\r\n");
    assert_eq!(ask(&mut fw, &mut w, "s 0 45\r", 0), "OK\r\n");
    assert_eq!(ask(&mut fw, &mut w, "t 0\r", 10), "80\r\n");
    assert_eq!(ask(&mut fw, &mut w, "t 0\r", 100), "45\r\n");
    assert_eq!(ask(&mut fw, &mut w, "t 1\r", 100), "90\r\n");
}

#[test]
fn arduino_targets_apply_on_33_ms_frames_and_zero_stops_at_once() {
    let (mut fw, mut w) = (arduino(0, true), wheels());
    assert_eq!(ask(&mut fw, &mut w, "m 100 -50\r", 40), "OK\r\n");
    // Frames run when millis() > nextPID: 34, 67, 100, ... ms.
    assert_eq!(fw.setpoints_cps(66 * MS).0, [0.0, 0.0]);
    let (s, _) = fw.setpoints_cps(68 * MS);
    assert!((s[0] - 100.0 * 1000.0 / 33.0).abs() < 1e-9, "{s:?}");
    assert!((s[1] + 50.0 * 1000.0 / 33.0).abs() < 1e-9, "{s:?}");
    // `m 0 0` calls setMotorSpeeds(0, 0) in the command itself, not on the next frame.
    assert_eq!(ask(&mut fw, &mut w, "m 0 0\r", 70), "OK\r\n");
    assert_eq!(fw.setpoints_cps(70 * MS), ([0.0, 0.0], None));
}

#[test]
fn arduino_stops_itself_2000_ms_after_the_last_motor_command_checked_every_loop() {
    let (mut fw, mut w) = (arduino(0, true), wheels());
    ask(&mut fw, &mut w, "m 10 -10\r", 100);
    // Reads do not restart the timer.
    ask(&mut fw, &mut w, "e\r", 1_500);
    assert_ne!(fw.setpoints_cps(2_100 * MS).0, [0.0, 0.0]);
    let (s, cause) = fw.setpoints_cps(2_101 * MS);
    assert_eq!((s, cause), ([0.0, 0.0], Some(StopCause::FirmwareTimeout)));
}

#[test]
fn arduino_drops_input_while_it_boots_and_resets_when_the_port_opens() {
    let (mut fw, mut w) = (arduino(1_000, true), wheels());
    assert_eq!(ask(&mut fw, &mut w, "b\r", 999), "");
    assert_eq!(ask(&mut fw, &mut w, "b\r", 1_000), "57600\r\n");
    ask(&mut fw, &mut w, "m 30 30\r", 1_000);
    for k in 1_000..1_500 {
        w.step(fw.setpoints_cps(k * MS).0, 0.001);
    }
    assert!(w.encoders()[0] > 100);
    // The host opens the port again: DTR resets the board.
    fw.host_opened(1_500 * MS, &mut w);
    assert_eq!(
        fw.setpoints_cps(1_500 * MS),
        ([0.0, 0.0], Some(StopCause::Reset))
    );
    assert_eq!(w.encoders(), [0, 0], "the counts lived in RAM");
    assert_eq!(ask(&mut fw, &mut w, "e\r", 2_400), "");
    // A line cut by the end of the boot: its tail is a bare CR.
    let mut out = Vec::new();
    fw.on_bytes(b"e", 2_499 * MS, &mut w, &mut out);
    fw.on_bytes(b"\r", 2_500 * MS, &mut w, &mut out);
    assert_eq!(out, b"Invalid Command\r\n");
    assert_eq!(ask(&mut fw, &mut w, "e\r", 2_500), "0 0\r\n");
}

#[test]
fn arduino_without_use_base_has_no_base_commands() {
    let (mut fw, mut w) = (arduino(0, false), wheels());
    assert_eq!(ask(&mut fw, &mut w, "b\r", 0), "57600\r\n");
    for line in ["e\r", "m 1 1\r", "r\r", "u 1:2:3:4\r"] {
        assert_eq!(
            ask(&mut fw, &mut w, line, 0),
            "Invalid Command\r\n",
            "{line}"
        );
    }
}

#[test]
fn arduino_ping_blocks_the_loop_for_its_timeout() {
    let (mut fw, mut w) = (arduino(0, true), wheels());
    assert_eq!(ask(&mut fw, &mut w, "p 7\r", 0), "");
    // Input waits in the receive buffer until the loop runs again.
    assert_eq!(ask(&mut fw, &mut w, "b\r", 500), "");
    let mut out = Vec::new();
    fw.poll(999 * MS, &mut w, &mut out);
    assert!(out.is_empty());
    fw.poll(1_000 * MS, &mut w, &mut out);
    assert_eq!(out, b"0\r\n57600\r\n");
}

fn roboclaw(boot_delay_ms: u64) -> Firmware {
    Firmware::Roboclaw(RoboclawFirmware::new(RoboclawSettings {
        address: 0x80,
        qpps: 8_000.0,
        boot_delay_ns: boot_delay_ms * MS,
    }))
}

/// Sends `request` at `t_ms`; the decoded reply, `None` when there was none.
fn packet(fw: &mut Firmware, w: &mut Wheels, request: Request, t_ms: u64) -> Option<Reply> {
    let mut out = Vec::new();
    fw.on_bytes(&request.encode(0x80), t_ms * MS, w, &mut out);
    (!out.is_empty()).then(|| Reply::decode(0x80, &request, &out).unwrap())
}

#[test]
fn roboclaw_acks_reads_and_applies_its_serial_timeout() {
    let (mut fw, mut w) = (roboclaw(0), wheels());
    let timeout = Request::SetSerialTimeout { tenths: 2 };
    assert_eq!(packet(&mut fw, &mut w, timeout, 0), Some(Reply::Ack));
    assert_eq!(
        packet(&mut fw, &mut w, Request::ReadSerialTimeout, 0),
        Some(Reply::SerialTimeout { tenths: 2 })
    );
    let speed = Request::SpeedM1M2 { m1: 500, m2: -500 };
    assert_eq!(packet(&mut fw, &mut w, speed, 0), Some(Reply::Ack));
    // Another address is ignored.
    let mut out = Vec::new();
    fw.on_bytes(&Request::ReadEncoders.encode(0x81), MS, &mut w, &mut out);
    assert!(out.is_empty());
    for k in 0..50 {
        w.step(fw.setpoints_cps(k * MS).0, 0.001);
    }
    let Some(Reply::Encoders { m1, m2 }) = packet(&mut fw, &mut w, Request::ReadEncoders, 50)
    else {
        panic!()
    };
    assert!((m1 as i32) > 0 && (m2 as i32) < 0);
    let Some(Reply::Speed {
        counts_per_s,
        status,
    }) = packet(&mut fw, &mut w, Request::ReadSpeed(Motor::M2), 50)
    else {
        panic!()
    };
    assert!(
        counts_per_s < -300 && status == 1,
        "{counts_per_s} {status}"
    );
    assert_eq!(fw.setpoints_cps(250 * MS).0, [500.0, -500.0]);
    let (s, cause) = fw.setpoints_cps(251 * MS);
    assert_eq!((s, cause), ([0.0, 0.0], Some(StopCause::FirmwareTimeout)));
}

#[test]
fn roboclaw_answers_its_reads_in_the_manuals_formats() {
    let (mut fw, mut w) = (roboclaw(0), wheels());
    let version = packet(&mut fw, &mut w, Request::ReadVersion, 0);
    assert_eq!(version, Some(Reply::Version(roboclaw::VERSION.into())));
    assert!(roboclaw::VERSION.ends_with('\n') && roboclaw::VERSION.len() < 48);
    for (request, reply) in [
        (
            Request::ReadMainBattery,
            Reply::MainBattery { tenths_v: 120 },
        ),
        (
            Request::ReadTemperature,
            Reply::Temperature { tenths_c: 250 },
        ),
        (Request::ReadBuffers, Reply::Buffers { m1: 0x80, m2: 0x80 }),
        (Request::ReadStatus, Reply::Status(0)),
        (
            Request::ReadEncoder(Motor::M1),
            Reply::Encoder {
                count: 0,
                status: 0,
            },
        ),
        (Request::ReadSpeeds, Reply::Speeds { m1: 0, m2: 0 }),
        (Request::ResetEncoders, Reply::Ack),
    ] {
        assert_eq!(
            packet(&mut fw, &mut w, request, 0),
            Some(reply),
            "{request:?}"
        );
    }
}

#[test]
fn roboclaw_duty_speed_and_acceleration_commands_move_the_setpoints() {
    let (mut fw, mut w) = (roboclaw(0), wheels());
    let duty = Request::DutyM1M2 {
        m1: 16_384,
        m2: -32_767,
    };
    packet(&mut fw, &mut w, duty, 0);
    let s = fw.setpoints_cps(0).0;
    assert!(
        (s[0] - 4_000.12).abs() < 0.1 && (s[1] + 8_000.0).abs() < 1e-9,
        "{s:?}"
    );
    let one = Request::Speed {
        motor: Motor::M2,
        counts_per_s: 300,
    };
    packet(&mut fw, &mut w, one, 0);
    assert_eq!(fw.setpoints_cps(0).0[1], 300.0);
    let ramp = Request::SpeedAccelM1M2 {
        accel: 1_000,
        m1: 0,
        m2: 1_300,
    };
    packet(&mut fw, &mut w, ramp, 0);
    let s = fw.setpoints_cps(500 * MS).0;
    assert!(
        (s[1] - 800.0).abs() < 1e-6,
        "300 + 1000 counts/s^2 x 0.5 s: {s:?}"
    );
    assert!((fw.setpoints_cps(2_000 * MS).0[1] - 1_300.0).abs() < 1e-9);
    let m1 = Request::SpeedAccel {
        motor: Motor::M1,
        accel: 10_000,
        counts_per_s: -100,
    };
    packet(&mut fw, &mut w, m1, 2_000);
    assert!((fw.setpoints_cps(2_300 * MS).0[0] + 100.0).abs() < 1e-9);
}

#[test]
fn roboclaw_drops_a_packet_split_by_a_long_pause() {
    let (mut fw, mut w) = (roboclaw(0), wheels());
    let mut out = Vec::new();
    let p = Request::SpeedM1M2 { m1: 5, m2: 5 }.encode(0x80);
    fw.on_bytes(&p[..4], 0, &mut w, &mut out);
    fw.on_bytes(&p[4..], 11 * MS, &mut w, &mut out);
    assert!(out.is_empty(), "no ack for a packet with a gap > 10 ms");
    assert_eq!(fw.setpoints_cps(11 * MS).0, [0.0, 0.0]);
    fw.on_bytes(&p, 12 * MS, &mut w, &mut out);
    assert_eq!(out, [0xFF]);
}

#[test]
fn roboclaw_ignores_a_write_with_a_bad_crc() {
    let (mut fw, mut w) = (roboclaw(0), wheels());
    let mut p = Request::SpeedM1M2 { m1: 5, m2: 5 }.encode(0x80);
    p[11] ^= 0x01;
    let mut out = Vec::new();
    fw.on_bytes(&p, 0, &mut w, &mut out);
    assert!(out.is_empty(), "no answer to a bad CRC");
    assert_eq!(fw.setpoints_cps(0).0, [0.0, 0.0], "not executed");
}

#[test]
fn roboclaw_drops_input_while_it_boots() {
    let (mut fw, mut w) = (roboclaw(300), wheels());
    assert_eq!(packet(&mut fw, &mut w, Request::ReadStatus, 299), None);
    assert_eq!(
        packet(&mut fw, &mut w, Request::ReadStatus, 300),
        Some(Reply::Status(0))
    );
    // Opening the port does not reset a RoboClaw.
    fw.host_opened(400 * MS, &mut w);
    assert_eq!(
        packet(&mut fw, &mut w, Request::ReadStatus, 400),
        Some(Reply::Status(0))
    );
}
