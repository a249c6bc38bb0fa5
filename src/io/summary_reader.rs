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

/// The summary section of an MCAP file (or of any seekable bytes, `R`), with the footer that
/// points at it.
#[derive(Debug)]
pub struct SummarySection<R = File> {
    file: R,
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
        let file = File::open(path).map_err(SummaryError::Open)?;
        let len = file.metadata().map_err(SummaryError::Read)?.len();
        SummarySection::read_from(file, len)
    }
}

impl<R: Read + Seek> SummarySection<R> {
    /// Reads the footer and summary section of the `len` bytes of `file`, checking the magic at
    /// both ends.
    pub fn read_from(mut file: R, len: u64) -> Result<SummarySection<R>, SummaryError> {
        if len < 8 + FOOTER_LEN + 8 {
            return Err(SummaryError::Truncated { len });
        }
        file.seek(SeekFrom::Start(0)).map_err(SummaryError::Read)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::mcap_writer::{McapWriter, SchemaRecord};
    use mcap::records::{op, Channel, MessageHeader};

    /// A small file from posefix's writer: one schema, one channel, three messages, an
    /// attachment.
    fn file() -> Vec<u8> {
        let mut out = McapWriter::new(Vec::new(), "ros2", "test").unwrap();
        out.schema(SchemaRecord {
            id: 1,
            name: "T".into(),
            encoding: "ros2msg".into(),
            data: b"uint8 b".to_vec(),
        })
        .unwrap();
        out.channel(Channel {
            id: 1,
            schema_id: 1,
            topic: "/t".into(),
            message_encoding: "cdr".into(),
            metadata: Default::default(),
        })
        .unwrap();
        for i in 0..3u64 {
            let h = MessageHeader {
                channel_id: 1,
                sequence: i as u32,
                log_time: i,
                publish_time: i,
            };
            out.message(&h, &[i as u8]).unwrap();
        }
        out.attach(0, 0, "a.json", "application/json", b"{}")
            .unwrap();
        out.finish().unwrap().0
    }

    fn read(name: &str, bytes: &[u8]) -> Result<SummarySection, SummaryError> {
        let path = std::env::temp_dir().join(format!(
            "posefix-summary-reader-{}-{name}.mcap",
            std::process::id()
        ));
        std::fs::write(&path, bytes).unwrap();
        let section = SummarySection::read(&path);
        std::fs::remove_file(&path).unwrap();
        section
    }

    #[test]
    fn reads_the_summary_of_a_whole_file() {
        let bytes = file();
        let mut s = read("whole", &bytes).unwrap();
        assert_ne!(s.summary_crc, 0);
        assert!(s.crc_matches());
        assert_eq!(s.footer_start, bytes.len() as u64 - 29 - 8);
        let opcodes: Vec<u8> = s.records().map(|(op, _)| op).collect();
        for wanted in [
            op::SCHEMA,
            op::CHANNEL,
            op::STATISTICS,
            op::ATTACHMENT_INDEX,
        ] {
            assert!(opcodes.contains(&wanted), "{opcodes:?}");
        }
        // an indexed record reads back from its offset
        let (_, body) = s
            .records()
            .find(|(op, _)| *op == op::ATTACHMENT_INDEX)
            .unwrap();
        let Ok(mcap::records::Record::AttachmentIndex(a)) =
            crate::io::source::parse_record(op::ATTACHMENT_INDEX, body)
        else {
            panic!("attachment index");
        };
        let record = s.read_at(a.offset, a.length as usize).unwrap();
        assert_eq!(record[0], op::ATTACHMENT);
    }

    #[test]
    fn says_why_a_file_has_no_summary() {
        let bytes = file();
        let n = bytes.len();
        let e = read("short", &bytes[..40]).unwrap_err();
        assert!(matches!(e, SummaryError::Truncated { len: 40 }), "{e}");
        assert!(matches!(
            read("cut", &bytes[..n - 1]).unwrap_err(),
            SummaryError::NoFooter
        ));
        let mut head = bytes.clone();
        head[0] = 0;
        assert!(matches!(
            read("head", &head).unwrap_err(),
            SummaryError::NoFooter
        ));
        let mut start = bytes.clone();
        start[n - 37 + 9..n - 37 + 17].copy_from_slice(&3u64.to_le_bytes());
        assert!(matches!(
            read("start", &start).unwrap_err(),
            SummaryError::NoSummary
        ));
        // a summary that would start at or after the footer
        for past in [n as u64 - 37, n as u64] {
            let mut late = bytes.clone();
            late[n - 37 + 9..n - 37 + 17].copy_from_slice(&past.to_le_bytes());
            assert!(
                matches!(read("late", &late).unwrap_err(), SummaryError::NoSummary),
                "summary_start {past}"
            );
        }
        let mut crc = bytes.clone();
        crc[n - 9] ^= 0xff;
        assert!(!read("crc", &crc).unwrap().crc_matches());
        let mut none = bytes;
        none[n - 12..n - 8].copy_from_slice(&[0; 4]);
        assert!(read("none", &none).unwrap().crc_matches());
        let e = SummarySection::read(Path::new("/nonexistent/x.mcap")).unwrap_err();
        assert!(matches!(e, SummaryError::Open(_)), "{e}");
    }
}
