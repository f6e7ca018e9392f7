//! Walking an MCAP file record by record straight from disk, for files nobody vouches for:
//! memory is bounded by the largest record, never by the file, and every problem is located.
//!
//! The top-level framing (opcode, length) is read here, so each record's offset is known and
//! its length is checked against the end of the file and [`MAX_RECORD_BYTES`] before a byte
//! of it is buffered. Chunks go to the `mcap` crate's sans-io
//! [`LinearReader`](mcap::sans_io::LinearReader) with a record length limit and chunk CRCs
//! validated before any record of the chunk is handed out; the data section and summary
//! CRCs are checked here (a recorded CRC of 0 means "not computed" in MCAP and is not checked).

use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::fmt;
use std::fs::File;
use std::io::{BufReader, Read};

/// Largest record read, and largest chunk once decompressed: 32 MiB. A keepsight chunk holds
/// at most 8 MiB plus one frame, and replay feeds frames of at most 16 MiB.
pub const MAX_RECORD_BYTES: u64 = 32 << 20;
/// MCAP's magic bytes, at both ends of a finished file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// Opcode and length in front of every record.
const FRAMING_BYTES: u64 = 9;
/// Bytes of the footer covered by the summary CRC (`summary_start`, `summary_offset_start`).
const FOOTER_CRC_PREFIX: usize = 16;

static CRC32: crc::Crc<u32, crc::Table<16>> =
    crc::Crc::<u32, crc::Table<16>>::new(&crc::CRC_32_ISO_HDLC);

/// The name of a record type, for messages.
pub fn record_kind(opcode: u8) -> String {
    let name = match opcode {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::ATTACHMENT_INDEX => "attachment index",
        op::STATISTICS => "statistics",
        op::METADATA => "metadata",
        op::METADATA_INDEX => "metadata index",
        op::SUMMARY_OFFSET => "summary offset",
        op::DATA_END => "data end",
        other => return format!("opcode 0x{other:02x}"),
    };
    name.to_owned()
}

/// Where a record is in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Position {
    /// Offset of the top-level record (the chunk, for a record inside one), bytes.
    pub offset: u64,
    /// Opcode of the record itself.
    pub opcode: u8,
    /// Index of the record inside its chunk (from 0), for a record in a chunk.
    pub in_chunk: Option<u64>,
    /// Whether the record is in the summary section (after the data end record).
    pub summary: bool,
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = record_kind(self.opcode);
        match self.in_chunk {
            Some(i) => write!(
                f,
                "{kind} record {i} of the chunk at offset {}",
                self.offset
            ),
            None => write!(f, "{kind} record at offset {}", self.offset),
        }
    }
}

/// How a walk that found no damage ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// At the footer and the end magic: the writer finished the file.
    Finished,
    /// At a record boundary with no footer (a writer that was killed): `offset` is the end.
    NoFooter {
        /// File length, bytes.
        offset: u64,
    },
}

/// Damage found by a walk, or a callback's refusal: one line, located.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// Where (a byte offset in the file).
    pub offset: u64,
    /// What is wrong, naming the record.
    pub reason: String,
}

/// What a callback gets for each record: where it is and the record, parsed and bounded.
pub type Visit<'f> = dyn FnMut(Position, Record<'_>) -> Result<(), String> + 'f;

/// Walks `file` (of `len_bytes`), calling `visit` with every record in file order, records
/// inside chunks included (a chunk is not handed out itself). `complete`: the file ends with
/// MCAP's magic, so a record running past the end is damage, not truncation.
pub fn walk(
    file: File,
    len_bytes: u64,
    complete: bool,
    visit: &mut Visit<'_>,
) -> Result<End, Damage> {
    let mut walker = Walker {
        file: BufReader::with_capacity(1 << 20, file),
        len_bytes,
        complete,
        offset: 0,
        data_crc: Some(CRC32.digest()),
        summary_crc: None,
        body: Vec::new(),
    };
    walker.start()?;
    loop {
        if walker.offset == len_bytes {
            return Ok(End::NoFooter { offset: len_bytes });
        }
        if walker.record(visit)? {
            return Ok(End::Finished);
        }
    }
}

