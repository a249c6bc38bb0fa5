//! Reading an MCAP log record by record, incrementally, from a file or a pipe.
//!
//! [`Source::for_each_raw`] frames the top-level records itself (opcode, length, body), so that
//! where a file is cut or damaged it knows exactly what came before: a chunk cut short gives up
//! the complete records at its start. [`Source::for_each_record`] is the mcap crate's sans-I/O
//! linear reader, chunks decompressed, for the tools that only read. [`peek_summary`] is what
//! the summary section says up front (read through [`super::summary_reader`]).

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::fs::File;
use std::io::{self, BufReader, Read};
use std::path::Path;

use super::mcap_writer::SchemaRecord;
use super::summary_reader::{records_in, SummarySection};
use super::MAGIC;

/// Why an input could not be opened or read, naming it.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error("cannot open input {}", path.display())]
    Open {
        path: std::path::PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("cannot read {name}")]
    Read {
        name: String,
        #[source]
        source: io::Error,
    },
    #[error("{name} is not an MCAP file: it starts with {head} (an MCAP file starts with 89 4D 43 41 50 30 0D 0A, \"\\x89MCAP0\\r\\n\")")]
    NotMcap { name: String, head: String },
    #[error("{name}: record with opcode 0x{opcode:02x} before byte {offset} does not parse")]
    Record {
        name: String,
        opcode: u8,
        offset: u64,
        #[source]
        source: mcap::McapError,
    },
    /// The input ended early or stopped being readable; what came before was delivered.
    #[error("{0}")]
    Stopped(String),
}

/// Upper bound on a record or decompressed chunk, so a corrupt length cannot make us allocate
/// without limit (1 GiB).
const RECORD_LENGTH_LIMIT: usize = 1 << 30;

/// An MCAP input: a name for messages and a byte stream.
pub struct Source {
    name: String,
    reader: Box<dyn Read + Send>,
    /// Total size when known (a file), for progress.
    pub len: Option<u64>,
    consumed: u64,
    head: Vec<u8>,
}

impl Source {
    /// Opens a file, or stdin for `-`. Checks the magic, so a file that is not MCAP is named
    /// as such with its first bytes.
    pub fn open(path: &Path) -> Result<Source, SourceError> {
        let (name, reader, len): (String, Box<dyn Read + Send>, Option<u64>) =
            if path == Path::new("-") {
                ("<stdin>".into(), Box::new(io::stdin()), None)
            } else {
                let file = File::open(path).map_err(|source| SourceError::Open {
                    path: path.to_path_buf(),
                    source,
                })?;
                let len = file.metadata().ok().map(|m| m.len());
                (
                    path.display().to_string(),
                    Box::new(BufReader::with_capacity(IN_BUFFER, file)),
                    len,
                )
            };
        Source::from_reader(name, reader, len)
    }

