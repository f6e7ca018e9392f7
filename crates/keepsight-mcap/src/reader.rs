//! Reading a recording back: metadata, attachments, channels and messages, streamed from the
//! file with bounded memory (see [`crate::stream`]), with every problem (not an MCAP file, a
//! damaged record or chunk, a file that ends early) named with its offset.

use crate::stream::{self, Damage, End, Position};
use mcap::records::Record;
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// MCAP metadata records: record name → key → value.
pub type MetadataRecords = BTreeMap<String, BTreeMap<String, String>>;

/// Largest total of schema bytes and channel descriptions a recording may declare: 64 MiB.
/// Together with [`stream::MAX_RECORD_BYTES`] it bounds what reading a file keeps in memory.
pub const MAX_DECLARATION_BYTES: usize = 64 << 20;

/// What is wrong with a recording.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}: {reason}", path.display())]
pub struct ReadError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it (with the offset of the record, where one applies).
    pub reason: String,
}

/// One channel as recorded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedChannel {
    /// Topic.
    pub topic: String,
    /// Schema name.
    pub schema_name: String,
    /// Schema encoding.
    pub schema_encoding: String,
    /// Schema bytes (shared by the channels of one schema).
    pub schema_data: Arc<[u8]>,
    /// Message encoding.
    pub message_encoding: String,
}

/// One recorded message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedMessage {
    /// Its channel's topic.
    pub topic: String,
    /// Log time, ns.
    pub log_time_ns: u64,
    /// Publish time, ns.
    pub publish_time_ns: u64,
    /// Encoded message.
    pub data: Vec<u8>,
}

/// An attachment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedAttachment {
    /// File name.
    pub name: String,
    /// Media type.
    pub media_type: String,
    /// Content.
    pub data: Vec<u8>,
}

/// What [`RecordingFile::for_each`] hands out, in file order (data section only).
pub enum Item<'a> {
    /// A message with its channel.
    Message {
        /// Its channel.
        channel: &'a RecordedChannel,
        /// The message (its data borrowed from the reader's buffer).
        message: &'a mcap::Message<'a>,
    },
    /// A metadata record.
    Metadata(&'a mcap::records::Metadata),
    /// An attachment.
    Attachment {
        /// File name.
        name: &'a str,
        /// Media type.
        media_type: &'a str,
        /// Content.
        data: &'a [u8],
    },
}

/// How a walk over the whole file ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Walked {
    /// The channels that have messages, by channel id.
    pub channels: Vec<RecordedChannel>,
    /// The file ends with its footer and MCAP's magic (its writer finished it).
    pub finished: bool,
    /// File length, bytes.
    pub len_bytes: u64,
}

/// A recording file. Opening it reads only its first and last 8 bytes; every walk streams
/// it from disk again.
pub struct RecordingFile {
    path: PathBuf,
    len_bytes: u64,
    complete: bool,
}

