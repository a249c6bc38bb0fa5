//! Resuming a batch: whether a log's previous output and summary are complete, so the log can
//! be skipped. The summary JSON must parse, name this input and this output, and not be older
//! than the input; the output must be a whole MCAP file (checked through
//! [`crate::io::summary_reader`]).

use super::Job;
use crate::io::source::parse_record;
use crate::io::summary_reader::{SummaryError, SummarySection};
use mcap::records::Record;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::SystemTime;

/// What an existing, valid summary of a complete log says.
#[derive(Debug, Clone, PartialEq)]
pub struct Previous {
    pub scans: u64,
    pub scans_corrected: u64,
    pub has_warnings: bool,
    pub skipped: BTreeMap<String, u64>,
}

/// Whether a job's output and summary are complete (see the module's doc), with the reason when
/// not.
pub fn check_complete(job: &Job) -> Result<Previous, String> {
    let text = match std::fs::read_to_string(&job.summary) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err("no summary".into()),
        Err(e) => {
            return Err(format!(
                "cannot read the summary {}: {e}",
                job.summary.display()
            ))
        }
    };
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| format!("the summary {} does not parse: {e}", job.summary.display()))?;
    let field = |k: &str| v.get(k).and_then(|x| x.as_str()).unwrap_or("");
    if field("input") != job.input.display().to_string() {
        return Err(format!(
            "the summary names the input {:?}, not {}",
            field("input"),
            job.input.display()
        ));
    }
    if field("output") != job.output.display().to_string() {
        return Err(format!(
            "the summary names the output {:?}, not {}",
            field("output"),
            job.output.display()
        ));
    }
    let messages = v
        .get("messages_written")
        .and_then(|x| x.as_u64())
        .ok_or_else(|| "the summary has no messages_written".to_string())?;
    let modified = |p: &Path| {
        std::fs::metadata(p)
            .and_then(|m| m.modified())
            .unwrap_or(SystemTime::UNIX_EPOCH)
    };
    if modified(&job.input) > modified(&job.summary) {
        return Err(format!(
            "{} changed after its summary was written",
            job.input.display()
        ));
    }
    check_mcap_complete(&job.output, messages)?;
    let count = |k: &str| v.get(k).and_then(|x| x.as_u64()).unwrap_or(0);
    let skipped: BTreeMap<String, u64> = v
        .get("skipped")
        .and_then(|x| x.as_object())
        .map(|m| {
            m.iter()
                .map(|(k, n)| (k.clone(), n.as_u64().unwrap_or(0)))
                .collect()
        })
        .unwrap_or_default();
    let warnings = v
        .get("warnings")
        .and_then(|x| x.as_array())
        .is_some_and(|a| !a.is_empty());
    Ok(Previous {
        scans: count("scans"),
        scans_corrected: count("scans_corrected"),
        has_warnings: warnings || skipped.values().any(|&n| n > 0),
        skipped,
    })
}

/// Whether `path` is a whole MCAP file: the magic at both ends, a footer pointing at a summary
/// section that reads back with its CRC, and a Statistics record counting `messages` messages.
/// Reads the first 8 bytes, the footer and the summary section only
/// ([`SummarySection::read`]).
pub fn check_mcap_complete(path: &Path, messages: u64) -> Result<(), String> {
    let name = path.display();
    let section = SummarySection::read(path).map_err(|e| match e {
        SummaryError::Open(e) => format!("cannot open the output {name}: {e}"),
        SummaryError::Read(e) => format!("{name}: {e}"),
        SummaryError::Truncated { len } => {
            format!("the output {name} is truncated ({len} bytes)")
        }
        SummaryError::NoFooter => {
            format!("the output {name} is truncated or not MCAP (no footer and magic at its end)")
        }
        SummaryError::NoSummary => format!("the output {name} has no summary section"),
    })?;
    if !section.crc_matches() {
        return Err(format!(
            "the output {name}: the summary section fails its CRC"
        ));
    }
    let statistics = section
        .records()
        .find(|(opcode, _)| *opcode == mcap::records::op::STATISTICS);
    match statistics.map(|(opcode, body)| parse_record(opcode, body)) {
        Some(Ok(Record::Statistics(s))) if s.message_count == messages => Ok(()),
        Some(Ok(Record::Statistics(s))) => Err(format!(
            "the output {name} holds {} messages, its summary says {messages}",
            s.message_count
        )),
        Some(_) => Err(format!("the output {name} has a bad Statistics record")),
        None => Err(format!("the output {name} has no Statistics record")),
    }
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
        let path = std::env::temp_dir().join(format!("posefix-resume-{}.mcap", std::process::id()));
        let check = |bytes: &[u8], messages| {
            std::fs::write(&path, bytes).unwrap();
            check_mcap_complete(&path, messages)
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
    }
}
