//! The MCAP writer of a recording: chunked, zstd-compressed, a chunk closed at least every
//! second (so a killed writer leaves every earlier chunk readable), per-channel log times
//! that never go backwards, and byte counts per channel for the docs' table. A recording
//! whose writing fails (a full disk) is cut after its last complete chunk and closed
//! ([`RecordingWriter::abandon`]), so it reads up to there.

use crate::channels::Channel;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Longest time a chunk stays open.
pub const CHUNK_PERIOD: Duration = Duration::from_secs(1);
/// Target uncompressed chunk size: bounds the writer's memory whatever the run length.
pub const CHUNK_BYTES: u64 = 8 * 1024 * 1024;
/// zstd level of the chunks (fast: the writer must keep up with lockstep runs).
pub const ZSTD_LEVEL: u32 = 1;

/// Writing the recording failed.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{}: {reason}", path.display())]
pub struct WriteError {
    /// The recording.
    pub path: PathBuf,
    /// What went wrong.
    pub reason: String,
}

/// Per-channel counts of a finished recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChannelStats {
    /// Messages written.
    pub messages: u64,
    /// Encoded message bytes (before chunk compression).
    pub bytes: u64,
}

struct ChannelState {
    id: u16,
    sequence: u32,
    last_log_ns: u64,
    stats: ChannelStats,
}

/// An open recording.
pub struct RecordingWriter {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    /// The same open file (shared offset): where the written records end, and the handle
    /// that cuts and closes the file after a failed write.
    file: File,
    /// File length after the last record known to be complete on disk (the end of the last
    /// closed chunk and its indexes).
    complete_len: u64,
    /// Message bytes in the open chunk (before compression).
    chunk_bytes: u64,
    channels: BTreeMap<Channel, ChannelState>,
    chunk_opened: Instant,
}

/// How an abandoned recording was left ([`RecordingWriter::abandon`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Abandoned {
    /// Bytes of complete records kept (the file's length before its closing records).
    pub kept_bytes: u64,
    /// The closing records (data end, footer, magic) fit; without them the file ends after
    /// its last complete chunk, as a killed writer leaves it.
    pub closed: bool,
}

impl RecordingWriter {
    /// Creates `path` and announces `channels`.
    pub fn create(path: &Path, channels: &[Channel]) -> Result<Self, WriteError> {
        let err = |e: &dyn std::error::Error| WriteError {
            path: path.to_owned(),
            reason: with_sources(e),
        };
        let file = File::create(path).map_err(|e| err(&e))?;
        let shared = file.try_clone().map_err(|e| err(&e))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .compression_threads(0)
            // Chunks are closed here (`close_chunk`), by size or age, so that the end of
            // every complete chunk is known.
            .chunk_size(None)
            .profile("")
            .library(format!("keepsight {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| err(&e))?;
        let mut states = BTreeMap::new();
        for &c in channels {
            let spec = c.spec();
            let schema = writer
                .add_schema(&spec.schema_name, &spec.schema_encoding, &spec.schema_data)
                .map_err(|e| err(&e))?;
            let id = writer
                .add_channel(schema, spec.topic, &spec.message_encoding, &BTreeMap::new())
                .map_err(|e| err(&e))?;
            states.insert(
                c,
                ChannelState {
                    id,
                    sequence: 0,
                    last_log_ns: 0,
                    stats: ChannelStats::default(),
                },
            );
        }
        Ok(RecordingWriter {
            path: path.to_owned(),
            writer,
            file: shared,
            complete_len: 0,
            chunk_bytes: 0,
            channels: states,
            chunk_opened: Instant::now(),
        })
    }

    fn err(&self, e: &dyn std::error::Error) -> WriteError {
        WriteError {
            path: self.path.clone(),
            reason: with_sources(e),
        }
    }

    /// Writes a metadata record.
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), WriteError> {
        let m = mcap::records::Metadata {
            name: name.to_owned(),
            metadata: entries,
        };
        self.writer.write_metadata(&m).map_err(|e| self.err(&e))
    }

    /// Attaches a file.
    pub fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        time_ns: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        let a = mcap::Attachment {
            log_time: time_ns,
            create_time: time_ns,
            name: name.to_owned(),
            media_type: media_type.to_owned(),
            data: std::borrow::Cow::Borrowed(data),
        };
        self.writer.attach(&a).map_err(|e| self.err(&e))
    }

