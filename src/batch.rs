//! Many logs on one machine: `posefix run IN... -o DIR`.
//!
//! Two parts. The plan ([`expand`], [`assign`], [`plan`]) turns the command line's inputs
//! (files, folders, glob patterns) into jobs, one per log, each with its output and summary path
//! under the output folder, and finds conflicts before anything runs. The runner
//! ([`run_batch`]) corrects the logs concurrently, each with [`correct_log`] (the same call the
//! single-log `posefix run` makes), and writes one summary JSON per log and the total
//! [`BATCH_SUMMARY`].
//!
//! **Naming.** A log `…/NAME.mcap` gives `DIR/NAME.mcap` (the input's file name) and
//! `DIR/NAME.summary.json` (the file name without its `.mcap` extension, plus
//! `.summary.json`). Two inputs with the same file name are refused before anything starts,
//! as is an output that would be its own input.
//!
//! **Resuming.** A log is skipped when its summary parses, names this input and this output,
//! is not older than the input, and the output is a complete MCAP file: the magic at both ends,
//! a footer whose summary section reads back with a matching CRC, and a Statistics record that
//! counts the messages the summary says were written. The output is renamed into place when
//! complete (see [`crate::io::sink`]), and the summary JSON is written under a temporary name
//! and renamed only after that, so "summary valid" implies "output complete"; an interrupted
//! batch leaves only temporary files (`.NAME.posefix-PID.tmp`), never a partial output or
//! summary under its final name.
//!
//! **Memory and cores.** `jobs` logs run at once; each log's pipeline gets
//! `max(1, threads / jobs)` worker threads and holds at most `2 · its threads + 2` chunks in
//! flight (see [`crate::pipeline`]), so the batch holds at most `jobs × (2 · threads_per_log + 2)`
//! chunks (and their decoded scans) plus two 1 MiB file buffers per log.

use crate::config::RunConfig;
use crate::io::source::{peek_summary, Source};
use crate::landmarks::LandmarkMap;
use crate::summary::Summary;
use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Instant, SystemTime};

/// The total of a batch, in the output folder.
pub const BATCH_SUMMARY: &str = "posefix-batch.json";

const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

// ---------------------------------------------------------------------------------------------
// One log
// ---------------------------------------------------------------------------------------------

/// Corrects one log: `input` (a file, or `-` for stdin) into `output` (a file, or `-`). The one
/// call both `posefix run IN -o OUT` and every log of a batch make.
pub fn correct_log(
    config: &RunConfig,
    landmarks: Option<LandmarkMap>,
    input: &Path,
    output: &Path,
) -> Result<Summary> {
    refuse_overwriting_input(input, output)?;
    let mut source = Source::open(input)?;
    let peek = if input == Path::new("-") {
        None
    } else {
        peek_summary(input, crate::pipeline::LANDMARKS_ATTACHMENT)
    };
    crate::pipeline::run_with(config, landmarks, peek, &mut source, output)
}

/// The output must not be the input: not the same path, nor a link to the same file.
pub fn refuse_overwriting_input(input: &Path, output: &Path) -> Result<()> {
    if input == Path::new("-") || !output.exists() {
        return Ok(());
    }
    if same_file(input, output) {
        bail!(
            "refusing to write the output over the input {} (same file as {})",
            input.display(),
            output.display()
        );
    }
    Ok(())
}

/// Whether two existing paths are the same file (same canonical path, or same device and inode).
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y || same_inode(&x, &y),
        _ => false,
    }
}

#[cfg(unix)]
fn same_inode(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_inode(_: &Path, _: &Path) -> bool {
    false
}

/// Writes `value` as pretty JSON under a temporary name next to `path`, then renames it into
/// place: a reader sees the old file, or the whole new one.
pub fn write_json_atomically<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let json = serde_json::to_string_pretty(value)? + "\n";
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "summary".into());
    let tmp = dir.join(format!(".{name}.posefix-{}.tmp", std::process::id()));
    let result = std::fs::write(&tmp, json)
        .with_context(|| format!("cannot write {}", tmp.display()))
        .and_then(|()| {
            std::fs::rename(&tmp, path)
                .with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))
        });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

