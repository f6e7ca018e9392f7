//! Firmware side: the command parser of ROSArduinoBridge's `loop()` and the conversions of
//! `runCommand()` (`atoi`, `strtok_r` on `:`), byte for byte as the firmware does them.

use super::ARG_CAPACITY;

/// One command line as the firmware holds it when the carriage return comes: `cmd` is the
/// last byte seen before the first space (0 when there was none), `argv1` and `argv2` the
/// bytes after the first and the second space.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CommandLine {
    /// The command byte (`cmd`), 0 for an empty line.
    pub cmd: u8,
    /// First argument's bytes (`argv1`).
    pub argv1: Vec<u8>,
    /// Second argument's bytes (`argv2`), further spaces skipped.
    pub argv2: Vec<u8>,
}

impl CommandLine {
    /// `arg1 = atoi(argv1)`.
    pub fn arg1(&self) -> i32 {
        atoi(&self.argv1)
    }

    /// `arg2 = atoi(argv2)`.
    pub fn arg2(&self) -> i32 {
        atoi(&self.argv2)
    }
}

/// The firmware's parser: a carriage return runs the command; a space moves to the next
/// argument (the first space to `argv1`, the second to `argv2`, later ones are skipped);
/// any other byte before the first space replaces the command letter, after it is appended
/// to the current argument. So `m 10` is `m 10 0`, `m  5` is `m 0 5`, `m 1 2 3` is
/// `m 1 23`, a bare `\r` is command 0 (`Invalid Command`) and a `\n` left by a CR LF host is
/// replaced by the next letter.
///
/// The firmware's argument buffers hold 16 bytes and it writes past them on a longer
/// argument (undefined behaviour); this parser keeps the first 15 bytes of each.
#[derive(Debug, Clone, Default)]
pub struct FirmwareParser {
    cmd: u8,
    arg: u8,
    argv: [Vec<u8>; 2],
}

impl FirmwareParser {
    /// Feeds one byte; the command line when it was the carriage return.
    pub fn push(&mut self, byte: u8) -> Option<CommandLine> {
        match byte {
            b'\r' => {
                let [argv1, argv2] = std::mem::take(&mut self.argv);
                let line = CommandLine {
                    cmd: self.cmd,
                    argv1,
                    argv2,
                };
                *self = FirmwareParser::default();
                Some(line)
            }
            b' ' => {
                if self.arg < 2 {
                    self.arg += 1;
                }
                None
            }
            _ => {
                match self.arg {
                    0 => self.cmd = byte,
                    a => {
                        let buf = &mut self.argv[usize::from(a - 1)];
                        if buf.len() < ARG_CAPACITY - 1 {
                            buf.push(byte);
                        }
                    }
                }
                None
            }
        }
    }

    /// Drops a partial line (the board reset).
    pub fn reset(&mut self) {
        *self = FirmwareParser::default();
    }
}

/// `atoi` of the AVR C library on a NUL-free argument: leading white space skipped, an
/// optional sign, then decimal digits up to the first other byte; the value is the 16-bit
/// `int` of an Uno or a Mega, so it wraps past +-32767 (`atoi("40000")` is -25536).
pub fn atoi(bytes: &[u8]) -> i32 {
    let mut rest = bytes
        .iter()
        .copied()
        .take_while(|&b| b != 0)
        .skip_while(|b| matches!(b, b' ' | b'\t' | b'\n' | 0x0B | 0x0C | b'\r'))
        .peekable();
    let negative = match rest.peek() {
        Some(b'-') => {
            rest.next();
            true
        }
        Some(b'+') => {
            rest.next();
            false
        }
        _ => false,
    };
    let mut value: i16 = 0;
    for b in rest.take_while(u8::is_ascii_digit) {
        value = value.wrapping_mul(10).wrapping_add(i16::from(b - b'0'));
    }
    i32::from(if negative {
        value.wrapping_neg()
    } else {
        value
    })
}

/// `u`'s arguments: `argv1` split by `strtok_r(p, ":", &p)` (empty fields skipped), each
/// through [`atoi`]; at most the four the firmware stores (it overruns its array on more).
pub fn split_pid_args(argv1: &[u8]) -> Vec<i32> {
    argv1
        .split(|&b| b == b':')
        .filter(|field| !field.is_empty())
        .take(4)
        .map(atoi)
        .collect()
}