struct Walker {
    file: BufReader<File>,
    len_bytes: u64,
    complete: bool,
    offset: u64,
    /// Over every byte before the data end record (the magic included); `None` after it.
    data_crc: Option<crc::Digest<'static, u32, crc::Table<16>>>,
    /// Over every byte after the data end record up to the footer's CRC field.
    summary_crc: Option<crc::Digest<'static, u32, crc::Table<16>>>,
    body: Vec<u8>,
}

impl Walker {
    fn damage(&self, offset: u64, reason: String) -> Damage {
        Damage { offset, reason }
    }

    fn read(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), Damage> {
        self.file
            .read_exact(buf)
            .map_err(|e| self.damage(offset, format!("cannot read at offset {offset}: {e}")))
    }

    fn hash(&mut self, bytes: &[u8]) {
        if let Some(d) = self.data_crc.as_mut() {
            d.update(bytes);
        }
        if let Some(d) = self.summary_crc.as_mut() {
            d.update(bytes);
        }
    }

    fn start(&mut self) -> Result<(), Damage> {
        let mut magic = [0u8; 8];
        if self.len_bytes < MAGIC.len() as u64 {
            return Err(self.damage(0, "not an MCAP file (no MCAP magic at the start)".into()));
        }
        self.read(0, &mut magic)?;
        if &magic != MAGIC {
            return Err(self.damage(0, "not an MCAP file (no MCAP magic at the start)".into()));
        }
        self.hash(&magic);
        self.offset = MAGIC.len() as u64;
        Ok(())
    }

    /// Reads and hands out the record at `self.offset`; true at the footer (and end magic).
    fn record(&mut self, visit: &mut Visit<'_>) -> Result<bool, Damage> {
        let offset = self.offset;
        let remaining = self.len_bytes - offset;
        if remaining < FRAMING_BYTES {
            return Err(self.damage(offset, self.short_tail(offset, remaining)));
        }
        let mut framing = [0u8; FRAMING_BYTES as usize];
        self.read(offset, &mut framing)?;
        let opcode = framing[0];
        let len = u64::from_le_bytes(framing[1..].try_into().expect("8 bytes"));
        let kind = record_kind(opcode);
        if offset == MAGIC.len() as u64 && opcode != op::HEADER {
            return Err(self.damage(
                offset,
                format!(
                    "the first record (offset {offset}) is a {kind} record, not a header: damaged"
                ),
            ));
        }
        let available = remaining - FRAMING_BYTES;
        if len > available {
            return Err(self.damage(offset, self.past_end(&kind, offset, len, available)));
        }
        if len > MAX_RECORD_BYTES {
            return Err(self.damage(
                offset,
                format!(
                    "the {kind} record at offset {offset} claims {len} bytes, more than the {} MiB a record may have: damaged",
                    MAX_RECORD_BYTES >> 20
                ),
            ));
        }
        self.offset = offset + FRAMING_BYTES + len;
        match opcode {
            op::CHUNK => {
                self.hash(&framing);
                self.chunk(offset, framing, len, visit)?;
                Ok(false)
            }
            op::DATA_END => self.data_end(offset, len, visit).map(|()| false),
            op::FOOTER => self.footer(offset, framing, len).map(|()| true),
            _ => {
                self.hash(&framing);
                self.load_body(offset, len)?;
                let body = std::mem::take(&mut self.body);
                let result = self.visit_top(offset, opcode, &body, visit);
                self.body = body;
                result.map(|()| false)
            }
        }
    }

    fn short_tail(&self, offset: u64, remaining: u64) -> String {
        if self.complete {
            format!(
                "damaged: no footer before the end magic ({remaining} bytes at offset {offset} are not a record)"
            )
        } else {
            format!(
                "truncated at offset {offset}: {remaining} bytes where a record needs at least {FRAMING_BYTES} (the file has no footer: its writer did not finish it)"
            )
        }
    }

    fn past_end(&self, kind: &str, offset: u64, len: u64, available: u64) -> String {
        if self.complete {
            format!(
                "damaged: the {kind} record at offset {offset} claims {len} bytes, past the end of the file ({available} bytes follow its header)"
            )
        } else {
            format!(
                "truncated: the {kind} record at offset {offset} needs {len} bytes, the file ends {available} bytes after its header (its writer did not finish it)"
            )
        }
    }