// ---------------------------------------------------------------------------------------------
// The plan
// ---------------------------------------------------------------------------------------------

/// A problem with the command line found before anything ran (a usage error, exit code 2).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlanError(pub String);

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PlanError {}

/// One log of a batch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Job {
    pub input: PathBuf,
    pub output: PathBuf,
    pub summary: PathBuf,
}

/// Whether a glob character (`*`, `?`, `[`) is in the path.
pub fn has_glob_chars(path: &Path) -> bool {
    path.to_string_lossy().contains(['*', '?', '['])
}

/// Whether the command line asks for a batch: several inputs, a folder, a pattern (that is not
/// itself an existing file), or an existing folder as the output. One input file with `-o` not
/// a folder is the single-log form.
pub fn is_batch(inputs: &[PathBuf], output: &Path) -> bool {
    if inputs.len() != 1 {
        return true;
    }
    let input = &inputs[0];
    if input == Path::new("-") {
        return false;
    }
    input.is_dir()
        || (!input.exists() && has_glob_chars(input))
        || (output != Path::new("-") && output.is_dir())
}

/// The input files of a batch, as absolute paths in command-line order: a file as given, a
/// folder's `*.mcap` files (recursively, by path, not through links to folders, leaving out
/// `exclude`, the output folder), a pattern's matches (by path; a matched folder as a folder).
/// The same file reached twice counts once.
pub fn expand(inputs: &[PathBuf], exclude: Option<&Path>) -> Result<Vec<PathBuf>, PlanError> {
    let exclude = exclude.and_then(|d| std::fs::canonicalize(d).ok());
    let mut files = Vec::new();
    for arg in inputs {
        if arg == Path::new("-") {
            return Err(PlanError(
                "a batch cannot read stdin (`-`): give files, folders or patterns".into(),
            ));
        }
        if arg.is_dir() {
            let before = files.len();
            walk(arg, exclude.as_deref(), &mut files)?;
            if files.len() == before {
                return Err(PlanError(format!(
                    "no *.mcap file in the folder {}",
                    arg.display()
                )));
            }
        } else if arg.exists() {
            files.push(arg.clone());
        } else if has_glob_chars(arg) {
            let matches = glob(&arg.to_string_lossy())
                .map_err(|e| PlanError(format!("pattern {}: {e}", arg.display())))?;
            let before = files.len();
            for m in matches {
                if m.is_dir() {
                    walk(&m, exclude.as_deref(), &mut files)?;
                } else {
                    files.push(m);
                }
            }
            if files.len() == before {
                return Err(PlanError(format!(
                    "no file matches the pattern {}",
                    arg.display()
                )));
            }
        } else {
            return Err(PlanError(format!(
                "no such file or folder: {}",
                arg.display()
            )));
        }
    }
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    for f in files {
        let key = std::fs::canonicalize(&f).unwrap_or_else(|_| f.clone());
        if seen.insert(key) {
            out.push(
                std::path::absolute(&f).map_err(|e| PlanError(format!("{}: {e}", f.display())))?,
            );
        }
    }
    Ok(out)
}

/// Every `*.mcap` file under `dir`, sorted by path.
fn walk(dir: &Path, exclude: Option<&Path>, out: &mut Vec<PathBuf>) -> Result<(), PlanError> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        // the output folder inside an input folder: its outputs are not inputs (the input
        // folder itself as the output is refused by [`plan`])
        if let (Some(x), Ok(c), true) = (exclude, std::fs::canonicalize(&d), d != dir) {
            if c == x {
                continue;
            }
        }
        let entries = std::fs::read_dir(&d)
            .map_err(|e| PlanError(format!("cannot read the folder {}: {e}", d.display())))?;
        for entry in entries {
            let entry = entry
                .map_err(|e| PlanError(format!("cannot read the folder {}: {e}", d.display())))?;
            let path = entry.path();
            let Ok(kind) = entry.file_type() else {
                continue;
            };
            if kind.is_dir() {
                stack.push(path);
            } else if path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
                && path.is_file()
            {
                found.push(path);
            }
        }
    }
    found.sort();
    out.extend(found);
    Ok(())
}

