//! Reading an MCAP file record by record from its start, without its summary, so a file
//! whose recorder was killed reads up to its last whole record. Every error names the file
//! and the byte offset of the record where reading stopped; a salvaging reader instead skips
//! the damage and reads on (see [`crate::salvage`]).
//!
//! The framing (opcode, length, body) is walked here so the offsets are known and so a
//! length that runs past the end is caught before anything is allocated; records are parsed
//! by the mcap crate. Chunks are decompressed here and their CRC checked before any record
//! inside is parsed: garbage never reaches a parser.

use crate::error::RecordError;
use crate::salvage::{Salvage, SalvageReport, Tail};
use mcap::records::{op, ChunkHeader, Record};
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A schema as recorded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// A channel as recorded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
    pub schema: Option<Arc<SchemaInfo>>,
}

/// A message as recorded.
#[derive(Debug, Clone)]
pub struct MessageEntry {
    pub channel: Arc<ChannelInfo>,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
    /// Byte offset of the record that holds it (the message itself, or its chunk).
    pub offset: u64,
}

/// What the data section holds, in file order.
#[derive(Debug, Clone)]
pub enum Entry {
    Metadata {
        name: String,
        entries: BTreeMap<String, String>,
    },
    Message(MessageEntry),
}

/// The most a chunk may say it holds uncompressed: a corrupt length must not make the
/// reader allocate the machine's memory. Our chunks close at 1 MiB plus one message.
pub(crate) const MAX_CHUNK_BYTES: u64 = 256 << 20;
const MAGIC: &[u8] = mcap::MAGIC;

/// Streams the data section of an MCAP file.
pub struct McapReader {
    path: PathBuf,
    file: BufReader<File>,
    len: u64,
    offset: u64,
    schemas: HashMap<u16, Arc<SchemaInfo>>,
    channels: HashMap<u16, Arc<ChannelInfo>>,
    pending: VecDeque<Entry>,
    /// Past the data section (data end, summary, footer): no more entries.
    data_ended: bool,
    done: bool,
    /// Messages handed out so far.
    messages_read: u64,
    /// Reading past damage: what was skipped.
    salvage: Option<Salvage>,
}