    /// Reads the body of the record at `offset` into `self.body` and hashes it.
    fn load_body(&mut self, offset: u64, len: u64) -> Result<(), Damage> {
        let mut body = std::mem::take(&mut self.body);
        body.clear();
        body.resize(len as usize, 0);
        let read = self.read(offset, &mut body);
        self.hash(&body);
        self.body = body;
        read
    }

    fn visit_top(
        &self,
        offset: u64,
        opcode: u8,
        body: &[u8],
        visit: &mut Visit<'_>,
    ) -> Result<(), Damage> {
        let position = Position {
            offset,
            opcode,
            in_chunk: None,
            summary: self.data_crc.is_none(),
        };
        let record = mcap::parse_record(opcode, body)
            .map_err(|e| self.damage(offset, format!("damaged {position}: {}", describe(&e))))?;
        visit(position, record)
            .map_err(|reason| self.damage(offset, format!("{position}: {reason}")))
    }

    /// Checks the data section CRC (everything before this record), then starts the summary's.
    fn data_end(&mut self, offset: u64, len: u64, visit: &mut Visit<'_>) -> Result<(), Damage> {
        let computed = match self.data_crc.take() {
            Some(d) => d.finalize(),
            None => {
                return Err(self.damage(
                    offset,
                    format!("damaged: a second data end record at offset {offset}"),
                ));
            }
        };
        self.load_body(offset, len)?;
        let body = std::mem::take(&mut self.body);
        let result = match mcap::parse_record(op::DATA_END, &body) {
            Ok(Record::DataEnd(end)) if end.data_section_crc != 0 && end.data_section_crc != computed => {
                Err(self.damage(offset, format!(
                    "damaged: the data section's CRC (in the data end record at offset {offset}) is {:08x}, its bytes give {computed:08x}: some record before it was changed",
                    end.data_section_crc
                )))
            }
            Ok(_) => self.visit_top(offset, op::DATA_END, &body, visit),
            Err(e) => Err(self.damage(offset, format!("damaged data end record at offset {offset}: {}", describe(&e)))),
        };
        self.body = body;
        self.summary_crc = Some(CRC32.digest());
        result
    }

    /// Checks the footer's summary CRC and the end magic after it.
    fn footer(&mut self, offset: u64, framing: [u8; 9], len: u64) -> Result<(), Damage> {
        if self.data_crc.is_some() {
            return Err(self.damage(
                offset,
                format!("damaged: the footer at offset {offset} has no data end record before it"),
            ));
        }
        self.hash(&framing);
        let mut body = vec![0u8; len as usize];
        self.read(offset, &mut body)?;
        let footer = match mcap::parse_record(op::FOOTER, &body) {
            Ok(Record::Footer(f)) => f,
            Ok(_) | Err(_) => {
                return Err(self.damage(
                    offset,
                    format!("damaged footer at offset {offset}: {len} bytes"),
                ));
            }
        };
        let mut summary = self.summary_crc.take().expect("set at the data end record");
        summary.update(&body[..FOOTER_CRC_PREFIX]);
        let computed = summary.finalize();
        if footer.summary_crc != 0 && footer.summary_crc != computed {
            return Err(self.damage(offset, format!(
                "damaged: the summary's CRC (in the footer at offset {offset}) is {:08x}, its bytes give {computed:08x}: the summary or the footer was changed",
                footer.summary_crc
            )));
        }
        let end = self.offset;
        let tail = self.len_bytes - end;
        let mut magic = [0u8; 8];
        if tail < MAGIC.len() as u64 {
            return Err(self.damage(end, format!("truncated: the file ends {tail} bytes after the footer, inside the end magic at offset {end}")));
        }
        self.read(end, &mut magic)?;
        if &magic != MAGIC {
            return Err(self.damage(
                end,
                format!("damaged: no MCAP magic after the footer (offset {end})"),
            ));
        }
        if tail > MAGIC.len() as u64 {
            return Err(self.damage(
                end,
                format!(
                    "damaged: {} bytes after the end magic at offset {end}",
                    tail - MAGIC.len() as u64
                ),
            ));
        }
        Ok(())
    }