/// The summary file name of an input file name: without a `.mcap` extension, plus
/// `.summary.json`.
pub fn summary_name(file_name: &str) -> String {
    let stem = match file_name.len().checked_sub(5) {
        Some(i)
            if i > 0
                && file_name.is_char_boundary(i)
                && file_name[i..].eq_ignore_ascii_case(".mcap") =>
        {
            &file_name[..i]
        }
        _ => file_name,
    };
    format!("{stem}.summary.json")
}

/// Names the output and summary of every input under `dir` (pure: no file is looked at).
/// Refuses two inputs that would write the same file, and an input that would overwrite the
/// batch's total.
pub fn assign(files: &[PathBuf], dir: &Path) -> Result<Vec<Job>, PlanError> {
    let mut claimed: HashMap<String, &Path> = HashMap::new();
    let mut jobs = Vec::new();
    let mut conflicts = Vec::new();
    for input in files {
        let Some(name) = input.file_name().map(|n| n.to_string_lossy().into_owned()) else {
            return Err(PlanError(format!("{} has no file name", input.display())));
        };
        let summary = summary_name(&name);
        // one conflict per input is enough to name it
        for claim in [&name, &summary] {
            if claim == BATCH_SUMMARY {
                conflicts.push(format!(
                    "{} would overwrite the batch summary {}",
                    input.display(),
                    dir.join(BATCH_SUMMARY).display()
                ));
                break;
            } else if let Some(other) = claimed
                .get(claim.as_str())
                .filter(|o| **o != input.as_path())
            {
                conflicts.push(format!(
                    "{} and {} would both write {}",
                    other.display(),
                    input.display(),
                    dir.join(claim).display()
                ));
                break;
            }
        }
        claimed.entry(name.clone()).or_insert(input);
        claimed.entry(summary.clone()).or_insert(input);
        jobs.push(Job {
            input: input.clone(),
            output: dir.join(&name),
            summary: dir.join(summary),
        });
    }
    if !conflicts.is_empty() {
        return Err(PlanError(format!(
            "{}; outputs are named after the input file (DIR/NAME.mcap), so inputs must have different file names",
            conflicts.join("; ")
        )));
    }
    Ok(jobs)
}

/// [`expand`], then [`assign`] under `dir` (made absolute), then refuses an output that is its
/// input (the output folder being an input's folder).
pub fn plan(inputs: &[PathBuf], dir: &Path) -> Result<Vec<Job>, PlanError> {
    if dir.exists() && !dir.is_dir() {
        return Err(PlanError(format!(
            "the output {} is a file: with several inputs, a folder or a pattern, -o names a folder",
            dir.display()
        )));
    }
    let dir = std::path::absolute(dir).map_err(|e| PlanError(format!("{}: {e}", dir.display())))?;
    let files = expand(inputs, Some(&dir))?;
    let jobs = assign(&files, &dir)?;
    for job in &jobs {
        if job.output.exists() && same_file(&job.input, &job.output) {
            return Err(PlanError(format!(
                "refusing to write the output over the input {}: choose an output folder other than the input's",
                job.input.display()
            )));
        }
    }
    Ok(jobs)
}

// ---------------------------------------------------------------------------------------------
// Glob patterns
// ---------------------------------------------------------------------------------------------

