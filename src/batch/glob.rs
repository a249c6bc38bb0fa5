//! Glob patterns of the batch's inputs, matched against the file system as a shell would:
//! the pattern compiled by `globset`, the folders walked by `walkdir`.

use globset::GlobBuilder;
use std::path::{Component, Path, PathBuf};
use walkdir::WalkDir;

/// The existing paths matching a pattern, sorted: `*` any characters but `/`, `?` one, `[abc]`,
/// `[a-z]`, `[!a]` one of (not of) a set, `**` as a whole component any folders (none too).
/// As in a shell, wildcards do not match a leading `.`: a hidden file or folder is matched only
/// by a pattern whose component names it with its dot (`.*`, `logs/.old/*.mcap`). Links to
/// folders are not followed below the pattern's literal start.
pub fn glob(pattern: &str) -> Result<Vec<PathBuf>, String> {
    let parts: Vec<&str> = pattern.split('/').filter(|p| !p.is_empty()).collect();
    if parts.iter().any(|p| p.contains("**") && *p != "**") {
        return Err("`**` must be a whole path component (as in `logs/**/*.mcap`)".into());
    }
    let matcher = GlobBuilder::new(pattern)
        .literal_separator(true)
        .backslash_escape(true)
        .build()
        .map_err(|e| e.kind().to_string())?
        .compile_matcher();
    // the folder to walk: the components before the first wildcard, as written
    let wild = |p: &&str| p.contains(['*', '?', '[']);
    let literal = parts.iter().take_while(|p| !wild(p)).count();
    let mut base = PathBuf::from(if pattern.starts_with('/') { "/" } else { "" });
    for p in &parts[..literal] {
        base.push(p);
    }
    let rest = &parts[literal..];
    if rest.is_empty() {
        return Ok(if base.exists() {
            vec![base]
        } else {
            Vec::new()
        });
    }
    let depth = if rest.contains(&"**") {
        usize::MAX
    } else {
        rest.len()
    };
    let hidden_ok = rest.iter().any(|p| p.starts_with('.'));
    let root = if base.as_os_str().is_empty() {
        Path::new(".")
    } else {
        base.as_path()
    };
    let mut out = Vec::new();
    let walk = WalkDir::new(root)
        .min_depth(1)
        .max_depth(depth)
        .into_iter()
        .filter_entry(|e| {
            e.depth() == 0 || hidden_ok || !e.file_name().to_string_lossy().starts_with('.')
        });
    // folders that cannot be read are left out, as a shell leaves them out
    for entry in walk.flatten() {
        // the path as the pattern writes it: `logs/a.mcap`, not `./logs/a.mcap`
        let path: PathBuf = if base.as_os_str().is_empty() {
            entry
                .path()
                .components()
                .filter(|c| *c != Component::CurDir)
                .collect()
        } else {
            entry.path().to_path_buf()
        };
        if matcher.is_match(&path) {
            out.push(path);
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_match_as_a_shell_matches() {
        let dir = std::env::temp_dir().join(format!("posefix-glob-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for f in [
            "a.mcap",
            "a.mcap.tmp",
            ".h.mcap",
            "run_07.mcap",
            "run_7.mcap",
            "run_2x",
            "run_9x",
            "a[.mcap",
            "sub/b.mcap",
            "sub/deep/c.mcap",
            ".hidden/d.mcap",
        ] {
            let p = dir.join(f);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, "").unwrap();
        }
        let names = |pattern: &str| -> Vec<String> {
            glob(&format!("{}/{pattern}", dir.display()))
                .unwrap()
                .iter()
                .map(|p| p.strip_prefix(&dir).unwrap().display().to_string())
                .collect()
        };
        assert_eq!(
            names("*.mcap"),
            ["a.mcap", "a[.mcap", "run_07.mcap", "run_7.mcap"]
        );
        assert_eq!(names(".*.mcap"), [".h.mcap"]);
        assert_eq!(names("run_??.mcap"), ["run_07.mcap"]);
        assert_eq!(names("run_[0-3]*"), ["run_07.mcap", "run_2x"]);
        assert_eq!(names("run_[!0-3]*"), ["run_7.mcap", "run_9x"]);
        assert_eq!(names("a[[].mcap"), ["a[.mcap"]);
        assert_eq!(
            names("**/*.mcap"),
            [
                "a.mcap",
                "a[.mcap",
                "run_07.mcap",
                "run_7.mcap",
                "sub/b.mcap",
                "sub/deep/c.mcap"
            ]
        );
        assert_eq!(names("sub/**/*.mcap"), ["sub/b.mcap", "sub/deep/c.mcap"]);
        assert_eq!(names("s*"), ["sub"]);
        assert_eq!(names("*/*.mcap"), ["sub/b.mcap"]);
        assert_eq!(names(".hidden/*"), [".hidden/d.mcap"]);
        assert!(names("*.nothing").is_empty());
        assert_eq!(names("sub"), ["sub"]);
        assert!(glob(&format!("{}/a**.mcap", dir.display()))
            .unwrap_err()
            .contains("whole path component"));
        assert!(glob(&format!("{}/a[.mcap", dir.display()))
            .unwrap_err()
            .contains("unclosed"));
        // relative patterns give relative paths
        let here = std::env::current_dir().unwrap();
        let rel = dir.strip_prefix("/").unwrap();
        let up = here.components().count() - 1;
        let rel = std::iter::repeat_n("..", up)
            .collect::<PathBuf>()
            .join(rel)
            .join("sub/*.mcap");
        assert_eq!(glob(&rel.display().to_string()).unwrap().len(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
