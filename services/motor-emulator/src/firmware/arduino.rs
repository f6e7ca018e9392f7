//! ROSArduinoBridge as its `ROSArduinoBridge.ino` runs on an Arduino Mega (the default
//! branch of github.com/hbrobotics/ros_arduino_bridge, with `USE_BASE` and `USE_SERVOS`):
//! the lenient command parser, every command letter of `commands.h` answered the way
//! `runCommand()` does, the 33 ms PID frame and the auto-stop checked on every loop.
//!
//! The motors have no electrical model: at each PID frame a moving wheel's set-point
//! becomes its target in ticks per frame over 33 ms (the emulated motor then follows it
//! with its time constant). What is not a robot base is modelled plainly: the digital pins
//! hold what was written, analog inputs read 0, the two servos step one degree a
//! millisecond (`stepDelay` 0), and a ping finds no echo: `pulseIn` waits its 1 s timeout
//! with the loop blocked, then the firmware answers 0.

use super::StopCause;
use crate::wheels::Wheels;
use keepsight_drive::protocol::arduino::{
    self, AUTO_STOP_MS, CommandLine, FirmwareParser, PID_INTERVAL_MS, Reply,
};
use std::collections::VecDeque;

/// Bytes the Arduino's serial receive buffer holds (`SERIAL_RX_BUFFER_SIZE` on AVR).
pub const RX_BUFFER: usize = 64;
/// How long `pulseIn` waits for an echo that never comes (its default timeout), ms.
const PING_TIMEOUT_MS: u64 = 1_000;
/// Digital pins of an Arduino Mega.
const PINS: usize = 70;
/// `servoInitPosition` of `servos.h`, degrees.
const SERVO_INIT_DEG: i32 = 90;
const MS: u64 = 1_000_000;

/// How the firmware was built and how its board starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArduinoSettings {
    /// `BAUDRATE`, what `b` answers.
    pub baud: u32,
    /// Time from a reset to the sketch running (the bootloader), input dropped, ns.
    pub boot_delay_ns: u64,
    /// Built with `#define USE_BASE` (`e`, `m`, `r`, `u` exist).
    pub use_base: bool,
}

#[derive(Debug, Clone, Copy)]
struct Servo {
    position_deg: i32,
    target_deg: i32,
    last_step_ms: u64,
}

impl Servo {
    /// `doSweep()` on every loop: one degree per millisecond towards the target.
    fn sweep(&mut self, now_ms: u64) {
        let steps = now_ms.saturating_sub(self.last_step_ms);
        let gap = self.target_deg - self.position_deg;
        let step = i64::from(gap).clamp(-(steps as i64), steps as i64) as i32;
        self.position_deg += step;
        self.last_step_ms = now_ms;
    }
}

/// The state `setup()` leaves: zero targets, not moving, the auto-stop timer at
/// `AUTO_STOP_INTERVAL`, the first PID frame due at 33 ms.
#[derive(Debug, Clone)]
struct Sketch {
    parser: FirmwareParser,
    target_ticks: [i32; 2],
    moving: bool,
    last_motor_command_ms: u32,
    next_pid_ms: u64,
    gains: [i32; 4],
    pins: [bool; PINS],
    servos: [Servo; 2],
}

impl Sketch {
    fn new(now_ms: u64) -> Sketch {
        Sketch {
            parser: FirmwareParser::default(),
            target_ticks: [0, 0],
            moving: false,
            last_motor_command_ms: AUTO_STOP_MS as u32,
            next_pid_ms: PID_INTERVAL_MS,
            gains: [20, 12, 0, 50],
            pins: [false; PINS],
            servos: [Servo {
                position_deg: SERVO_INIT_DEG,
                target_deg: SERVO_INIT_DEG,
                last_step_ms: now_ms,
            }; 2],
        }
    }
}