/// The existing paths matching a pattern, sorted: `*` any characters but `/`, `?` one, `[abc]`,
/// `[a-z]`, `[!a]` one of (not of) a set, `**` as a whole component any folders (none too).
/// As in a shell, `*`, `?` and `[` do not match a leading `.`.
pub fn glob(pattern: &str) -> Result<Vec<PathBuf>, String> {
    let absolute = pattern.starts_with('/');
    let parts: Vec<&str> = pattern.split('/').filter(|p| !p.is_empty()).collect();
    for p in &parts {
        if p.contains("**") && *p != "**" {
            return Err("`**` must be a whole path component (as in `logs/**/*.mcap`)".into());
        }
        check_brackets(p)?;
    }
    // candidates as written so far; "" is the current folder of a relative pattern
    let mut current: Vec<PathBuf> = vec![if absolute {
        PathBuf::from("/")
    } else {
        PathBuf::new()
    }];
    let dir_of = |p: &Path| {
        if p.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            p.to_path_buf()
        }
    };
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        let mut next = Vec::new();
        if *part == "**" {
            for c in &current {
                let mut stack = vec![c.clone()];
                while let Some(d) = stack.pop() {
                    next.push(d.clone());
                    if let Ok(entries) = std::fs::read_dir(dir_of(&d)) {
                        for e in entries.flatten() {
                            let name = e.file_name().to_string_lossy().into_owned();
                            if !name.starts_with('.') && e.file_type().is_ok_and(|t| t.is_dir()) {
                                stack.push(d.join(name));
                            }
                        }
                    }
                }
            }
        } else if !part.contains(['*', '?', '[']) {
            for c in &current {
                let p = c.join(part);
                if last || p.is_dir() {
                    next.push(p);
                }
            }
        } else {
            for c in &current {
                let Ok(entries) = std::fs::read_dir(dir_of(c)) else {
                    continue;
                };
                for e in entries.flatten() {
                    let name = e.file_name().to_string_lossy().into_owned();
                    if wildcard_match(part, &name) {
                        let p = c.join(&name);
                        if last || p.is_dir() {
                            next.push(p);
                        }
                    }
                }
            }
        }
        current = next;
    }
    let mut out: Vec<PathBuf> = current
        .into_iter()
        .filter(|p| !p.as_os_str().is_empty() && p.exists())
        .collect();
    out.sort();
    out.dedup();
    Ok(out)
}

fn check_brackets(part: &str) -> Result<(), String> {
    let mut chars = part.chars();
    while let Some(c) = chars.next() {
        if c == '[' {
            let mut closed = false;
            for (n, d) in chars.by_ref().enumerate() {
                if d == ']' && n > 0 {
                    closed = true;
                    break;
                }
            }
            if !closed {
                return Err(format!("unclosed `[` in `{part}`"));
            }
        }
    }
    Ok(())
}

