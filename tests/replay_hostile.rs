//! `keepsight replay` on files nobody vouches for (issue 25, "replay reads defensively"):
//! a real recording damaged byte by byte (chunk data, record lengths, CRCs, truncations),
//! files written by another MCAP writer (the Python `mcap` package: a faithful copy, renamed
//! channels, metadata but no frames, a frame whose header disagrees with its image, a bad
//! recorded config) and a 2 GiB file. Every bad file exits 2 with one line naming the file
//! and where or what is wrong, never a signal, leaving no shared memory; the faithful copy
//! and the 2 GiB file replay bit-exact with the replay's peak RSS under 200 MB.

use keepsight_e2e::{SHORT_START, Sandbox};
use keepsight_mcap::RecordingFile;
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

const PAPER: &str = "configs/paper.toml";
const OP_CHUNK: u8 = 0x06;
const OP_DATA_END: u8 = 0x0f;
const OP_FOOTER: u8 = 0x02;

/// A short lockstep run of the paper config, recorded: (sandbox, file, frames recorded).
fn recorded_run() -> (Sandbox, PathBuf, u64) {
    let sb = Sandbox::new();
    let path = sb.out.path().join("source.mcap");
    let run = sb.run(
        "source",
        PAPER,
        &["--set", SHORT_START, "--record", path.to_str().unwrap()],
    );
    run.assert_exit(0);
    let mut frames = 0;
    RecordingFile::open(&path)
        .unwrap()
        .for_each_message(|c, _| frames += u64::from(c.topic == "/camera/image"))
        .unwrap();
    assert!(frames > 50, "{frames} frames recorded");
    (sb, path, frames)
}

fn replay(sb: &Sandbox, file: &Path, out: &str) -> Output {
    sb.keepsight()
        .arg("replay")
        .arg(file)
        .arg("--out")
        .arg(sb.out.path().join(out))
        .output()
        .unwrap()
}

/// Exit 2 (not a signal), one line on stderr naming the file and containing every `needle`,
/// nothing written, no shared memory left. Returns the line.
fn assert_refused(sb: &Sandbox, file: &Path, case: &str, needles: &[&str]) -> String {
    let out = replay(sb, file, case);
    let stderr = String::from_utf8_lossy(&out.stderr).trim().to_owned();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{case}: {:?}: {stderr}",
        out.status
    );
    assert_eq!(stderr.lines().count(), 1, "{case}: {stderr}");
    let name = file.file_name().unwrap().to_str().unwrap();
    assert!(stderr.contains(name), "{case}: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{case}: no `{n}` in: {stderr}");
    }
    assert!(
        !stderr.contains("replay-config.toml"),
        "{case}: blames replay's own file: {stderr}"
    );
    assert!(
        !sb.out.path().join(case).join("replay.json").exists(),
        "{case}: wrote a verdict"
    );
    assert!(sb.leftovers().is_empty(), "{case}: {:?}", sb.leftovers());
    stderr
}

/// Top-level records of an MCAP file: (offset, opcode, body length).
fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((at, bytes[at], len));
        at += 9 + len;
    }
    out
}

fn damaged(sb: &Sandbox, name: &str, bytes: &[u8], change: impl FnOnce(&mut Vec<u8>)) -> PathBuf {
    let mut copy = bytes.to_vec();
    change(&mut copy);
    let path = sb.out.path().join(name);
    std::fs::write(&path, &copy).unwrap();
    path
}

