//! The MCAP writer of a recording: chunked, zstd-compressed, a chunk closed at least every
//! second (so a killed writer leaves every earlier chunk readable), per-channel log times
//! that never go backwards, and byte counts per channel for the docs' table.

use crate::channels::Channel;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Longest time a chunk stays open.
pub const CHUNK_PERIOD: Duration = Duration::from_secs(1);
/// Target uncompressed chunk size: bounds the writer's memory whatever the run length.
pub const CHUNK_BYTES: u64 = 8 * 1024 * 1024;
/// zstd level of the chunks (fast: the writer must keep up with lockstep runs).
pub const ZSTD_LEVEL: u32 = 1;

/// Writing the recording failed.
#[derive(Debug, thiserror::Error)]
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
    channels: BTreeMap<Channel, ChannelState>,
    chunk_opened: Instant,
}

impl RecordingWriter {
    /// Creates `path` and announces `channels`.
    pub fn create(path: &Path, channels: &[Channel]) -> Result<Self, WriteError> {
        let err = |e: &dyn std::fmt::Display| WriteError {
            path: path.to_owned(),
            reason: e.to_string(),
        };
        let file = File::create(path).map_err(|e| err(&e))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .compression_threads(0)
            .chunk_size(Some(CHUNK_BYTES))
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
            channels: states,
            chunk_opened: Instant::now(),
        })
    }

    fn err(&self, e: &dyn std::fmt::Display) -> WriteError {
        WriteError {
            path: self.path.clone(),
            reason: e.to_string(),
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
        self.flush_if_due()
    }

    /// Closes the open chunk when it has been open for [`CHUNK_PERIOD`].
    pub fn flush_if_due(&mut self) -> Result<(), WriteError> {
        if self.chunk_opened.elapsed() >= CHUNK_PERIOD {
            self.chunk_opened = Instant::now();
            self.writer.flush().map_err(|e| self.err(&e))?;
        }
        Ok(())
    }

    /// Writes the summary and footer; returns the per-channel counts.
    pub fn finish(mut self) -> Result<BTreeMap<Channel, ChannelStats>, WriteError> {
        self.writer.finish().map_err(|e| self.err(&e))?;
        Ok(self
            .channels
            .into_iter()
            .map(|(c, s)| (c, s.stats))
            .collect())
    }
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