/// Whether `name` matches one path component `pattern` (`*`, `?`, `[...]`).
pub fn wildcard_match(pattern: &str, name: &str) -> bool {
    let p: Vec<char> = pattern.chars().collect();
    let n: Vec<char> = name.chars().collect();
    if n.first() == Some(&'.') && p.first() != Some(&'.') {
        return false;
    }
    // iterative match with backtracking to the last `*`
    let (mut pi, mut ni) = (0usize, 0usize);
    let mut star: Option<(usize, usize)> = None;
    while ni < n.len() {
        if pi < p.len() {
            match p[pi] {
                '*' => {
                    star = Some((pi, ni));
                    pi += 1;
                    continue;
                }
                '?' => {
                    pi += 1;
                    ni += 1;
                    continue;
                }
                '[' => {
                    if let Some((matched, len)) = class_match(&p[pi..], n[ni]) {
                        if matched {
                            pi += len;
                            ni += 1;
                            continue;
                        }
                    } else if n[ni] == '[' {
                        pi += 1;
                        ni += 1;
                        continue;
                    }
                }
                c if c == n[ni] => {
                    pi += 1;
                    ni += 1;
                    continue;
                }
                _ => {}
            }
        }
        match star {
            Some((sp, sn)) => {
                pi = sp + 1;
                ni = sn + 1;
                star = Some((sp, sn + 1));
            }
            None => return false,
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}

/// A `[...]` class at the start of `p`: whether `c` is in it, and the class's length; `None`
/// when the bracket is not closed.
fn class_match(p: &[char], c: char) -> Option<(bool, usize)> {
    let mut i = 1;
    let negate = matches!(p.get(i), Some('!') | Some('^'));
    if negate {
        i += 1;
    }
    let start = i;
    let mut found = false;
    while i < p.len() {
        if p[i] == ']' && i > start {
            return Some((found != negate, i + 1));
        }
        if i + 2 < p.len() && p[i + 1] == '-' && p[i + 2] != ']' {
            if p[i] <= c && c <= p[i + 2] {
                found = true;
            }
            i += 3;
        } else {
            if p[i] == c {
                found = true;
            }
            i += 1;
        }
    }
    None
}

// ---------------------------------------------------------------------------------------------
// Resuming
// ---------------------------------------------------------------------------------------------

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
/// Reads the first 8 bytes, the footer and the summary section only.
pub fn check_mcap_complete(path: &Path, messages: u64) -> Result<(), String> {
    const FOOTER: u64 = 1 + 8 + 20;
    let name = path.display();
    let mut file =
        std::fs::File::open(path).map_err(|e| format!("cannot open the output {name}: {e}"))?;
    let len = file.metadata().map_err(|e| format!("{name}: {e}"))?.len();
    if len < 8 + FOOTER + 8 {
        return Err(format!("the output {name} is truncated ({len} bytes)"));
    }
    let mut head = [0u8; 8];
    file.read_exact(&mut head)
        .map_err(|e| format!("{name}: {e}"))?;
    let mut tail = [0u8; (FOOTER + 8) as usize];
    file.seek(SeekFrom::Start(len - FOOTER - 8))
        .and_then(|_| file.read_exact(&mut tail))
        .map_err(|e| format!("{name}: {e}"))?;
    if &head != MCAP_MAGIC
        || &tail[FOOTER as usize..] != MCAP_MAGIC
        || tail[0] != mcap::records::op::FOOTER
    {
        return Err(format!(
            "the output {name} is truncated or not MCAP (no footer and magic at its end)"
        ));
    }
    let u64_at = |i: usize| u64::from_le_bytes(tail[i..i + 8].try_into().expect("8 bytes"));
    let (record_len, summary_start) = (u64_at(1), u64_at(9));
    let crc = u32::from_le_bytes(tail[25..29].try_into().expect("4 bytes"));
    let footer_start = len - FOOTER - 8;
    if record_len != 20
        || summary_start < 8
        || summary_start >= footer_start
        || footer_start - summary_start > 256 << 20
    {
        return Err(format!("the output {name} has no summary section"));
    }
    let mut summary = vec![0u8; (footer_start - summary_start) as usize];
    file.seek(SeekFrom::Start(summary_start))
        .and_then(|_| file.read_exact(&mut summary))
        .map_err(|e| format!("{name}: {e}"))?;
    if crc != 0 {
        let mut h = crc32fast::Hasher::new();
        h.update(&summary);
        h.update(&tail[..25]);
        if h.finalize() != crc {
            return Err(format!(
                "the output {name}: the summary section fails its CRC"
            ));
        }
    }
    let mut pos = 0usize;
    while summary.len() - pos >= 9 {
        let opcode = summary[pos];
        let n = u64::from_le_bytes(summary[pos + 1..pos + 9].try_into().expect("8 bytes"));
        let start = pos + 9;
        if n > (summary.len() - start) as u64 {
            break;
        }
        pos = start + n as usize;
        if opcode == mcap::records::op::STATISTICS {
            return match crate::io::source::parse_record(opcode, &summary[start..pos]) {
                Ok(mcap::records::Record::Statistics(s)) if s.message_count == messages => Ok(()),
                Ok(mcap::records::Record::Statistics(s)) => Err(format!(
                    "the output {name} holds {} messages, its summary says {messages}",
                    s.message_count
                )),
                _ => Err(format!("the output {name} has a bad Statistics record")),
            };
        }
    }
    Err(format!("the output {name} has no Statistics record"))
}

// ---------------------------------------------------------------------------------------------
// The runner
// ---------------------------------------------------------------------------------------------

/// How a batch runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchOptions {
    /// Logs at the same time.
    pub jobs: usize,
    /// Worker threads of each log's pipeline.
    pub threads_per_log: usize,
    /// Redo complete logs too.
    pub force: bool,
    /// Print only errors.
    pub quiet: bool,
}

impl BatchOptions {
    /// `jobs` (default min(threads, logs)) and the threads shared out: `threads` in all (0: all
    /// cores), each log `max(1, threads / jobs)`.
    pub fn new(
        logs: usize,
        jobs: Option<usize>,
        threads: usize,
        force: bool,
        quiet: bool,
    ) -> BatchOptions {
        let total = if threads == 0 {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        } else {
            threads
        };
        let jobs = jobs.unwrap_or(total).min(logs).max(1);
        BatchOptions {
            jobs,
            threads_per_log: (total / jobs).max(1),
            force,
            quiet,
        }
    }
}

/// How one log of a batch ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LogReport {
    pub input: String,
    pub output: String,
    pub summary: String,
    /// `done` (exit code 0), `warnings` (done, exit code 3), `failed` (1), `skipped` (already
    /// complete; the exit code is that of the run that made it).
    pub status: &'static str,
    pub exit_code: u8,
    /// The error of a failed log (naming the file), or why a skipped log was skipped.
    pub message: Option<String>,
    /// Why a failed log failed: `cannot_open`, `not_mcap`, `processing`, `cannot_write_summary`,
    /// `panic`.
    pub reason: Option<&'static str>,
    /// Why a log with an existing summary was done again (`--force`, or what its check found).
    pub redone_because: Option<String>,
    pub scans: u64,
    pub scans_corrected: u64,
    pub elapsed_s: f64,
    #[serde(skip)]
    pub skipped_records: BTreeMap<String, u64>,
}