/// Byte-level damage to a real recording: each case is refused before any service starts,
/// naming the file and the offset of the damaged record.
#[test]
fn damaged_recordings_exit_2_naming_the_file_and_the_offset() {
    let (sb, source, _) = recorded_run();
    let bytes = std::fs::read(&source).unwrap();
    let recs = records(&bytes);
    let chunks: Vec<_> = recs.iter().filter(|r| r.1 == OP_CHUNK).copied().collect();
    assert!(chunks.len() >= 3, "{} chunks", chunks.len());
    let (chunk, _, chunk_len) = chunks[chunks.len() / 2];
    let data_start = chunk + 9 + 8 + 8 + 8 + 4 + 4 + "zstd".len() + 8;
    let middle = data_start + (chunk + 9 + chunk_len - data_start) / 2;
    let at_chunk = format!("chunk at offset {chunk}");

    // One byte of the compressed frames changed: today decoded into different pixels.
    let f = damaged(&sb, "flip.mcap", &bytes, |b| b[middle] ^= 0x01);
    assert_refused(&sb, &f, "flip", &[&at_chunk]);
    // 64 bytes of garbage inside the zstd data: today an abort allocating exabytes.
    let f = damaged(&sb, "garbage.mcap", &bytes, |b| {
        for (k, x) in b[middle..middle + 64].iter_mut().enumerate() {
            *x = (k as u8).wrapping_mul(151) ^ 0x3c;
        }
    });
    assert_refused(&sb, &f, "garbage", &[&at_chunk]);
    // The chunk's CRC field.
    let f = damaged(&sb, "crc.mcap", &bytes, |b| b[chunk + 9 + 24] ^= 0x80);
    assert_refused(&sb, &f, "crc", &[&at_chunk, "CRC"]);
    // The chunk's record length: a high byte, so it claims far more than the file holds.
    let f = damaged(&sb, "length.mcap", &bytes, |b| b[chunk + 1 + 5] ^= 0x01);
    assert_refused(
        &sb,
        &f,
        "length",
        &[&format!("offset {chunk}"), "past the end"],
    );
    // The data section's CRC (in the data end record), and a byte of the summary.
    let (end, _, _) = *recs.iter().find(|r| r.1 == OP_DATA_END).unwrap();
    let f = damaged(&sb, "data-crc.mcap", &bytes, |b| b[end + 9] ^= 0x10);
    assert_refused(&sb, &f, "data-crc", &[&format!("offset {end}"), "CRC"]);
    let (footer, _, _) = *recs.iter().find(|r| r.1 == OP_FOOTER).unwrap();
    let f = damaged(&sb, "summary.mcap", &bytes, |b| b[footer - 3] ^= 0x04);
    assert_refused(&sb, &f, "summary", &["CRC", "offset"]);
    // Cut: inside a chunk, at a record boundary (before a chunk), inside the end magic.
    for (case, len) in [
        ("cut-in-chunk", middle),
        ("cut-at-record", chunks[1].0),
        ("cut-in-magic", bytes.len() - 3),
    ] {
        let f = damaged(&sb, &format!("{case}.mcap"), &bytes, |b| b.truncate(len));
        assert_refused(&sb, &f, case, &["truncated", "offset"]);
    }
    // Not a file at all: refused without reading it.
    let out = replay(&sb, Path::new("/dev/zero"), "zero");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("/dev/zero: not a regular file"), "{stderr}");
}

/// Runs tests/python/mcap_foreign.py: `source` rewritten by the Python `mcap` writer.
fn foreign(sb: &Sandbox, source: &Path, variant: &str) -> PathBuf {
    let out = sb.out.path().join(format!("foreign-{variant}.mcap"));
    let result = Command::new(keepsight_test_support::python())
        .arg(keepsight_e2e::workspace().join("tests/python/mcap_foreign.py"))
        .arg(source)
        .arg(variant)
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "mcap_foreign.py {variant}: {}",
        String::from_utf8_lossy(&result.stderr)
    );
    out
}

fn assert_replays_bit_exact(sb: &Sandbox, file: &Path, case: &str, frames: u64) {
    let out = replay(sb, file, case);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{case}: {stderr}");
    let json = std::fs::read_to_string(sb.out.path().join(case).join("replay.json")).unwrap();
    let j: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(j["frames"].as_u64(), Some(frames), "{case}: {j:#}");
    assert_eq!(j["bit_exact"], true, "{case}: {j:#}");
}

/// Files written by another MCAP writer (the Python `mcap` 1.6.0 package): its faithful copy
/// replays bit-exact, so each refusal below is about what the file holds.
#[test]
fn recordings_from_another_mcap_writer_are_replayed_or_refused_with_the_reason() {
    let (sb, source, frames) = recorded_run();
    assert_replays_bit_exact(&sb, &foreign(&sb, &source, "copy"), "copy", frames);
    let line = assert_refused(
        &sb,
        &foreign(&sb, &source, "renamed"),
        "renamed",
        &[
            "`camera/frame`",
            "`vision/pose`",
            "`control/command`",
            "/renamed/",
        ],
    );
    assert!(line.contains("replay needs them"), "{line}");
    assert_refused(
        &sb,
        &foreign(&sb, &source, "metadata-only"),
        "metadata-only",
        &["no messages recorded", "nothing to replay"],
    );
    assert_refused(
        &sb,
        &foreign(&sb, &source, "bad-header"),
        "bad-header",
        &["frame 5:", "header says", "its image", "offset"],
    );
    assert_refused(
        &sb,
        &foreign(&sb, &source, "bad-config"),
        "bad-config",
        &[
            "keepsight.config",
            "controller.lambda_omega_per_s",
            "must be",
        ],
    );
}