    /// An input from any byte stream (a pipe, a buffer in a test or fuzz target).
    pub fn from_reader(
        name: String,
        mut reader: Box<dyn Read + Send>,
        len: Option<u64>,
    ) -> Result<Source, SourceError> {
        let mut head = Vec::with_capacity(8);
        (&mut reader)
            .take(8)
            .read_to_end(&mut head)
            .map_err(|source| SourceError::Read {
                name: name.clone(),
                source,
            })?;
        if head.as_slice() != MAGIC {
            return Err(SourceError::NotMcap {
                name,
                head: describe_bytes(&head),
            });
        }
        Ok(Source {
            name,
            reader,
            len,
            consumed: 0,
            head,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Bytes of the input read so far.
    pub fn consumed(&self) -> u64 {
        self.consumed
    }

    /// Calls `f` with every record in file order (chunk contents in place of their chunk).
    pub fn for_each_record<E: From<SourceError>>(
        &mut self,
        mut f: impl FnMut(Record<'_>) -> Result<(), E>,
    ) -> Result<(), E> {
        let name = self.name.clone();
        let stopped = self.read_loop(false, |opcode, data, consumed| {
            let record = parse_record(opcode, data).map_err(|source| SourceError::Record {
                name: name.clone(),
                opcode,
                offset: consumed,
                source,
            })?;
            f(record)
        })?;
        match stopped {
            Some(why) => Err(SourceError::Stopped(why).into()),
            None => Ok(()),
        }
    }

    fn read_error(&self, source: io::Error) -> SourceError {
        SourceError::Read {
            name: self.name.clone(),
            source,
        }
    }

    /// Calls `f(opcode, body, offset of the record)` with every top-level record in file
    /// order, chunks undecompressed. `f` may take the body (`std::mem::take`) to keep it
    /// without a copy; the next record is read into a new buffer then. Returns `Some(message)`
    /// when the input ended early or stopped being readable (truncated, corrupt framing): what
    /// came before was delivered, including the complete records at the start of a chunk cut
    /// short (as loose records).
    pub fn for_each_raw<E: From<SourceError>>(
        &mut self,
        mut f: impl FnMut(u8, &mut Vec<u8>, u64) -> Result<(), E>,
    ) -> Result<Option<String>, E> {
        let mut pos = MAGIC.len() as u64;
        let mut body = Vec::new();
        loop {
            let mut head = [0u8; 9];
            let got = read_full(&mut self.reader, &mut head).map_err(|e| self.read_error(e))?;
            self.consumed = pos + got as u64;
            if got == 0 {
                return Ok(Some(format!(
                    "{}: the file ends at byte {pos} without a footer (truncated?)",
                    self.name
                )));
            }
            if got < head.len() {
                return Ok(Some(format!(
                    "{}: the file ends at byte {} inside a record header",
                    self.name,
                    pos + got as u64
                )));
            }
            let opcode = head[0];
            let len = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
            if len > RECORD_LENGTH_LIMIT as u64 {
                return Ok(Some(format!(
                    "{}: record at byte {pos} (opcode 0x{opcode:02x}) claims {len} bytes, more than the limit of {RECORD_LENGTH_LIMIT}: reading stopped",
                    self.name
                )));
            }
            body.clear();
            let got = read_growing(&mut self.reader, &mut body, len as usize)
                .map_err(|e| self.read_error(e))?;
            self.consumed = pos + 9 + got as u64;
            if got < len as usize {
                let mut why = format!(
                    "{}: the file ends at byte {} inside a record of {len} bytes (opcode 0x{opcode:02x}) that starts at byte {pos}",
                    self.name, self.consumed
                );
                if opcode == mcap::records::op::CHUNK {
                    let salvaged = super::chunk::salvage(&body);
                    why += &format!(
                        "; {} complete records salvaged from the chunk",
                        salvaged.len()
                    );
                    for (op, mut rec) in salvaged {
                        f(op, &mut rec, pos)?;
                    }
                }
                return Ok(Some(why));
            }
            f(opcode, &mut body, pos)?;
            pos += 9 + len;
            if opcode == mcap::records::op::FOOTER {
                let mut magic = [0u8; 8];
                let got =
                    read_full(&mut self.reader, &mut magic).map_err(|e| self.read_error(e))?;
                self.consumed = pos + got as u64;
                if got < MAGIC.len() {
                    return Ok(Some(format!(
                        "{}: the file ends at byte {} inside the closing magic after the footer at byte {pos}",
                        self.name, self.consumed
                    )));
                }
                if &magic[..] != MAGIC {
                    return Ok(Some(format!(
                        "{}: no closing magic after the footer at byte {pos}",
                        self.name
                    )));
                }
                return Ok(None);
            }
        }
    }

    fn read_loop<E: From<SourceError>>(
        &mut self,
        emit_chunks: bool,
        mut f: impl FnMut(u8, &[u8], u64) -> Result<(), E>,
    ) -> Result<Option<String>, E> {
        let options = LinearReaderOptions::default()
            .with_emit_chunks(emit_chunks)
            .with_validate_chunk_crcs(!emit_chunks)
            .with_record_length_limit(RECORD_LENGTH_LIMIT);
        let mut reader = LinearReader::new_with_options(options);
        let mut head = std::mem::take(&mut self.head);
        while let Some(event) = reader.next_event() {
            let event = match event {
                Ok(e) => e,
                Err(e) => {
                    return Ok(Some(format!(
                        "{}: reading stopped at byte {}: {e}",
                        self.name, self.consumed
                    )));
                }
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    // at most 1 MiB at a time: the reader zero-fills what it is asked to insert,
                    // so a record claiming far more than the file holds would touch all of it
                    let buf = reader.insert(need.min(1 << 20));
                    let n = if !head.is_empty() {
                        let n = head.len().min(buf.len());
                        buf[..n].copy_from_slice(&head[..n]);
                        head.drain(..n);
                        n
                    } else {
                        read_some(&mut self.reader, buf).map_err(|e| self.read_error(e))?
                    };
                    self.consumed += n as u64;
                    reader.notify_read(n);
                }
                LinearReadEvent::Record { opcode, data } => f(opcode, data, self.consumed)?,
            }
        }
        Ok(None)
    }
}

/// What the summary section of a file says up front, read by seeking to its end.
#[derive(Debug, Default)]
pub struct SummaryPeek {
    /// The summary's schema records: what the data section should declare again, before use.
    pub schemas: Vec<SchemaRecord>,
    /// The summary's channel records, likewise.
    pub channels: Vec<mcap::records::Channel>,
    /// The bytes of the attachment of this name, if the summary indexes one.
    pub attachment: Option<Vec<u8>>,
}

impl SummaryPeek {
    /// The largest schema and channel ids the summary declares (0 for none).
    pub fn max_ids(&self) -> (u16, u16) {
        let schema = self.schemas.iter().map(|s| s.id).max().unwrap_or(0);
        (
            schema,
            self.channels.iter().map(|c| c.id).max().unwrap_or(0),
        )
    }
}

/// Reads the footer and summary of an MCAP file, if it has them (`None` otherwise: a pipe, a
/// summary-less or truncated file), through [`SummarySection`]. `attachment` names an
/// attachment to fetch.
pub fn peek_summary(path: &Path, attachment: &str) -> Option<SummaryPeek> {
    peek_section(SummarySection::read(path).ok()?, attachment)
}

/// [`peek_summary`] of a log held in memory.
pub fn peek_summary_bytes(log: &[u8], attachment: &str) -> Option<SummaryPeek> {
    let section = SummarySection::read_from(std::io::Cursor::new(log), log.len() as u64).ok()?;
    peek_section(section, attachment)
}

fn peek_section<R: Read + std::io::Seek>(
    mut section: SummarySection<R>,
    attachment: &str,
) -> Option<SummaryPeek> {
    let mut peek = SummaryPeek::default();
    let mut wanted = None;
    for (opcode, body) in section.records() {
        match parse_record(opcode, body) {
            Ok(Record::Schema { header, data }) => {
                peek.schemas.push(SchemaRecord {
                    id: header.id,
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                });
            }
            Ok(Record::Channel(c)) => {
                peek.channels.push(c);
            }
            Ok(Record::AttachmentIndex(a)) if a.name == attachment && wanted.is_none() => {
                wanted = Some(a)
            }
            _ => {}
        }
    }
    if let Some(a) = wanted {
        if a.length < 1 << 28 && a.offset.saturating_add(a.length) <= section.footer_start {
            if let Ok(record) = section.read_at(a.offset, a.length as usize) {
                if let Some((opcode, body)) = records_in(&record).next() {
                    if let Ok(Record::Attachment { data, .. }) = parse_record(opcode, body) {
                        peek.attachment = Some(data.into_owned());
                    }
                }
            }
        }
    }
    Some(peek)
}

/// Input buffer size. Record headers and small records are read through it; the body of a
/// larger record (a chunk) mostly bypasses it, read straight into its own buffer.
const IN_BUFFER: usize = 64 << 10;

/// Reads until `buf` is full or the input ends; returns the bytes read.
fn read_full(r: &mut dyn Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match read_some(r, &mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// Reads up to `len` bytes into `out`, growing it as the bytes arrive (so a corrupt length
/// cannot make us allocate what the input does not hold); returns the bytes read. The bytes go
/// straight into `out`'s spare room: no zeroing first.
fn read_growing(r: &mut dyn Read, out: &mut Vec<u8>, len: usize) -> io::Result<usize> {
    const STEP: usize = 4 << 20;
    while out.len() < len {
        let start = out.len();
        let want = (len - start).min(STEP.max(start));
        out.reserve_exact(want);
        let got = (&mut *r).take(want as u64).read_to_end(out)?;
        if got < want {
            break;
        }
    }
    Ok(out.len())
}

fn read_some(r: &mut dyn Read, buf: &mut [u8]) -> io::Result<usize> {
    loop {
        match r.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            other => return other,
        }
    }
}

/// [`mcap::parse_record`] with the lengths inside the record checked first. The mcap crate
/// reserves a string's claimed length before reading it (a 40-byte Channel record claiming a
/// 0x1fffffff-byte topic allocates that much), and slices an Attachment with fewer than 4 bytes
/// after its data length with a panic. Such records fail here, with the error mcap gives for a
/// string past the end, before anything is allocated (the `mcap_read` fuzz target holds it).
pub fn parse_record(opcode: u8, body: &[u8]) -> mcap::McapResult<Record<'_>> {
    // the record nearly every chunk is made of: a fixed header and the data, read directly
    if opcode == mcap::records::op::MESSAGE && body.len() >= 22 {
        let u64_at = |i: usize| u64::from_le_bytes(body[i..i + 8].try_into().expect("8 bytes"));
        return Ok(Record::Message {
            header: mcap::records::MessageHeader {
                channel_id: u16::from_le_bytes([body[0], body[1]]),
                sequence: u32::from_le_bytes(body[2..6].try_into().expect("4 bytes")),
                log_time: u64_at(6),
                publish_time: u64_at(14),
            },
            data: std::borrow::Cow::Borrowed(&body[22..]),
        });
    }
    if let Err(Stop::PastEnd(pos)) = check_lengths(opcode, body) {
        return Err(mcap::McapError::Parse(binrw::Error::AssertFail {
            pos,
            message: format!(
                "a length at record byte {pos} reaches past the record's {} bytes",
                body.len()
            ),
        }));
    }
    mcap::parse_record(opcode, body)
}

/// Why [`check_lengths`] stopped: the record ended (mcap reports that itself) or a length field
/// claims more than is left.
enum Stop {
    End,
    PastEnd(u64),
}

/// Walks the length-prefixed fields of the records that have them, the way mcap parses them.
fn check_lengths(opcode: u8, body: &[u8]) -> Result<(), Stop> {
    use mcap::records::op;
    let mut pos = 0usize;
    let skip = |pos: &mut usize, n: usize| -> Result<(), Stop> {
        if body.len() - *pos < n {
            return Err(Stop::End);
        }
        *pos += n;
        Ok(())
    };
    let uint = |pos: &mut usize, n: usize| -> Result<u64, Stop> {
        let bytes = body.get(*pos..*pos + n).ok_or(Stop::End)?;
        *pos += n;
        Ok(bytes.iter().rev().fold(0u64, |v, &b| v << 8 | u64::from(b)))
    };
    let string = |pos: &mut usize| -> Result<(), Stop> {
        let at = *pos as u64;
        let len = uint(pos, 4)?;
        if len > (body.len() - *pos) as u64 {
            return Err(Stop::PastEnd(at));
        }
        *pos += len as usize;
        Ok(())
    };
    let string_map = |pos: &mut usize| -> Result<(), Stop> {
        let byte_len = uint(pos, 4)?;
        let start = *pos;
        while ((*pos - start) as u64) < byte_len {
            string(pos)?;
            string(pos)?;
        }
        Ok(())
    };
    let int_map = |pos: &mut usize| -> Result<(), Stop> {
        let byte_len = uint(pos, 4)?;
        let start = *pos;
        while ((*pos - start) as u64) < byte_len {
            skip(pos, 2 + 8)?;
        }
        Ok(())
    };
    match opcode {
        op::HEADER => {
            string(&mut pos)?;
            string(&mut pos)
        }
        op::SCHEMA => {
            skip(&mut pos, 2)?;
            string(&mut pos)?;
            string(&mut pos)
        }
        op::CHANNEL => {
            skip(&mut pos, 4)?;
            string(&mut pos)?;
            string(&mut pos)?;
            string_map(&mut pos)
        }
        op::CHUNK => {
            skip(&mut pos, 8 + 8 + 8 + 4)?;
            string(&mut pos)
        }
        op::CHUNK_INDEX => {
            skip(&mut pos, 8 * 4)?;
            int_map(&mut pos)?;
            skip(&mut pos, 8)?;
            string(&mut pos)
        }
        op::ATTACHMENT => {
            skip(&mut pos, 8 + 8)?;
            string(&mut pos)?;
            string(&mut pos)?;
            let at = pos as u64;
            uint(&mut pos, 8)?;
            // mcap slices the data up to 4 bytes before the end: the CRC must fit
            if body.len() - pos < 4 {
                return Err(Stop::PastEnd(at));
            }
            Ok(())
        }
        op::ATTACHMENT_INDEX => {
            skip(&mut pos, 8 * 5)?;
            string(&mut pos)?;
            string(&mut pos)
        }
        op::METADATA => {
            string(&mut pos)?;
            string_map(&mut pos)
        }
        op::METADATA_INDEX => {
            skip(&mut pos, 8 + 8)?;
            string(&mut pos)
        }
        _ => Ok(()),
    }
}

/// Hex and printable text of the first bytes of a file, for "not MCAP" messages.
pub fn describe_bytes(head: &[u8]) -> String {
    if head.is_empty() {
        return "nothing (the file is empty)".into();
    }
    let hex: Vec<String> = head.iter().map(|b| format!("{b:02X}")).collect();
    let text: String = head
        .iter()
        .map(|&b| {
            if b.is_ascii_graphic() || b == b' ' {
                b as char
            } else {
                '.'
            }
        })
        .collect();
    format!("{} (\"{}\")", hex.join(" "), text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn describes_bytes() {
        assert_eq!(describe_bytes(b"PK\x03\x04"), "50 4B 03 04 (\"PK..\")");
        assert_eq!(describe_bytes(b""), "nothing (the file is empty)");
    }
}
