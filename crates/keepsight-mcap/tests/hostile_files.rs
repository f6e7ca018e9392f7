//! The reader against files nobody vouches for: every single-byte change and every
//! truncation of a small chunked, zstd-compressed recording is reported as an error naming
//! where (never a panic, never an abort, never a silently different message), and lengths
//! that would make a naive reader allocate exabytes are refused before anything is
//! allocated.

use keepsight_mcap::{Item, RecordingFile};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::{Seek, SeekFrom, Write};
use std::path::Path;

/// A small recording: a header, 3 channels, 60 messages in zstd chunks of about 1 kB, a
/// metadata record and an attachment, with every CRC the `mcap` writer computes.
fn small_recording(compression: Option<mcap::Compression>, chunk_crcs: bool) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    let mut w = mcap::WriteOptions::new()
        .compression(compression)
        .chunk_size(Some(1024))
        .calculate_chunk_crcs(chunk_crcs)
        .profile("")
        .library("hostile-files test")
        .create(&mut out)
        .unwrap();
    let schema = w
        .add_schema("keepsight::Test_v1", "jsonschema", br#"{"type":"object"}"#)
        .unwrap();
    let topics = ["vision/pose", "control/command", "camera/frame"];
    let ids: Vec<u16> = topics
        .iter()
        .map(|t| w.add_channel(schema, t, "json", &BTreeMap::new()).unwrap())
        .collect();
    for i in 0..60u32 {
        let data = format!(r#"{{"seq":{i},"x":{},"text":"message number {i}"}}"#, i * 7);
        let header = mcap::records::MessageHeader {
            channel_id: ids[i as usize % 3],
            sequence: i,
            log_time: u64::from(i) * 1_000_000,
            publish_time: u64::from(i) * 1_000_000,
        };
        w.write_to_known_channel(&header, data.as_bytes()).unwrap();
    }
    w.write_metadata(&mcap::records::Metadata {
        name: "keepsight".into(),
        metadata: BTreeMap::from([("run_id".into(), "test".into())]),
    })
    .unwrap();
    w.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: "config.toml".into(),
        media_type: "application/toml".into(),
        data: Cow::Borrowed(b"[scenario]\n"),
    })
    .unwrap();
    w.finish().unwrap();
    drop(w);
    out.into_inner()
}

#[derive(Debug)]
struct Read {
    messages: Vec<(String, u32, Vec<u8>)>,
    metadata: usize,
    attachments: usize,
}

fn read(path: &Path) -> Result<Read, String> {
    let file = RecordingFile::open(path).map_err(|e| e.to_string())?;
    let mut r = Read {
        messages: Vec::new(),
        metadata: 0,
        attachments: 0,
    };
    let walked = file
        .for_each(|item| {
            match item {
                Item::Message { channel, message } => r.messages.push((
                    channel.topic.clone(),
                    message.sequence,
                    message.data.to_vec(),
                )),
                Item::Metadata(_) => r.metadata += 1,
                Item::Attachment { .. } => r.attachments += 1,
            }
            Ok(())
        })
        .map_err(|e| e.to_string())?;
    if !walked.finished {
        return Err("truncated: no footer".into());
    }
    Ok(r)
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn a_good_file_reads_back_whole() {
    let dir = tempfile::tempdir().unwrap();
    for compression in [
        Some(mcap::Compression::Zstd),
        Some(mcap::Compression::Lz4),
        None,
    ] {
        let bytes = small_recording(compression, true);
        let r = read(&write(dir.path(), "good.mcap", &bytes)).unwrap();
        assert_eq!(r.messages.len(), 60, "{compression:?}");
        assert_eq!((r.metadata, r.attachments), (1, 1));
        for (i, (topic, seq, data)) in r.messages.iter().enumerate() {
            assert_eq!(*seq, i as u32);
            assert!(topic.contains('/'));
            assert!(
                std::str::from_utf8(data)
                    .unwrap()
                    .contains(&format!("number {i}"))
            );
        }
    }
}

/// Every byte of the file, changed one at a time: the reader reports each as an error that
/// says where (a record and its offset), or that the file is not MCAP at all.
#[test]
fn every_changed_byte_is_reported_with_its_place() {
    let dir = tempfile::tempdir().unwrap();
    let good = small_recording(Some(mcap::Compression::Zstd), true);
    let path = dir.path().join("flipped.mcap");
    let mut undetected = Vec::new();
    for i in 0..good.len() {
        let mut bytes = good.clone();
        bytes[i] ^= 0x5a;
        std::fs::write(&path, &bytes).unwrap();
        match read(&path) {
            Ok(_) => undetected.push(i),
            Err(e) => assert!(
                e.contains("flipped.mcap")
                    && (e.contains("offset") || e.contains("not an MCAP file")),
                "byte {i}: {e}"
            ),
        }
    }
    assert!(
        undetected.is_empty(),
        "{} of {} changed bytes read without an error, at {undetected:?}",
        undetected.len(),
        good.len()
    );
}

/// Every length the file could have been cut to: "truncated" with the offset.
#[test]
fn every_truncation_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let good = small_recording(Some(mcap::Compression::Zstd), true);
    let path = dir.path().join("cut.mcap");
    for len in 0..good.len() {
        std::fs::write(&path, &good[..len]).unwrap();
        let e = read(&path)
            .err()
            .unwrap_or_else(|| panic!("cut at {len}: read"));
        assert!(
            e.contains("not an MCAP file") || e.contains("truncated"),
            "cut at {len}: {e}"
        );
        // The message API says so too, after the messages of the complete chunks.
        if let Ok(file) = RecordingFile::open(&path) {
            let r = file.for_each_message(|_, _| {});
            assert!(r.is_err(), "cut at {len}: {r:?}");
        }
    }
}

