//! The plan of a batch: the command line's inputs (files, folders, glob patterns) turned into
//! jobs, one per log, each with its output and summary path under the output folder, and the
//! conflicts found before anything runs. Only looks at the file system; writes nothing.

use super::BATCH_SUMMARY;
use std::collections::{HashMap, HashSet};
use std::fmt;
use std::path::{Path, PathBuf};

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
    /// The output MCAP file; with [`Job::bag`], the bag folder.
    pub output: PathBuf,
    pub summary: PathBuf,
    /// The output is a rosbag2 bag folder (`--bag`, see [`crate::io::bag`]).
    pub bag: bool,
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
            let matches = super::glob::glob(&arg.to_string_lossy())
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

/// Every `*.mcap` file under `dir` (walked by `walkdir`, not through links to folders), sorted
/// by path.
fn walk(dir: &Path, exclude: Option<&Path>, out: &mut Vec<PathBuf>) -> Result<(), PlanError> {
    let mut found = Vec::new();
    // the output folder inside an input folder: its outputs are not inputs (the input folder
    // itself as the output is refused by [`plan`])
    let excluded = |e: &walkdir::DirEntry| {
        e.depth() > 0
            && e.file_type().is_dir()
            && exclude.is_some_and(|x| std::fs::canonicalize(e.path()).is_ok_and(|c| c == x))
    };
    for entry in walkdir::WalkDir::new(dir)
        .min_depth(1)
        .into_iter()
        .filter_entry(|e| !excluded(e))
    {
        let entry = entry.map_err(|e| {
            let folder = e.path().unwrap_or(dir);
            let why = e
                .io_error()
                .map_or_else(|| e.to_string(), |io| io.to_string());
            PlanError(format!(
                "cannot read the folder {}: {why}",
                folder.display()
            ))
        })?;
        let path = entry.path();
        if !entry.file_type().is_dir()
            && path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
            && path.is_file()
        {
            found.push(path.to_path_buf());
        }
    }
    found.sort();
    out.extend(found);
    Ok(())
}

/// The summary file name of an input file name: without a `.mcap` extension, plus
/// `.summary.json`.
pub fn summary_name(file_name: &str) -> String {
    format!("{}.summary.json", stem(file_name))
}

/// An input file name without its `.mcap` extension (the name of its bag folder).
pub fn stem(file_name: &str) -> &str {
    match file_name.len().checked_sub(5) {
        Some(i)
            if i > 0
                && file_name.is_char_boundary(i)
                && file_name[i..].eq_ignore_ascii_case(".mcap") =>
        {
            &file_name[..i]
        }
        _ => file_name,
    }
}

/// Names the output and summary of every input under `dir` (pure: no file is looked at).
/// Refuses two inputs that would write the same file, and an input that would overwrite the
/// batch's total.
pub fn assign(files: &[PathBuf], dir: &Path) -> Result<Vec<Job>, PlanError> {
    assign_with(files, dir, false)
}

/// [`assign`], the outputs bag folders with `bag` (`DIR/NAME/`, for an input `NAME.mcap`).
pub fn assign_with(files: &[PathBuf], dir: &Path, bag: bool) -> Result<Vec<Job>, PlanError> {
    let mut claimed: HashMap<String, &Path> = HashMap::new();
    let mut jobs = Vec::new();
    let mut conflicts = Vec::new();
    for input in files {
        let Some(name) = input.file_name().map(|n| n.to_string_lossy().into_owned()) else {
            return Err(PlanError(format!("{} has no file name", input.display())));
        };
        let summary = summary_name(&name);
        let name = if bag { stem(&name).to_owned() } else { name };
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
            bag,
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
    plan_with(inputs, dir, false)
}

/// [`plan`], the outputs bag folders with `bag` (see [`assign_with`]).
pub fn plan_with(inputs: &[PathBuf], dir: &Path, bag: bool) -> Result<Vec<Job>, PlanError> {
    if dir.exists() && !dir.is_dir() {
        return Err(PlanError(format!(
            "the output {} is a file: with several inputs, a folder or a pattern, -o names a folder",
            dir.display()
        )));
    }
    let dir = std::path::absolute(dir).map_err(|e| PlanError(format!("{}: {e}", dir.display())))?;
    let files = expand(inputs, Some(&dir))?;
    let jobs = assign_with(&files, &dir, bag)?;
    for job in &jobs {
        if job.output.exists() && crate::one_log::same_file(&job.input, &job.output) {
            return Err(PlanError(format!(
                "refusing to write the output over the input {}: choose an output folder other than the input's",
                job.input.display()
            )));
        }
    }
    Ok(jobs)
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn bag_outputs_are_folders_named_after_the_stem() {
        let dir = Path::new("/out");
        let jobs = assign_with(&[PathBuf::from("/x/a.mcap")], dir, true).unwrap();
        assert_eq!(jobs[0].output, Path::new("/out/a"));
        assert_eq!(jobs[0].summary, Path::new("/out/a.summary.json"));
        assert!(jobs[0].bag);
        // a.mcap and a.MCAP would share the folder a/
        let e = assign_with(
            &[PathBuf::from("/x/a.mcap"), PathBuf::from("/y/a.MCAP")],
            dir,
            true,
        )
        .unwrap_err();
        assert!(e.0.contains("/out/a"), "{e}");
    }
}