impl McapReader {
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let io = |source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        let mut reader = Self {
            path: path.to_path_buf(),
            file: BufReader::new(file),
            len,
            offset: 0,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            pending: VecDeque::new(),
            data_ended: false,
            done: false,
            messages_read: 0,
            salvage: None,
        };
        let mut magic = [0u8; 8];
        if len < MAGIC.len() as u64 || {
            reader.read_exact(&mut magic)?;
            magic != MAGIC
        } {
            return Err(RecordError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        Ok(reader)
    }

    /// Opens `path` to read past damage: a record that cannot be read is skipped up to the
    /// next chunk that reads whole, and reported by [`McapReader::into_salvage_report`]
    /// instead of ending the entries.
    pub fn open_salvaging(path: &Path) -> Result<Self, RecordError> {
        let mut reader = Self::open(path)?;
        let tail = Tail::read(&mut reader.file, reader.len);
        let start = reader.offset;
        reader
            .file
            .seek(SeekFrom::Start(start))
            .map_err(|source| RecordError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        // The summary repeats every schema and channel: with them, the chunks after a damaged
        // one still name channels that are known. One that does not parse is left out.
        for (opcode, body) in tail.summary.iter().flat_map(|s| &s.definitions) {
            let _ = Self::take(&mut reader, start, *opcode, body);
        }
        reader.salvage = Some(Salvage::new(tail));
        Ok(reader)
    }

    /// For a salvaging reader, what it skipped; complete once the entries have run out.
    pub fn into_salvage_report(self) -> Option<SalvageReport> {
        let (read, ended) = (self.messages_read, self.done);
        self.salvage.map(|s| s.report(read, ended))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Bytes of the file read so far.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    fn read_exact(&mut self, buf: &mut [u8]) -> Result<(), RecordError> {
        self.file
            .read_exact(buf)
            .map_err(|source| RecordError::Io {
                path: self.path.clone(),
                source,
            })?;
        self.offset += buf.len() as u64;
        Ok(())
    }

    fn truncated(&self, offset: u64, reason: String) -> RecordError {
        RecordError::Truncated {
            path: self.path.clone(),
            offset,
            reason,
        }
    }

    fn corrupt(&self, offset: u64, reason: impl ToString) -> RecordError {
        RecordError::Corrupt {
            path: self.path.clone(),
            offset,
            reason: reason.to_string(),
        }
    }

    /// The next top-level record: its offset, opcode and body; None at the end of the file.
    fn next_record(&mut self) -> Result<Option<(u64, u8, Vec<u8>)>, RecordError> {
        let start = self.offset;
        let left = self.len - start;
        if left == 0 {
            return Ok(None);
        }
        if left < 9 {
            return Err(
                self.truncated(start, format!("{left} bytes left, a record header takes 9"))
            );
        }
        let mut head = [0u8; 9];
        self.read_exact(&mut head)?;
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&head[1..]);
        let len = u64::from_le_bytes(len_bytes);
        // The mcap writer streams a chunk into the file behind a placeholder length that it
        // fills in when the chunk closes.
        if len == u64::MAX && head[0] == op::CHUNK {
            return Err(self.truncated(
                start,
                "a chunk that was still being written (its length was never filled in)".into(),
            ));
        }
        if len > left - 9 {
            return Err(self.truncated(
                start,
                format!(
                    "record 0x{:02x} says it has {len} bytes, {} are left",
                    head[0],
                    left - 9
                ),
            ));
        }
        // `len` fits in what is left of the file, so this allocation is bounded by its size.
        let mut body = vec![0u8; len as usize];
        self.read_exact(&mut body)?;
        Ok(Some((start, head[0], body)))
    }

    /// Parses a schema, channel or message record (top level or from a chunk) at `offset`.
    fn take(&mut self, offset: u64, opcode: u8, body: &[u8]) -> Result<(), RecordError> {
        match mcap::parse_record(opcode, body).map_err(|e| self.corrupt(offset, e))? {
            Record::Schema { header, data } => {
                let schema = SchemaInfo {
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                };
                self.schemas.insert(header.id, Arc::new(schema));
            }
            Record::Channel(c) => {
                let schema = match c.schema_id {
                    0 => None,
                    id => Some(self.schemas.get(&id).cloned().ok_or_else(|| {
                        self.corrupt(
                            offset,
                            format!("channel '{}' names unknown schema {id}", c.topic),
                        )
                    })?),
                };
                let channel = ChannelInfo {
                    id: c.id,
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                    schema,
                };
                self.channels.insert(c.id, Arc::new(channel));
            }
            Record::Message { header, data } => {
                let channel = self
                    .channels
                    .get(&header.channel_id)
                    .cloned()
                    .ok_or_else(|| {
                        self.corrupt(
                            offset,
                            format!("message on unknown channel {}", header.channel_id),
                        )
                    })?;
                self.pending.push_back(Entry::Message(MessageEntry {
                    channel,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: data.into_owned(),
                    offset,
                }));
            }
            _ => {}
        }
        Ok(())
    }

    /// Decompresses a chunk, checks its CRC and framing, then takes the records inside.
    fn take_chunk(&mut self, offset: u64, body: &[u8]) -> Result<(), RecordError> {
        let content = chunk_records(body)
            .map_err(|reason| self.corrupt(offset, format!("chunk: {reason}")))?;
        let mut rest = &content[..];
        while let Some((opcode, record, tail)) = split_record(rest) {
            if matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
                self.take(offset, opcode, record)?;
            }
            rest = tail;
        }
        if let Some(salvage) = &mut self.salvage {
            salvage.chunk_read(offset);
        }
        Ok(())
    }

    fn step(&mut self) -> Result<(), RecordError> {
        let Some((offset, opcode, body)) = self.next_record()? else {
            return Err(self.truncated(
                self.offset,
                "the file ends without the MCAP footer: the recording did not finish".into(),
            ));
        };
        match opcode {
            op::FOOTER => {
                let mut magic = [0u8; 8];
                if self.len - self.offset < 8 || {
                    self.read_exact(&mut magic)?;
                    magic != MAGIC
                } {
                    return Err(
                        self.truncated(self.offset, "no MCAP magic after the footer".into())
                    );
                }
                self.done = true;
            }
            // After the data end comes the summary, which repeats what was read.
            op::DATA_END => self.data_ended = true,
            _ if self.data_ended => {}
            op::CHUNK => self.take_chunk(offset, &body)?,
            op::SCHEMA | op::CHANNEL | op::MESSAGE => self.take(offset, opcode, &body)?,
            op::METADATA => {
                if let Record::Metadata(m) =
                    mcap::parse_record(opcode, &body).map_err(|e| self.corrupt(offset, e))?
                {
                    self.pending.push_back(Entry::Metadata {
                        name: m.name,
                        entries: m.metadata,
                    });
                }
            }
            // Header, indexes, statistics, attachments, records of later versions: nothing the
            // replay needs, and not parsed, so their damage cannot stop a replay.
            _ => {}
        }
        Ok(())
    }
}

impl Iterator for McapReader {
    type Item = Result<Entry, RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(entry) = self.pending.pop_front() {
                self.messages_read += u64::from(matches!(entry, Entry::Message(_)));
                return Some(Ok(entry));
            }
            if self.done {
                return None;
            }
            let start = self.offset;
            let Err(e) = self.step() else {
                continue;
            };
            // A chunk is kept whole or not at all.
            self.pending.clear();
            let Some(salvage) = &mut self.salvage else {
                // An error ends the stream: nothing after a damaged record is trusted.
                self.done = true;
                return Some(Err(e));
            };
            match salvage.skip(&mut self.file, self.len, start, self.data_ended, e) {
                Some(resume) => self.offset = resume,
                None => self.done = true,
            }
        }
    }
}