/// The total of a batch, written as [`BATCH_SUMMARY`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BatchReport {
    pub output_dir: String,
    pub logs: usize,
    /// Corrected in this run (with or without warnings).
    pub done: usize,
    /// Of `done`, those with warnings (exit code 3).
    pub done_with_warnings: usize,
    pub failed: usize,
    /// Already complete, left as they were.
    pub skipped: usize,
    /// Scans in, and scans corrected of, every log complete after this run (done or skipped).
    pub scans: u64,
    pub scans_corrected: u64,
    /// Failed logs by reason (see [`LogReport::reason`]).
    pub failures_by_reason: BTreeMap<&'static str, usize>,
    /// Records and scans skipped inside the complete logs, by reason (as in each summary).
    pub skipped_records_by_reason: BTreeMap<String, u64>,
    /// The worst of the logs' exit codes (0 < 3 < 1).
    pub exit_code: u8,
    pub jobs: usize,
    pub threads_per_log: usize,
    pub wall_s: f64,
    pub per_log: Vec<LogReport>,
}

/// 0 < 3 < 1.
fn severity(code: u8) -> u8 {
    match code {
        0 => 0,
        3 => 1,
        _ => 2,
    }
}

/// Runs the jobs of a batch into `dir` (created), `options.jobs` at a time, and writes the
/// total `dir/posefix-batch.json`. A failed log does not stop the others. `config.threads` is
/// replaced by `options.threads_per_log`.
pub fn run_batch(
    config: &RunConfig,
    landmarks: Option<&LandmarkMap>,
    dir: &Path,
    jobs: &[Job],
    options: BatchOptions,
) -> Result<BatchReport> {
    let started = Instant::now();
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    let mut config = config.clone();
    config.threads = options.threads_per_log;
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, LogReport)>> = Mutex::new(Vec::with_capacity(jobs.len()));
    std::thread::scope(|s| {
        for _ in 0..options.jobs.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(i) else { break };
                let report = run_job(&config, landmarks, job, options);
                results
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push((i, report));
            });
        }
    });
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by_key(|(i, _)| *i);
    let per_log: Vec<LogReport> = results.into_iter().map(|(_, r)| r).collect();

    let mut report = BatchReport {
        output_dir: dir.display().to_string(),
        logs: per_log.len(),
        done: 0,
        done_with_warnings: 0,
        failed: 0,
        skipped: 0,
        scans: 0,
        scans_corrected: 0,
        failures_by_reason: BTreeMap::new(),
        skipped_records_by_reason: BTreeMap::new(),
        exit_code: 0,
        jobs: options.jobs,
        threads_per_log: options.threads_per_log,
        wall_s: 0.0,
        per_log: Vec::new(),
    };
    for r in &per_log {
        match r.status {
            "done" => report.done += 1,
            "warnings" => {
                report.done += 1;
                report.done_with_warnings += 1;
            }
            "skipped" => report.skipped += 1,
            _ => report.failed += 1,
        }
        if let Some(reason) = r.reason {
            *report.failures_by_reason.entry(reason).or_insert(0) += 1;
        } else {
            report.scans += r.scans;
            report.scans_corrected += r.scans_corrected;
            for (k, n) in &r.skipped_records {
                *report
                    .skipped_records_by_reason
                    .entry(k.clone())
                    .or_insert(0) += n;
            }
        }
        if severity(r.exit_code) > severity(report.exit_code) {
            report.exit_code = r.exit_code;
        }
    }
    report.per_log = per_log;
    report.wall_s = started.elapsed().as_secs_f64();
    write_json_atomically(&dir.join(BATCH_SUMMARY), &report)?;
    Ok(report)
}