/// Writes `source` with about 2 GiB of padding: after each of its chunks, uncompressed
/// chunks holding one zero-filled 16 MiB message each on a channel of its own, written as
/// holes (a sparse file: little disk). The data end's CRC is 0 ("not computed", as MCAP
/// allows) and the summary is dropped (a footer with none). Returns the file's length.
fn pad_to_2gib(source: &[u8], path: &Path) -> u64 {
    const PAD_MESSAGE: u64 = 16 << 20;
    let recs = records(source);
    let chunks = recs.iter().filter(|r| r.1 == OP_CHUNK).count() as u64;
    let per_chunk = (2 << 30) / PAD_MESSAGE / chunks + 1;
    let mut f = std::fs::File::create(path).unwrap();
    f.write_all(&source[..8]).unwrap();
    for &(at, op, len) in &recs {
        match op {
            OP_DATA_END => break,
            _ => f.write_all(&source[at..at + 9 + len]).unwrap(),
        }
        if at == 8 {
            // After the header: the padding channel (id 4242, no schema).
            let mut body = Vec::new();
            body.extend(4242u16.to_le_bytes());
            body.extend(0u16.to_le_bytes());
            for s in ["/padding", "application/octet-stream"] {
                body.extend((s.len() as u32).to_le_bytes());
                body.extend(s.as_bytes());
            }
            body.extend(0u32.to_le_bytes());
            f.write_all(&[0x04]).unwrap();
            f.write_all(&(body.len() as u64).to_le_bytes()).unwrap();
            f.write_all(&body).unwrap();
        }
        if op == OP_CHUNK {
            for _ in 0..per_chunk {
                padding_chunk(&mut f, PAD_MESSAGE);
            }
        }
    }
    f.write_all(&[OP_DATA_END]).unwrap();
    f.write_all(&4u64.to_le_bytes()).unwrap();
    f.write_all(&0u32.to_le_bytes()).unwrap();
    f.write_all(&[OP_FOOTER]).unwrap();
    f.write_all(&20u64.to_le_bytes()).unwrap();
    f.write_all(&[0u8; 20]).unwrap();
    f.write_all(b"\x89MCAP0\r\n").unwrap();
    f.stream_position().unwrap()
}

/// One uncompressed chunk (CRC 0) holding one message of `data_len` zero bytes (a hole).
fn padding_chunk(f: &mut std::fs::File, data_len: u64) {
    let message_len = 2 + 4 + 8 + 8 + data_len;
    let records_len = 9 + message_len;
    let mut head = Vec::new();
    head.push(OP_CHUNK);
    head.extend((8 + 8 + 8 + 4 + 4 + 8 + records_len).to_le_bytes());
    head.extend([0u8; 16]); // message start and end times
    head.extend(records_len.to_le_bytes()); // uncompressed size
    head.extend(0u32.to_le_bytes()); // CRC: not computed
    head.extend(0u32.to_le_bytes()); // compression: none
    head.extend(records_len.to_le_bytes()); // compressed size
    head.push(0x05);
    head.extend(message_len.to_le_bytes());
    head.extend(4242u16.to_le_bytes());
    head.extend([0u8; 4 + 8 + 8]); // sequence, log and publish time
    f.write_all(&head).unwrap();
    f.seek(SeekFrom::Current(data_len as i64)).unwrap();
}

/// Replays `file`, sampling the replay process's VmHWM (peak RSS) until it exits; returns
/// its output and the peak, bytes.
fn replay_measured(
    sb: &Sandbox,
    file: &Path,
    case: &str,
) -> (std::process::ExitStatus, String, u64) {
    let err = sb.out.path().join(format!("{case}.stderr"));
    let mut child = sb
        .keepsight()
        .arg("replay")
        .arg(file)
        .arg("--out")
        .arg(sb.out.path().join(case))
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&err).unwrap())
        .spawn()
        .unwrap();
    let status_path = format!("/proc/{}/status", child.id());
    let mut peak_kb = 0u64;
    let status = loop {
        if let Ok(text) = std::fs::read_to_string(&status_path)
            && let Some(line) = text.lines().find(|l| l.starts_with("VmHWM:"))
        {
            let kb: u64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
            peak_kb = peak_kb.max(kb);
        }
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    (
        status,
        std::fs::read_to_string(err).unwrap(),
        peak_kb * 1024,
    )
}

/// A recording padded to over 2 GiB replays bit-exact with the replay process's peak RSS
/// under 200 MB: the file is streamed, never read whole.
#[test]
fn a_2gib_recording_replays_with_the_replay_under_200_mb() {
    let (sb, source, frames) = recorded_run();
    let (status, stderr, small_peak) = replay_measured(&sb, &source, "small");
    assert!(status.success(), "{stderr}");
    let big = sb.out.path().join("big.mcap");
    let len = pad_to_2gib(&std::fs::read(&source).unwrap(), &big);
    assert!(len >= 2 << 30, "{len} bytes");
    let (status, stderr, big_peak) = replay_measured(&sb, &big, "big");
    let on_disk = {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata(&big).unwrap().blocks() * 512
    };
    std::fs::remove_file(&big).unwrap();
    eprintln!(
        "replay VmHWM: {:.1} MB for the {:.1} MB recording, {:.1} MB for it padded to {:.2} GiB ({:.1} MB on disk)",
        small_peak as f64 / 1e6,
        std::fs::metadata(&source).unwrap().len() as f64 / 1e6,
        big_peak as f64 / 1e6,
        len as f64 / f64::from(1u32 << 30),
        on_disk as f64 / 1e6
    );
    assert!(status.success(), "{status:?}: {stderr}");
    let json = std::fs::read_to_string(sb.out.path().join("big/replay.json")).unwrap();
    let j: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(j["frames"].as_u64(), Some(frames), "{j:#}");
    assert_eq!(j["bit_exact"], true, "{j:#}");
    assert!(big_peak < 200_000_000, "peak RSS {big_peak} bytes");
    assert!(sb.leftovers().is_empty(), "{:?}", sb.leftovers());
}