impl RecordingFile {
    /// Opens `path`; anything but a regular file that starts with MCAP's magic is refused.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let error = |reason: String| ReadError {
            path: path.to_owned(),
            reason,
        };
        let (mut file, len_bytes) = open_regular(path).map_err(error)?;
        let magic_len = stream::MAGIC.len() as u64;
        let mut magic = [0u8; 8];
        let starts = len_bytes >= magic_len && file.read_exact(&mut magic).is_ok();
        if !starts || &magic != stream::MAGIC {
            return Err(error(
                "not an MCAP file (no MCAP magic at the start)".into(),
            ));
        }
        let complete = len_bytes >= 2 * magic_len
            && file.seek(SeekFrom::End(-(magic_len as i64))).is_ok()
            && file.read_exact(&mut magic).is_ok()
            && &magic == stream::MAGIC;
        Ok(RecordingFile {
            path: path.to_owned(),
            len_bytes,
            complete,
        })
    }

    fn error(&self, reason: String) -> ReadError {
        ReadError {
            path: self.path.clone(),
            reason,
        }
    }

    /// Whether the file ends with MCAP's magic (its writer finished it; a walk checks the
    /// footer before it).
    pub fn is_complete(&self) -> bool {
        self.complete
    }

    /// Size of the file, bytes.
    pub fn len_bytes(&self) -> u64 {
        self.len_bytes
    }

    /// The file path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Calls `f` with every message, metadata record and attachment of the data section, in
    /// file order. Memory: the largest record or chunk ([`stream::MAX_RECORD_BYTES`]) plus
    /// the declared schemas and channels ([`MAX_DECLARATION_BYTES`]), whatever the file's
    /// size. The first damage ends the walk with an error naming the record and its offset
    /// (the items before it were handed out); so does an error `f` returns, prefixed with
    /// where the item is. A file that ends at a record boundary with no footer is not an
    /// error here: [`Walked::finished`] says so.
    pub fn for_each(
        &self,
        mut f: impl FnMut(Item<'_>) -> Result<(), String>,
    ) -> Result<Walked, ReadError> {
        let (file, _) = open_regular(&self.path).map_err(|e| self.error(e))?;
        let mut linker = Linker::default();
        let end = stream::walk(file, self.len_bytes, self.complete, &mut |pos, record| {
            linker.take(pos, record, &mut f)
        })
        .map_err(|Damage { reason, .. }| self.error(reason))?;
        Ok(Walked {
            channels: linker.recorded.into_values().collect(),
            finished: end == End::Finished,
            len_bytes: self.len_bytes,
        })
    }

    /// Calls `f` with every message in file order, with its channel; returns the channels
    /// seen. A damaged or cut-off file yields the messages before the damage, then the
    /// error.
    pub fn for_each_message(
        &self,
        mut f: impl FnMut(&RecordedChannel, &mcap::Message<'_>),
    ) -> Result<Vec<RecordedChannel>, ReadError> {
        let walked = self.for_each(|item| {
            if let Item::Message { channel, message } = item {
                f(channel, message);
            }
            Ok(())
        })?;
        if !walked.finished {
            return Err(self.error(format!(
                "truncated at offset {}: no footer (its writer did not finish it)",
                self.len_bytes
            )));
        }
        Ok(walked.channels)
    }

    /// The metadata records by name, and the attachments, in file order (both kept in
    /// memory: for tests and small files). Stops at the first damaged record: the error says
    /// where.
    pub fn metadata_and_attachments(
        &self,
    ) -> Result<(MetadataRecords, Vec<RecordedAttachment>), ReadError> {
        let mut metadata = BTreeMap::new();
        let mut attachments = Vec::new();
        self.for_each(|item| {
            match item {
                Item::Metadata(m) => {
                    metadata.insert(m.name.clone(), m.metadata.clone());
                }
                Item::Attachment {
                    name,
                    media_type,
                    data,
                } => attachments.push(RecordedAttachment {
                    name: name.to_owned(),
                    media_type: media_type.to_owned(),
                    data: data.to_vec(),
                }),
                Item::Message { .. } => {}
            }
            Ok(())
        })?;
        Ok((metadata, attachments))
    }

    /// Every message of the topics `keep` accepts, in file order (kept in memory).
    pub fn messages(&self, keep: impl Fn(&str) -> bool) -> Result<Vec<RecordedMessage>, ReadError> {
        let mut out = Vec::new();
        self.for_each_message(|c, m| {
            if keep(&c.topic) {
                out.push(RecordedMessage {
                    topic: c.topic.clone(),
                    log_time_ns: m.log_time,
                    publish_time_ns: m.publish_time,
                    data: m.data.to_vec(),
                });
            }
        })?;
        Ok(out)
    }
}

/// Opens `path` for reading if it is a regular file; returns it and its length. Opened
/// non-blocking, so a FIFO put in its place is refused instead of waiting for a writer
/// (reads of a regular file do not block either way).
fn open_regular(path: &Path) -> Result<(File, u64), String> {
    use std::os::unix::fs::OpenOptionsExt;
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| format!("cannot read: {e}"))?;
    let meta = file.metadata().map_err(|e| format!("cannot read: {e}"))?;
    if !meta.is_file() {
        return Err("not a regular file".into());
    }
    Ok((file, meta.len()))
}