    /// Writes one message; a log time earlier than the channel's previous one is raised to
    /// it, so every channel's log times are non-decreasing. A channel the recording did not
    /// announce is ignored.
    pub fn write(
        &mut self,
        channel: Channel,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        let Some(state) = self.channels.get_mut(&channel) else {
            return Ok(());
        };
        let log_time = log_time_ns.max(state.last_log_ns);
        state.last_log_ns = log_time;
        let header = mcap::records::MessageHeader {
            channel_id: state.id,
            sequence: state.sequence,
            log_time,
            publish_time: publish_time_ns,
        };
        state.sequence = state.sequence.wrapping_add(1);
        state.stats.messages += 1;
        state.stats.bytes += data.len() as u64;
        let result = self.writer.write_to_known_channel(&header, data);
        result.map_err(|e| self.err(&e))?;
        self.chunk_bytes += data.len() as u64;
        if self.chunk_bytes >= CHUNK_BYTES {
            self.close_chunk()
        } else {
            self.flush_if_due()
        }
    }

    /// Closes the open chunk when it has been open for [`CHUNK_PERIOD`].
    pub fn flush_if_due(&mut self) -> Result<(), WriteError> {
        if self.chunk_opened.elapsed() >= CHUNK_PERIOD {
            self.close_chunk()?;
        }
        Ok(())
    }

    /// Closes the open chunk and hands every byte to the file: what is written so far is
    /// complete, and [`Self::abandon`] keeps it.
    pub fn close_chunk(&mut self) -> Result<(), WriteError> {
        self.chunk_opened = Instant::now();
        self.chunk_bytes = 0;
        self.writer.flush().map_err(|e| self.err(&e))?;
        // The mcap writer's stream is flushed through to the file, whose offset is shared.
        self.complete_len = self.file.stream_position().map_err(|e| self.err(&e))?;
        Ok(())
    }

    /// Ends a recording whose writing failed, without writing anything more through the
    /// MCAP writer: what was not complete on disk (the open chunk, the buffer) is dropped,
    /// the file is cut after the last complete chunk and closed with an empty summary (a
    /// data-end record, a footer without summary, the closing magic, as the MCAP
    /// specification allows), so a reader reads every complete chunk. When even those 50
    /// bytes do not fit, the file ends after the last complete chunk (a reader that
    /// tolerates a missing end reads it, as a killed writer's file). Returns the per-channel
    /// counts of what was handed to the writer and how the file was left.
    pub fn abandon(
        self,
    ) -> (
        BTreeMap<Channel, ChannelStats>,
        Result<Abandoned, WriteError>,
    ) {
        let RecordingWriter {
            path,
            writer,
            mut file,
            complete_len,
            channels,
            ..
        } = self;
        let stats = channels.into_iter().map(|(c, s)| (c, s.stats)).collect();
        // `into_inner` does not write a summary; `into_parts` drops the buffer unwritten.
        let (inner, _unwritten) = writer.into_inner().into_parts();
        drop(inner);
        let err = |e: std::io::Error| WriteError {
            path: path.clone(),
            reason: format!("cannot close the recording after its last complete chunk: {e}"),
        };
        let cut = file
            .set_len(complete_len)
            .and_then(|()| file.seek(SeekFrom::Start(complete_len)));
        if let Err(e) = cut {
            return (stats, Err(err(e)));
        }
        // Nothing complete (not even the header): nothing to close.
        let end = closing_records();
        let closed =
            complete_len > 0 && file.write_all(&end).and_then(|()| file.sync_all()).is_ok();
        if !closed && let Err(e) = file.set_len(complete_len).and_then(|()| file.sync_all()) {
            return (stats, Err(err(e)));
        }
        let kept_bytes = complete_len;
        (stats, Ok(Abandoned { kept_bytes, closed }))
    }

