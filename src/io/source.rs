//! Reading an MCAP log record by record, incrementally, from a file or a pipe: the mcap crate's
//! sans-I/O linear reader fed from any `Read`. Chunks are decompressed and their records yielded
//! in file order.

use anyhow::{bail, Context, Result};
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::fs::File;
use std::io::{self, BufReader, Read};
use std::path::Path;

/// The MCAP magic that starts and ends every file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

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
    pub fn open(path: &Path) -> Result<Source> {
        let (name, reader, len): (String, Box<dyn Read + Send>, Option<u64>) =
            if path == Path::new("-") {
                ("<stdin>".into(), Box::new(io::stdin()), None)
            } else {
                let file = File::open(path)
                    .with_context(|| format!("cannot open input {}", path.display()))?;
                let len = file.metadata().ok().map(|m| m.len());
                (
                    path.display().to_string(),
                    Box::new(BufReader::with_capacity(1 << 20, file)),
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
    ) -> Result<Source> {
        let mut head = Vec::with_capacity(8);
        (&mut reader)
            .take(8)
            .read_to_end(&mut head)
            .with_context(|| format!("cannot read {name}"))?;
        if head.as_slice() != MAGIC {
            bail!("{name} is not an MCAP file: it starts with {} (an MCAP file starts with 89 4D 43 41 50 30 0D 0A, \"\\x89MCAP0\\r\\n\")", describe_bytes(&head));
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
    pub fn for_each_record(&mut self, mut f: impl FnMut(Record<'_>) -> Result<()>) -> Result<()> {
        let name = self.name.clone();
        let stopped = self.read_loop(false, |opcode, data, consumed| {
            let record = mcap::parse_record(opcode, data).with_context(|| {
                format!("{name}: record with opcode 0x{opcode:02x} before byte {consumed} does not parse")
            })?;
            f(record)
        })?;
        match stopped {
            Some(why) => Err(anyhow::anyhow!(why)),
            None => Ok(()),
        }
    }

    /// Calls `f(opcode, body, offset after the record)` with every top-level record in file
    /// order, chunks undecompressed. Returns `Some(message)` when the input ended early or
    /// stopped being readable (truncated, corrupt framing): what came before was delivered.
    pub fn for_each_raw(&mut self, f: impl FnMut(u8, &[u8], u64) -> Result<()>) -> Result<Option<String>> {
        self.read_loop(true, f)
    }

    fn read_loop(
        &mut self,
        emit_chunks: bool,
        mut f: impl FnMut(u8, &[u8], u64) -> Result<()>,
    ) -> Result<Option<String>> {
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
                    return Ok(Some(format!("{}: reading stopped at byte {}: {e}", self.name, self.consumed)));
                }
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    let buf = reader.insert(need);
                    let n = if !head.is_empty() {
                        let n = head.len().min(buf.len());
                        buf[..n].copy_from_slice(&head[..n]);
                        head.drain(..n);
                        n
                    } else {
                        read_some(&mut self.reader, buf).with_context(|| format!("cannot read {}", self.name))?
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
    pub max_schema_id: u16,
    pub max_channel_id: u16,
    /// The bytes of the attachment of this name, if the summary indexes one.
    pub attachment: Option<Vec<u8>>,
}

/// Reads the footer and summary of an MCAP file, if it has them (`None` otherwise: a pipe, a
/// summary-less or truncated file). `attachment` names an attachment to fetch.
pub fn peek_summary(path: &Path, attachment: &str) -> Option<SummaryPeek> {
    use std::io::{Seek, SeekFrom};
    const FOOTER: u64 = 1 + 8 + 20;
    let mut file = File::open(path).ok()?;
    let len = file.metadata().ok()?.len();
    if len < 8 + FOOTER + 8 {
        return None;
    }
    let mut tail = [0u8; (FOOTER + 8) as usize];
    file.seek(SeekFrom::Start(len - FOOTER - 8)).ok()?;
    file.read_exact(&mut tail).ok()?;
    if &tail[FOOTER as usize..] != MAGIC || tail[0] != mcap::records::op::FOOTER {
        return None;
    }
    let summary_start = u64::from_le_bytes(tail[9..17].try_into().ok()?);
    let footer_start = len - FOOTER - 8;
    if summary_start == 0 || summary_start >= footer_start || footer_start - summary_start > 256 << 20 {
        return None;
    }
    let mut summary = vec![0u8; (footer_start - summary_start) as usize];
    file.seek(SeekFrom::Start(summary_start)).ok()?;
    file.read_exact(&mut summary).ok()?;
    let mut peek = SummaryPeek::default();
    let mut wanted = None;
    for (opcode, body) in records_in(&summary) {
        match mcap::parse_record(opcode, body) {
            Ok(Record::Schema { header, .. }) => peek.max_schema_id = peek.max_schema_id.max(header.id),
            Ok(Record::Channel(c)) => peek.max_channel_id = peek.max_channel_id.max(c.id),
            Ok(Record::AttachmentIndex(a)) if a.name == attachment && wanted.is_none() => wanted = Some(a),
            _ => {}
        }
    }
    if let Some(a) = wanted {
        if a.length < 1 << 28 && a.offset + a.length <= footer_start {
            let mut record = vec![0u8; a.length as usize];
            if file.seek(SeekFrom::Start(a.offset)).is_ok() && file.read_exact(&mut record).is_ok() {
                if let Some((opcode, body)) = records_in(&record).next() {
                    if let Ok(Record::Attachment { data, .. }) = mcap::parse_record(opcode, body) {
                        peek.attachment = Some(data.into_owned());
                    }
                }
            }
        }
    }
    Some(peek)
}

/// Splits a buffer of whole records into `(opcode, body)`, stopping at the first that does not
/// fit.
fn records_in(buf: &[u8]) -> impl Iterator<Item = (u8, &[u8])> {
    let mut pos = 0usize;
    std::iter::from_fn(move || {
        if buf.len().saturating_sub(pos) < 9 {
            return None;
        }
        let opcode = buf[pos];
        let len = u64::from_le_bytes(buf[pos + 1..pos + 9].try_into().ok()?);
        let start = pos + 9;
        if len > (buf.len() - start) as u64 {
            return None;
        }
        pos = start + len as usize;
        Some((opcode, &buf[start..pos]))
    })
}

fn read_some(r: &mut dyn Read, buf: &mut [u8]) -> io::Result<usize> {
    loop {
        match r.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            other => return other,
        }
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