    /// Streams the chunk at `offset` (body `len` bytes) through the `mcap` crate's sans-io
    /// reader: its CRC is checked before any record is handed out, each record is bounded.
    fn chunk(
        &mut self,
        offset: u64,
        framing: [u8; 9],
        len: u64,
        visit: &mut Visit<'_>,
    ) -> Result<(), Damage> {
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true)
                .with_prevalidate_chunk_crcs(true)
                .with_record_length_limit(MAX_RECORD_BYTES as usize),
        );
        let mut framing_left: &[u8] = &framing;
        let mut body_left = len;
        let mut index = 0u64;
        let summary = self.data_crc.is_none();
        while let Some(event) = reader.next_event() {
            let event = event.map_err(|e| {
                self.damage(
                    offset,
                    format!("damaged chunk at offset {offset}: {}", describe(&e)),
                )
            })?;
            match event {
                LinearReadEvent::ReadRequest(need) if !framing_left.is_empty() => {
                    let n = need.min(framing_left.len());
                    reader.insert(n).copy_from_slice(&framing_left[..n]);
                    reader.notify_read(n);
                    framing_left = &framing_left[n..];
                }
                LinearReadEvent::ReadRequest(need) => {
                    let n = (need as u64).min(body_left) as usize;
                    let buf = reader.insert(n);
                    self.file.read_exact(buf).map_err(|e| Damage {
                        offset,
                        reason: format!("cannot read the chunk at offset {offset}: {e}"),
                    })?;
                    if let Some(d) = self.data_crc.as_mut() {
                        d.update(buf);
                    }
                    if let Some(d) = self.summary_crc.as_mut() {
                        d.update(buf);
                    }
                    reader.notify_read(n);
                    body_left -= n as u64;
                }
                LinearReadEvent::Record { opcode, data } => {
                    let position = Position {
                        offset,
                        opcode,
                        in_chunk: Some(index),
                        summary,
                    };
                    index += 1;
                    in_chunk(position, opcode, data, visit)
                        .map_err(|reason| Damage { offset, reason })?;
                }
            }
        }
        if body_left > 0 {
            return Err(self.damage(
                offset,
                format!(
                    "damaged chunk at offset {offset}: {body_left} bytes of it after its records"
                ),
            ));
        }
        Ok(())
    }
}

/// Parses and hands out one record found inside a chunk.
fn in_chunk(
    position: Position,
    opcode: u8,
    data: &[u8],
    visit: &mut Visit<'_>,
) -> Result<(), String> {
    if matches!(opcode, op::HEADER | op::FOOTER | op::CHUNK | op::DATA_END) {
        return Err(format!(
            "damaged {position}: a chunk cannot hold a {} record",
            record_kind(opcode)
        ));
    }
    let record = mcap::parse_record(opcode, data)
        .map_err(|e| format!("damaged {position}: {}", describe(&e)))?;
    visit(position, record).map_err(|reason| format!("{position}: {reason}"))
}

/// One phrase for what the `mcap` crate found wrong.
fn describe(e: &mcap::McapError) -> String {
    use mcap::McapError as E;
    let text = match e {
        E::BadChunkCrc { saved, calculated } => format!(
            "its CRC is {saved:08x}, its content gives {calculated:08x}: the chunk or its CRC was changed"
        ),
        E::DecompressionError(why) => format!("cannot decompress it: {why}"),
        E::RecordTooLarge { len, .. } => format!(
            "it holds a record of {len} bytes, more than the {} MiB a record may have",
            MAX_RECORD_BYTES >> 20
        ),
        E::ChunkTooLarge(n) => format!(
            "it claims {n} bytes, more than the {} MiB a chunk may have",
            MAX_RECORD_BYTES >> 20
        ),
        E::BadChunkLength { header, available } => {
            format!("its header claims {header} bytes of data, the record has {available}")
        }
        E::UnexpectedEoc => "a record in it runs past its end".into(),
        E::UnexpectedEof => "it ends inside a record".into(),
        E::UnsupportedCompression(c) => format!("unknown compression `{c}`"),
        E::Parse(inner) => format!("cannot parse it ({inner})"),
        other => other.to_string(),
    };
    one_line(&text)
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