    /// Writes the summary and footer; returns the per-channel counts. When that fails, the
    /// file is cut and closed after its last complete chunk as by [`Self::abandon`].
    pub fn finish(mut self) -> Result<BTreeMap<Channel, ChannelStats>, WriteError> {
        let done = self.close_chunk().and_then(|()| {
            let summary = self.writer.finish();
            summary.map(|_| ()).map_err(|e| self.err(&e))
        });
        if let Err(e) = done {
            if let (_, Err(close)) = self.abandon() {
                tracing::error!(error = %close, "the partial recording");
            }
            return Err(e);
        }
        Ok(self
            .channels
            .into_iter()
            .map(|(c, s)| (c, s.stats))
            .collect())
    }
}
/// `e` and its sources, so that the operating system's reason is named ("I/O error ...: No
/// space left on device (os error 28)").
fn with_sources(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

/// The records that close an MCAP file without a summary section: a data-end record (no
/// data section CRC: 0), a footer with no summary (offsets 0, CRC 0) and the magic.
fn closing_records() -> Vec<u8> {
    let mut out = Vec::with_capacity(50);
    out.push(mcap::records::op::DATA_END);
    out.extend_from_slice(&4u64.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.push(mcap::records::op::FOOTER);
    out.extend_from_slice(&20u64.to_le_bytes());
    out.extend_from_slice(&[0; 20]);
    out.extend_from_slice(mcap::MAGIC);
    out
}

/// Where channel messages go: the MCAP file ([`RecordingWriter`]) or a live view, so both
/// get the same encoding of the same channel set.
pub trait ChannelSink {
    /// Writes one message of `channel`.
    fn write(
        &mut self,
        channel: Channel,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), WriteError>;
}

impl ChannelSink for RecordingWriter {
    fn write(
        &mut self,
        c: Channel,
        log_ns: u64,
        publish_ns: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        RecordingWriter::write(self, c, log_ns, publish_ns, data)
    }
}

/// Why `path` cannot be a `--record` file (it must name a `.mcap` file in an existing
/// directory, for a five-process run), or `Ok`.
pub fn check_record_path(path: &Path, in_process: bool) -> Result<(), &'static str> {
    if in_process {
        return Err("records the five-process run; drop --in-process");
    }
    if path.extension().is_none_or(|e| e != "mcap") {
        return Err("expected a .mcap file");
    }
    if path.is_dir() {
        return Err("is a directory, expected a .mcap file");
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    if parent.is_some_and(|p| !p.is_dir()) {
        return Err("its directory does not exist");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every message of `path` as the `mcap` crate's own reader streams it (it checks the
    /// magic at both ends and each chunk's CRC); panics on any damage.
    fn messages(path: &Path) -> Vec<Vec<u8>> {
        let bytes = std::fs::read(path).unwrap();
        mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap().data.into_owned())
            .collect()
    }

    fn message(i: usize, len: usize) -> Vec<u8> {
        let mut m = format!("message {i} ").into_bytes();
        m.resize(len, b'x');
        m
    }

    #[test]
    fn an_abandoned_recording_reads_up_to_its_last_complete_chunk() {
        let dir = tempfile::tempdir().unwrap();
        // An open chunk small enough to stay in the buffer, and one so large (incompressible
        // bytes beyond the buffer) that part of it reached the file before the failure.
        for (name, open_len) in [("buffered", 100usize), ("partial", 2 << 20)] {
            let path = dir.path().join(format!("{name}.mcap"));
            let mut w = RecordingWriter::create(&path, &[Channel::RawState]).unwrap();
            w.close_chunk().unwrap();
            for i in 0..10 {
                w.write(Channel::RawState, i, i, &message(i as usize, 64))
                    .unwrap();
            }
            w.close_chunk().unwrap();
            let kept = std::fs::metadata(&path).unwrap().len();
            let mut noise = 0x2545_f491_4f6c_dd1du64;
            let open: Vec<u8> = (0..open_len)
                .map(|_| {
                    noise ^= noise << 13;
                    noise ^= noise >> 7;
                    noise ^= noise << 17;
                    noise as u8
                })
                .collect();
            for i in 10..13 {
                w.write(Channel::RawState, i, i, &open).unwrap();
            }
            let (stats, left) = w.abandon();
            let left = left.unwrap();
            assert_eq!(
                left,
                Abandoned {
                    kept_bytes: kept,
                    closed: true
                },
                "{name}"
            );
            assert_eq!(stats[&Channel::RawState].messages, 13, "{name}");
            assert_eq!(std::fs::metadata(&path).unwrap().len(), kept + 50, "{name}");
            let read = messages(&path);
            assert_eq!(
                read.len(),
                10,
                "{name}: the closed chunk, nothing of the open one"
            );
            assert_eq!(read[9], message(9, 64));
        }
    }

    #[test]
    fn a_finished_recording_keeps_every_message() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("whole.mcap");
        let mut w = RecordingWriter::create(&path, &[Channel::RawState]).unwrap();
        // Enough to close chunks by size on the way.
        let big = message(0, 1 << 20);
        for i in 0..20 {
            w.write(Channel::RawState, i, i, &big).unwrap();
        }
        w.finish().unwrap();
        assert_eq!(messages(&path).len(), 20);
    }
}
