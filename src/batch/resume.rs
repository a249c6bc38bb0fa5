//! Resuming a batch: whether a log's previous output and summary are complete, so the log can
//! be skipped. The summary JSON must parse, name this input and this output, and not be older
//! than the input; the output must be complete as [`crate::io::complete`] defines it (with
//! `--bag`, the bag folder's MCAP, beside its metadata.yaml).

use super::Job;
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
    let messages = crate::io::complete::messages_written(&v)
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
    if job.bag {
        // the folder is renamed into place with both files in it
        let mcap = crate::io::bag::mcap_path(&job.output)
            .ok_or_else(|| format!("{} has no folder name", job.output.display()))?;
        let metadata = job.output.join(crate::io::bag::METADATA_FILE);
        if !metadata.is_file() {
            return Err(format!("the bag has no {}", metadata.display()));
        }
        check_mcap_complete(&mcap, messages)?;
    } else {
        check_mcap_complete(&job.output, messages)?;
    }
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

/// Whether `path` is a whole output of `messages` messages: the one definition,
/// [`crate::io::complete::check_output`], as a message.
pub fn check_mcap_complete(path: &Path, messages: u64) -> Result<(), String> {
    crate::io::complete::check_output(path, messages).map_err(|e| e.to_string())
}
