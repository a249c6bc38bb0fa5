//! The end of an MCAP file, read by seeking: the footer and the summary section it points at.
//!
//! The one reader of footers and summaries. [`super::source::peek_summary`] uses it to learn
//! what a log declares before the pass over it (schemas, channels, the landmark attachment);
//! [`crate::batch`] uses it to check that a previous output is complete. It reads the first 8
//! bytes, the footer and the summary section, never the data section.

use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::path::Path;

use super::MAGIC;

/// The footer record: opcode, length, `summary_start`, `summary_offset_start`, `summary_crc`.
const FOOTER_LEN: u64 = 1 + 8 + 20;
/// A summary section longer than this is not read (256 MiB).
const SUMMARY_LIMIT: u64 = 256 << 20;

/// Why a file has no readable summary section.
#[derive(Debug, thiserror::Error)]
pub enum SummaryError {
    #[error("cannot open: {0}")]
    Open(#[source] io::Error),
    #[error("cannot read: {0}")]
    Read(#[source] io::Error),
    /// Shorter than the two magics and a footer.
    #[error("truncated ({len} bytes)")]
    Truncated { len: u64 },
    /// The magic missing at the start, or the footer and magic missing at the end.
    #[error("truncated or not MCAP (no footer and magic at its end)")]
    NoFooter,
    /// A footer whose length or summary offset does not point at a summary section (also a
    /// file written without one).
    #[error("no summary section")]
    NoSummary,
}

/// The summary section of an MCAP file, with the footer that points at it.
#[derive(Debug)]
pub struct SummarySection {
    file: File,
    /// Offset of the footer record (the summary section ends there).
    pub footer_start: u64,
    /// Offset of the summary section.
    pub summary_start: u64,
    /// The footer's CRC of the summary section (0: none written).
    pub summary_crc: u32,
    /// The footer record and closing magic as read.
    footer: [u8; (FOOTER_LEN + 8) as usize],
    /// The summary section's records, `summary_start..footer_start`.
    pub bytes: Vec<u8>,
}

impl SummarySection {
    /// Reads the footer and summary section of the file at `path`, checking the magic at both
    /// ends.
    pub fn read(path: &Path) -> Result<SummarySection, SummaryError> {
        let mut file = File::open(path).map_err(SummaryError::Open)?;
        let len = file.metadata().map_err(SummaryError::Read)?.len();
        if len < 8 + FOOTER_LEN + 8 {
            return Err(SummaryError::Truncated { len });
        }
        let mut head = [0u8; 8];
        file.read_exact(&mut head).map_err(SummaryError::Read)?;
        let mut footer = [0u8; (FOOTER_LEN + 8) as usize];
        let footer_start = len - FOOTER_LEN - 8;
        file.seek(SeekFrom::Start(footer_start))
            .and_then(|_| file.read_exact(&mut footer))
            .map_err(SummaryError::Read)?;
        if &head != MAGIC
            || &footer[FOOTER_LEN as usize..] != MAGIC
            || footer[0] != mcap::records::op::FOOTER
        {
            return Err(SummaryError::NoFooter);
        }
        let u64_at = |i: usize| u64::from_le_bytes(footer[i..i + 8].try_into().expect("8 bytes"));
        let (record_len, summary_start) = (u64_at(1), u64_at(9));
        let summary_crc = u32::from_le_bytes(footer[25..29].try_into().expect("4 bytes"));
        if record_len != 20
            || summary_start < 8
            || summary_start >= footer_start
            || footer_start - summary_start > SUMMARY_LIMIT
        {
            return Err(SummaryError::NoSummary);
        }
        let mut bytes = vec![0u8; (footer_start - summary_start) as usize];
        file.seek(SeekFrom::Start(summary_start))
            .and_then(|_| file.read_exact(&mut bytes))
            .map_err(SummaryError::Read)?;
        Ok(SummarySection {
            file,
            footer_start,
            summary_start,
            summary_crc,
            footer,
            bytes,
        })
    }

    /// Whether the section matches the footer's CRC (which covers the section and the footer up
    /// to the CRC itself); true when the footer has none.
    pub fn crc_matches(&self) -> bool {
        if self.summary_crc == 0 {
            return true;
        }
        let mut h = crc32fast::Hasher::new();
        h.update(&self.bytes);
        h.update(&self.footer[..25]);
        h.finalize() == self.summary_crc
    }

    /// The section's records as `(opcode, body)`, in order.
    pub fn records(&self) -> impl Iterator<Item = (u8, &[u8])> {
        records_in(&self.bytes)
    }

    /// `len` bytes of the file from `offset` (a record the summary indexes).
    pub fn read_at(&mut self, offset: u64, len: usize) -> io::Result<Vec<u8>> {
        let mut out = vec![0u8; len];
        self.file.seek(SeekFrom::Start(offset))?;
        self.file.read_exact(&mut out)?;
        Ok(out)
    }
}

/// Splits a buffer of whole records into `(opcode, body)`, stopping at the first that does not
/// fit.
pub fn records_in(buf: &[u8]) -> impl Iterator<Item = (u8, &[u8])> {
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