/// Links messages to their channels and schemas as the records come, within
/// [`MAX_DECLARATION_BYTES`].
#[derive(Default)]
struct Linker {
    channels: mcap::read::ChannelAccumulator<'static>,
    schemas: HashMap<u16, Arc<[u8]>>,
    declared_ids: std::collections::HashSet<(bool, u16)>,
    declared_bytes: usize,
    recorded: BTreeMap<u16, RecordedChannel>,
}

impl Linker {
    fn declare(&mut self, schema: bool, id: u16, bytes: usize) -> Result<bool, String> {
        if !self.declared_ids.insert((schema, id)) {
            return Ok(false);
        }
        self.declared_bytes = self.declared_bytes.saturating_add(bytes);
        if self.declared_bytes > MAX_DECLARATION_BYTES {
            return Err(format!(
                "the schemas and channels declared so far take more than {} MiB: not a recording this reader accepts",
                MAX_DECLARATION_BYTES >> 20
            ));
        }
        Ok(true)
    }

    fn take(
        &mut self,
        pos: Position,
        record: Record<'_>,
        f: &mut impl FnMut(Item<'_>) -> Result<(), String>,
    ) -> Result<(), String> {
        if pos.summary {
            return Ok(());
        }
        match record {
            Record::Schema { header, data } => {
                let id = header.id;
                if self.declare(true, id, data.len() + header.name.len())? {
                    self.schemas.insert(id, Arc::from(&data[..]));
                }
                self.channels
                    .add_schema(header, Cow::Owned(data.into_owned()))
                    .map_err(|e| e.to_string())
            }
            Record::Channel(c) => {
                let size = c.topic.len()
                    + c.message_encoding.len()
                    + c.metadata
                        .iter()
                        .map(|(k, v)| k.len() + v.len())
                        .sum::<usize>();
                self.declare(false, c.id, size)?;
                self.channels.add_channel(c).map_err(|e| e.to_string())
            }
            Record::Message { header, data } => self.message(header, &data, f),
            Record::Metadata(m) => f(Item::Metadata(&m)),
            Record::Attachment { header, data, .. } => f(Item::Attachment {
                name: &header.name,
                media_type: &header.media_type,
                data: &data,
            }),
            _ => Ok(()),
        }
    }

    fn message(
        &mut self,
        header: mcap::records::MessageHeader,
        data: &[u8],
        f: &mut impl FnMut(Item<'_>) -> Result<(), String>,
    ) -> Result<(), String> {
        let channel = self.channels.get(header.channel_id).ok_or_else(|| {
            format!(
                "message {} is on channel {}, which no channel record declared",
                header.sequence, header.channel_id
            )
        })?;
        let recorded = self.recorded.entry(header.channel_id).or_insert_with(|| {
            let schema = channel.schema.as_deref();
            RecordedChannel {
                topic: channel.topic.clone(),
                schema_name: schema.map_or(String::new(), |s| s.name.clone()),
                schema_encoding: schema.map_or(String::new(), |s| s.encoding.clone()),
                schema_data: schema
                    .and_then(|s| self.schemas.get(&s.id).cloned())
                    .unwrap_or_else(|| Arc::from(&[][..])),
                message_encoding: channel.message_encoding.clone(),
            }
        });
        let message = mcap::Message {
            channel,
            sequence: header.sequence,
            log_time: header.log_time,
            publish_time: header.publish_time,
            data: Cow::Borrowed(data),
        };
        f(Item::Message {
            channel: recorded,
            message: &message,
        })
        .map_err(|e| format!("{} message {}: {e}", recorded.topic, header.sequence))
    }
}