/// One log: skip it when complete (unless forced), else correct it, then write its summary.
fn run_job(
    config: &RunConfig,
    landmarks: Option<&LandmarkMap>,
    job: &Job,
    options: BatchOptions,
) -> LogReport {
    let started = Instant::now();
    let mut report = LogReport {
        input: job.input.display().to_string(),
        output: job.output.display().to_string(),
        summary: job.summary.display().to_string(),
        status: "failed",
        exit_code: 1,
        message: None,
        reason: None,
        redone_because: None,
        scans: 0,
        scans_corrected: 0,
        elapsed_s: 0.0,
        skipped_records: BTreeMap::new(),
    };
    if options.force {
        if job.summary.exists() {
            report.redone_because = Some("--force".into());
        }
    } else {
        match check_complete(job) {
            Ok(previous) => {
                report.status = "skipped";
                report.exit_code = if previous.has_warnings { 3 } else { 0 };
                report.message = Some("already complete: output and summary checked".into());
                report.scans = previous.scans;
                report.scans_corrected = previous.scans_corrected;
                report.skipped_records = previous.skipped;
                if !options.quiet {
                    eprintln!(
                        "posefix: {}: already complete, skipped ({})",
                        report.input, report.output
                    );
                }
                return report;
            }
            Err(why) if job.summary.exists() => report.redone_because = Some(why),
            Err(_) => {}
        }
    }
    let fail = |mut report: LogReport, reason: &'static str, message: String| {
        if !message.contains(&report.input) {
            report.message = Some(format!("{}: {message}", report.input));
        } else {
            report.message = Some(message);
        }
        report.reason = Some(reason);
        report.elapsed_s = started.elapsed().as_secs_f64();
        eprintln!(
            "posefix: error: {}",
            report.message.as_deref().unwrap_or_default()
        );
        report
    };
    // the old summary goes first: from here until the new one is in place, none claims the output
    match std::fs::remove_file(&job.summary) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return fail(
                report,
                "cannot_write_summary",
                format!(
                    "cannot remove the old summary {}: {e}",
                    job.summary.display()
                ),
            )
        }
        _ => {}
    }
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        correct_log(config, landmarks.cloned(), &job.input, &job.output)
    }));
    let summary = match outcome {
        Ok(Ok(summary)) => summary,
        Ok(Err(e)) => return fail(report, classify_failure(&job.input), format!("{e:#}")),
        Err(panic) => {
            let what = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            return fail(report, "panic", format!("internal error (panic): {what}"));
        }
    };
    if let Err(e) = write_json_atomically(&job.summary, &summary) {
        return fail(report, "cannot_write_summary", format!("{e:#}"));
    }
    if !options.quiet {
        eprint!("{}", summary.render());
    }
    let warnings = summary.has_warnings();
    report.status = if warnings { "warnings" } else { "done" };
    report.exit_code = if warnings { 3 } else { 0 };
    report.scans = summary.scans as u64;
    report.scans_corrected = summary.scans_corrected as u64;
    report.skipped_records = summary
        .skipped
        .iter()
        .map(|(k, n)| (k.to_string(), *n))
        .collect();
    report.elapsed_s = started.elapsed().as_secs_f64();
    report
}