/// Splits the first record (opcode, body) off `bytes`; None when it runs past the end.
pub(crate) fn split_record(bytes: &[u8]) -> Option<(u8, &[u8], &[u8])> {
    let (&opcode, rest) = bytes.split_first()?;
    let len_bytes: [u8; 8] = rest.get(..8)?.try_into().ok()?;
    let len = usize::try_from(u64::from_le_bytes(len_bytes)).ok()?;
    let rest = &rest[8..];
    (len <= rest.len()).then(|| (opcode, &rest[..len], &rest[len..]))
}

/// A chunk's records (`body` is the chunk record's content): decompressed, their CRC checked,
/// each framed within the chunk. The error says what is wrong.
pub(crate) fn chunk_records(body: &[u8]) -> Result<Vec<u8>, String> {
    let Record::Chunk { header, data } =
        mcap::parse_record(op::CHUNK, body).map_err(|e| e.to_string())?
    else {
        return Err("not a chunk".into());
    };
    let content = decompress(&header, &data)?;
    let mut rest = &content[..];
    while !rest.is_empty() {
        let (_, _, tail) = split_record(rest)
            .ok_or_else(|| "a record inside runs past the chunk's end".to_string())?;
        rest = tail;
    }
    Ok(content)
}

fn decompress(header: &ChunkHeader, data: &[u8]) -> Result<Vec<u8>, String> {
    if header.uncompressed_size > MAX_CHUNK_BYTES {
        return Err(format!(
            "says it holds {} bytes uncompressed, more than the {MAX_CHUNK_BYTES} this reader accepts",
            header.uncompressed_size
        ));
    }
    let size = header.uncompressed_size as usize;
    let content = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size).map_err(|e| format!("zstd: {e}"))?,
        other => {
            return Err(format!(
                "compression '{other}' is not supported (zstd or none)"
            ))
        }
    };
    if content.len() != size {
        return Err(format!(
            "holds {} bytes uncompressed, its header says {size}",
            content.len()
        ));
    }
    // A CRC of 0 means none was computed (the spec's convention).
    let crc = crc32fast::hash(&content);
    if header.uncompressed_crc != 0 && crc != header.uncompressed_crc {
        return Err(format!(
            "CRC {crc:08x} of the uncompressed records, the header says {:08x}",
            header.uncompressed_crc
        ));
    }
    Ok(content)
}