/// ROSArduinoBridge firmware.
#[derive(Debug)]
pub struct ArduinoFirmware {
    settings: ArduinoSettings,
    /// When the sketch started (`millis()` counts from here), ns.
    started_ns: u64,
    rx: VecDeque<u8>,
    busy_until_ns: u64,
    deferred: Option<Vec<u8>>,
    sketch: Sketch,
    setpoints_cps: [f64; 2],
    stop_cause: Option<StopCause>,
    invalid: u64,
}

impl ArduinoFirmware {
    /// A board powered up at time 0.
    pub fn new(settings: ArduinoSettings) -> Self {
        ArduinoFirmware {
            settings,
            started_ns: settings.boot_delay_ns,
            rx: VecDeque::with_capacity(RX_BUFFER),
            busy_until_ns: 0,
            deferred: None,
            sketch: Sketch::new(0),
            setpoints_cps: [0.0; 2],
            stop_cause: None,
            invalid: 0,
        }
    }

    /// A reset at `now_ns` (DTR): the motors stop, RAM is cleared (the encoder counts of
    /// `ARDUINO_ENC_COUNTER` with it) and the bootloader runs for the boot delay.
    pub fn reset(&mut self, now_ns: u64, wheels: &mut Wheels) {
        let cause = if self.setpoints_cps == [0.0; 2] {
            self.stop_cause
        } else {
            Some(StopCause::Reset)
        };
        let invalid = self.invalid;
        *self = ArduinoFirmware::new(self.settings);
        self.started_ns = now_ns + self.settings.boot_delay_ns;
        self.stop_cause = cause;
        self.invalid = invalid;
        wheels.reset_encoders();
    }