/// Why a log failed, from its input: unreadable, not MCAP, or (readable MCAP) the processing.
fn classify_failure(input: &Path) -> &'static str {
    let mut head = Vec::with_capacity(8);
    match std::fs::File::open(input).and_then(|f| f.take(8).read_to_end(&mut head)) {
        Err(_) => "cannot_open",
        Ok(_) if head.as_slice() != MCAP_MAGIC => "not_mcap",
        Ok(_) => "processing",
    }
}

impl BatchReport {
    /// One line for stderr.
    pub fn render(&self) -> String {
        format!(
            "posefix batch: {} logs: {} done ({} with warnings), {} failed, {} skipped (already complete); {} of {} scans corrected; {:.2} s; {}\n",
            self.logs,
            self.done,
            self.done_with_warnings,
            self.failed,
            self.skipped,
            self.scans_corrected,
            self.scans,
            self.wall_s,
            Path::new(&self.output_dir).join(BATCH_SUMMARY).display()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcards() {
        assert!(wildcard_match("*.mcap", "a.mcap"));
        assert!(!wildcard_match("*.mcap", "a.mcap.tmp"));
        assert!(!wildcard_match("*.mcap", ".a.mcap"));
        assert!(wildcard_match(".*", ".a"));
        assert!(wildcard_match("run_??.mcap", "run_07.mcap"));
        assert!(!wildcard_match("run_??.mcap", "run_7.mcap"));
        assert!(wildcard_match("run_[0-3]*", "run_2x"));
        assert!(!wildcard_match("run_[!0-3]*", "run_2x"));
        assert!(wildcard_match("a*b*c", "aXbYbZc"));
        assert!(wildcard_match("*", "x"));
        assert!(!wildcard_match("a[", "ab"));
        assert!(wildcard_match("a[", "a["));
    }

    #[test]
    fn summary_names() {
        assert_eq!(summary_name("a.mcap"), "a.summary.json");
        assert_eq!(summary_name("a.MCAP"), "a.summary.json");
        assert_eq!(summary_name("a.bag"), "a.bag.summary.json");
        assert_eq!(summary_name(".mcap"), ".mcap.summary.json");
    }

    #[test]
    fn assign_names_and_conflicts() {
        let dir = Path::new("/out");
        let jobs = assign(
            &[PathBuf::from("/x/a.mcap"), PathBuf::from("/y/b.mcap")],
            dir,
        )
        .unwrap();
        assert_eq!(jobs[0].output, Path::new("/out/a.mcap"));
        assert_eq!(jobs[0].summary, Path::new("/out/a.summary.json"));
        let e = assign(
            &[PathBuf::from("/x/a.mcap"), PathBuf::from("/y/a.mcap")],
            dir,
        )
        .unwrap_err();
        assert!(
            e.0.contains("/x/a.mcap") && e.0.contains("/y/a.mcap"),
            "{e}"
        );
        // a.mcap and `a` would share a.summary.json
        assert!(assign(&[PathBuf::from("/x/a.mcap"), PathBuf::from("/y/a")], dir).is_err());
        assert!(assign(&[PathBuf::from("/x/posefix-batch.json")], dir).is_err());
    }

    #[test]
    fn options_share_the_threads() {
        let o = BatchOptions::new(10, None, 8, false, false);
        assert_eq!((o.jobs, o.threads_per_log), (8, 1));
        let o = BatchOptions::new(2, None, 8, false, false);
        assert_eq!((o.jobs, o.threads_per_log), (2, 4));
        let o = BatchOptions::new(5, Some(3), 8, false, false);
        assert_eq!((o.jobs, o.threads_per_log), (3, 2));
        let o = BatchOptions::new(5, Some(16), 4, false, false);
        assert_eq!((o.jobs, o.threads_per_log), (5, 1));
    }
}
