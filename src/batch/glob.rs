//! Glob patterns of the batch's inputs, matched against the file system as a shell would.

use std::path::{Path, PathBuf};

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
}
