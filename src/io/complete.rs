//! What a complete posefix output is, defined once: the MCAP magic at both ends, a footer
//! pointing at a summary section that reads back with its CRC, and a Statistics record counting
//! the messages the run wrote. `posefix run` checks its own output with it before renaming it
//! into place ([`super::sink`]), a batch's resume before skipping a log
//! ([`crate::batch::check_complete`]), and the Ray integration through `posefix verify`.
//! Reads the first bytes, the footer and the summary section only.

use super::source::parse_record;
use super::summary_reader::{SummaryError, SummarySection};
use mcap::records::{op, Record};
use std::path::{Path, PathBuf};

/// Why an output is not complete, naming it.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum Incomplete {
    #[error("cannot open the output {}: {reason}", path.display())]
    Open { path: PathBuf, reason: String },
    #[error("{}: {reason}", path.display())]
    Read { path: PathBuf, reason: String },
    #[error("the output {} is truncated ({len} bytes)", path.display())]
    Truncated { path: PathBuf, len: u64 },
    #[error("the output {} is truncated or not MCAP (no footer and magic at its end)", path.display())]
    NoFooter { path: PathBuf },
    #[error("the output {} has no summary section", path.display())]
    NoSummary { path: PathBuf },
    #[error("the output {}: the summary section fails its CRC", path.display())]
    Crc { path: PathBuf },
    #[error("the output {} has no Statistics record", path.display())]
    NoStatistics { path: PathBuf },
    #[error("the output {} has a bad Statistics record", path.display())]
    BadStatistics { path: PathBuf },
    #[error("the output {} holds {found} messages, its summary says {expected}", path.display())]
    MessageCount {
        path: PathBuf,
        found: u64,
        expected: u64,
    },
}

/// Whether `path` is a complete output of `messages` messages (see the module's doc).
pub fn check_output(path: &Path, messages: u64) -> Result<(), Incomplete> {
    let p = || path.to_path_buf();
    let section = SummarySection::read(path).map_err(|e| match e {
        SummaryError::Open(e) => Incomplete::Open {
            path: p(),
            reason: e.to_string(),
        },
        SummaryError::Read(e) => Incomplete::Read {
            path: p(),
            reason: e.to_string(),
        },
        SummaryError::Truncated { len } => Incomplete::Truncated { path: p(), len },
        SummaryError::NoFooter => Incomplete::NoFooter { path: p() },
        SummaryError::NoSummary => Incomplete::NoSummary { path: p() },
    })?;
    if !section.crc_matches() {
        return Err(Incomplete::Crc { path: p() });
    }
    let statistics = section
        .records()
        .find(|(opcode, _)| *opcode == op::STATISTICS);
    match statistics.map(|(opcode, body)| parse_record(opcode, body)) {
        Some(Ok(Record::Statistics(s))) if s.message_count == messages => Ok(()),
        Some(Ok(Record::Statistics(s))) => Err(Incomplete::MessageCount {
            path: p(),
            found: s.message_count,
            expected: messages,
        }),
        Some(_) => Err(Incomplete::BadStatistics { path: p() }),
        None => Err(Incomplete::NoStatistics { path: p() }),
    }
}

/// The count of messages a posefix summary JSON says the run wrote (`messages_written`).
pub fn messages_written(summary: &serde_json::Value) -> Option<u64> {
    summary.get("messages_written").and_then(|x| x.as_u64())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::mcap_writer::McapWriter;

    #[test]
    fn an_output_is_complete_with_its_footer_crc_and_message_count() {
        let bytes = McapWriter::new(Vec::new(), "ros2", "test")
            .unwrap()
            .finish()
            .unwrap()
            .0;
        let path =
            std::env::temp_dir().join(format!("posefix-complete-{}.mcap", std::process::id()));
        let check = |bytes: &[u8], messages| {
            std::fs::write(&path, bytes).unwrap();
            check_output(&path, messages).map_err(|e| e.to_string())
        };
        let name = path.display();
        assert_eq!(check(&bytes, 0), Ok(()));
        assert_eq!(
            check(&bytes, 2),
            Err(format!(
                "the output {name} holds 0 messages, its summary says 2"
            ))
        );
        assert_eq!(
            check(&bytes[..bytes.len() - 1], 0),
            Err(format!(
                "the output {name} is truncated or not MCAP (no footer and magic at its end)"
            ))
        );
        assert_eq!(
            check(&bytes[..20], 0),
            Err(format!("the output {name} is truncated (20 bytes)"))
        );
        let mut crc = bytes.clone();
        let n = crc.len();
        crc[n - 9] ^= 0xff;
        assert_eq!(
            check(&crc, 0),
            Err(format!(
                "the output {name}: the summary section fails its CRC"
            ))
        );
        std::fs::remove_file(&path).unwrap();
        assert!(matches!(
            check_output(&path, 0),
            Err(Incomplete::Open { .. })
        ));
    }
}
