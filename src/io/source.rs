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
        let options = LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(RECORD_LENGTH_LIMIT);
        let mut reader = LinearReader::new_with_options(options);
        let mut head = std::mem::take(&mut self.head);
        while let Some(event) = reader.next_event() {
            match event.with_context(|| {
                format!("{}: reading stopped at byte {}", self.name, self.consumed)
            })? {
                LinearReadEvent::ReadRequest(need) => {
                    let buf = reader.insert(need);
                    let n = if !head.is_empty() {
                        let n = head.len().min(buf.len());
                        buf[..n].copy_from_slice(&head[..n]);
                        head.drain(..n);
                        n
                    } else {
                        read_some(&mut self.reader, buf)
                            .with_context(|| format!("cannot read {}", self.name))?
                    };
                    self.consumed += n as u64;
                    reader.notify_read(n);
                }
                LinearReadEvent::Record { opcode, data } => {
                    let record = mcap::parse_record(opcode, data).with_context(|| {
                        format!(
                            "{}: record with opcode 0x{opcode:02x} before byte {} does not parse",
                            self.name, self.consumed
                        )
                    })?;
                    f(record)?;
                }
            }
        }
        Ok(())
    }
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