/// The first record's offset after the magic, and each record's (offset, opcode, length).
fn records(bytes: &[u8]) -> Vec<(usize, u8, u64)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap());
        out.push((at, bytes[at], len));
        at += 9 + len as usize;
    }
    out
}

/// A chunk written without a CRC (nothing to check it against) whose first record claims
/// 579 579 018 819 404 055 bytes: refused as too large, nothing allocated.
#[test]
fn a_record_length_of_exabytes_inside_a_chunk_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = small_recording(None, false);
    let (chunk, _, _) = records(&bytes)
        .into_iter()
        .find(|&(_, op, _)| op == 0x06)
        .unwrap();
    // Chunk body: start, end, uncompressed size (8 each), CRC (4), compression "" (4),
    // compressed size (8), then the records: the first one's length follows its opcode.
    let first_record = chunk + 9 + 8 + 8 + 8 + 4 + 4 + 8;
    bytes[first_record + 1..first_record + 9]
        .copy_from_slice(&579_579_018_819_404_055u64.to_le_bytes());
    let e = read(&write(dir.path(), "huge.mcap", &bytes)).unwrap_err();
    assert!(
        e.contains(&format!("chunk at offset {chunk}")) && e.contains("more than the 32 MiB"),
        "{e}"
    );
}

/// 64 bytes of garbage inside a zstd chunk, with and without a chunk CRC: an error naming
/// the chunk, never an abort.
#[test]
fn garbage_inside_a_zstd_chunk_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for crcs in [true, false] {
        let mut bytes = small_recording(Some(mcap::Compression::Zstd), crcs);
        let chunks: Vec<_> = records(&bytes)
            .into_iter()
            .filter(|&(_, op, len)| op == 0x06 && len > 200)
            .collect();
        assert!(chunks.len() >= 2, "{chunks:?}");
        for (chunk, _, len) in chunks {
            let mut damaged = bytes.clone();
            let start = chunk + 9 + 60;
            let end = (start + 64).min(chunk + 9 + len as usize);
            for (k, b) in damaged[start..end].iter_mut().enumerate() {
                *b = (k as u8).wrapping_mul(37) ^ 0xa5;
            }
            let e = read(&write(dir.path(), "garbage.mcap", &damaged)).unwrap_err();
            assert!(e.contains("offset"), "crc {crcs}: {e}");
        }
        bytes.clear();
    }
}

/// A record longer than 32 MiB that the file does hold (a sparse 40 MiB file): refused from
/// its length alone; and lengths past the end of the file.
#[test]
fn record_lengths_are_checked_against_the_limit_and_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let good = small_recording(Some(mcap::Compression::Zstd), true);
    let (at, _, _) = records(&good)[1];
    let path = dir.path().join("long.mcap");
    let mut f = std::fs::File::create(&path).unwrap();
    f.write_all(&good[..at]).unwrap();
    f.write_all(&[0x80]).unwrap();
    f.write_all(&(40u64 << 20).to_le_bytes()).unwrap();
    f.seek(SeekFrom::Current(40 << 20)).unwrap();
    f.write_all(b"\x89MCAP0\r\n").unwrap();
    drop(f);
    let e = read(&path).unwrap_err();
    assert!(
        e.contains(&format!("offset {at}")) && e.contains("more than the 32 MiB"),
        "{e}"
    );
    let mut past = good.clone();
    past[at + 1..at + 9].copy_from_slice(&u64::MAX.to_le_bytes());
    let e = read(&write(dir.path(), "past.mcap", &past)).unwrap_err();
    assert!(
        e.contains(&format!("offset {at}")) && e.contains("past the end of the file"),
        "{e}"
    );
}

/// A device, a directory and a FIFO (which a plain open would wait on for a writer).
#[test]
fn only_a_regular_file_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("fifo.mcap");
    let c_path = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) }, 0);
    for path in [Path::new("/dev/zero"), dir.path(), &fifo] {
        let e = RecordingFile::open(path).err().unwrap().to_string();
        assert!(e.contains("not a regular file"), "{e}");
    }
}