    /// `millis()` at `now_ns`.
    fn millis(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.started_ns) / MS
    }

    /// Bytes at the UART: dropped while the bootloader runs or the receive buffer is full.
    pub fn on_bytes(&mut self, bytes: &[u8], now_ns: u64, wheels: &mut Wheels, out: &mut Vec<u8>) {
        if now_ns >= self.started_ns {
            let room = RX_BUFFER - self.rx.len();
            self.rx.extend(bytes.iter().take(room));
        }
        self.poll(now_ns, wheels, out);
    }

    /// The serial part of `loop()`: unless a blocking command still runs, its reply, then
    /// every byte received.
    pub fn poll(&mut self, now_ns: u64, wheels: &mut Wheels, out: &mut Vec<u8>) {
        self.run_clock(now_ns);
        if now_ns < self.busy_until_ns || now_ns < self.started_ns {
            return;
        }
        if let Some(reply) = self.deferred.take() {
            out.extend(reply);
        }
        while let Some(b) = self.rx.pop_front() {
            if let Some(line) = self.sketch.parser.push(b) {
                self.run_command(&line, now_ns, wheels, out);
                if now_ns < self.busy_until_ns {
                    return;
                }
            }
        }
    }

    /// `runCommand()`.
    fn run_command(
        &mut self,
        line: &CommandLine,
        now_ns: u64,
        wheels: &mut Wheels,
        out: &mut Vec<u8>,
    ) {
        let now_ms = self.millis(now_ns);
        let (arg1, arg2) = (line.arg1(), line.arg2());
        let pin = usize::try_from(arg1).ok().filter(|&p| p < PINS);
        let base = self.settings.use_base;
        let reply = match line.cmd {
            b'b' => Reply::Value(self.settings.baud.into()),
            b'a' => Reply::Value(0),
            b'd' => Reply::Value(pin.map_or(0, |p| i64::from(self.sketch.pins[p]))),
            b'x' => Reply::Ok,
            b'w' => {
                if let Some(p) = pin
                    && (arg2 == 0 || arg2 == 1)
                {
                    self.sketch.pins[p] = arg2 == 1;
                }
                Reply::Ok
            }
            b'c' => {
                if let Some(p) = pin
                    && arg2 == 0
                {
                    self.sketch.pins[p] = false;
                }
                Reply::Ok
            }
            b'p' => {
                self.busy_until_ns = now_ns + PING_TIMEOUT_MS * MS;
                self.deferred = Some(Reply::Value(0).encode());
                return;
            }
            b's' => {
                if let Some(s) = self.servo(arg1, now_ms) {
                    s.target_deg = arg2;
                }
                Reply::Ok
            }
            b't' => Reply::Value(
                self.servo(arg1, now_ms)
                    .map_or(0, |s| i64::from(s.position_deg.clamp(0, 180))),
            ),
            b'e' if base => {
                let [l, r] = wheels.encoders();
                // `long readEncoder()`: 32 bits on the board.
                Reply::Counts {
                    left: i64::from(l as i32),
                    right: i64::from(r as i32),
                }
            }
            b'r' if base => {
                wheels.reset_encoders();
                self.sketch.target_ticks = [0, 0];
                Reply::Ok
            }
            b'm' if base => self.motor_speeds(arg1, arg2, now_ms),
            b'u' if base => {
                for (g, v) in self
                    .sketch
                    .gains
                    .iter_mut()
                    .zip(arduino::split_pid_args(&line.argv1))
                {
                    *g = v;
                }
                Reply::Ok
            }
            _ => Reply::Invalid,
        };
        self.invalid += u64::from(reply == Reply::Invalid);
        out.extend(reply.encode());
    }

    /// Commands answered `Invalid Command` so far.
    pub fn rejected(&self) -> u64 {
        self.invalid
    }

    /// `MOTOR_SPEEDS`: restarts the auto-stop timer; 0 0 stops the motors at once, anything
    /// else is the target of the next PID frames.
    fn motor_speeds(&mut self, left: i32, right: i32, now_ms: u64) -> Reply {
        self.sketch.last_motor_command_ms = now_ms as u32;
        if left == 0 && right == 0 {
            self.setpoints_cps = [0.0; 2];
            self.sketch.moving = false;
        } else {
            self.sketch.moving = true;
        }
        self.sketch.target_ticks = [left, right];
        Reply::Ok
    }

    fn servo(&mut self, index: i32, now_ms: u64) -> Option<&mut Servo> {
        let s = self.sketch.servos.get_mut(usize::try_from(index).ok()?)?;
        s.sweep(now_ms);
        Some(s)
    }

    /// The time-driven part of `loop()` up to `now_ns` (nothing while a command blocks it):
    /// the PID frames (`millis() > nextPID`, then `nextPID += PID_INTERVAL`) and the
    /// auto-stop, checked on every loop.
    fn run_clock(&mut self, now_ns: u64) {
        if now_ns < self.busy_until_ns || now_ns < self.started_ns || !self.settings.use_base {
            return;
        }
        let now_ms = self.millis(now_ns);
        while now_ms > self.sketch.next_pid_ms {
            self.sketch.next_pid_ms += PID_INTERVAL_MS;
            if self.sketch.moving {
                self.setpoints_cps = self
                    .sketch
                    .target_ticks
                    .map(|t| arduino::counts_per_s(f64::from(t)));
            }
        }
        let since_ms = (now_ms as u32).wrapping_sub(self.sketch.last_motor_command_ms);
        if u64::from(since_ms) > AUTO_STOP_MS {
            if self.setpoints_cps != [0.0; 2] {
                self.stop_cause = Some(StopCause::FirmwareTimeout);
            }
            self.setpoints_cps = [0.0; 2];
            self.sketch.moving = false;
        }
    }

    /// The set-points at `now_ns`, counts/s, after the loop ran up to then; and a change to
    /// zero the firmware made itself since the last call.
    pub fn setpoints_cps(&mut self, now_ns: u64) -> ([f64; 2], Option<StopCause>) {
        self.run_clock(now_ns);
        (self.setpoints_cps, self.stop_cause.take())
    }
}
