//! The landmark map: the cylinders' positions in the map frame, parsed from JSON
//! ([`parse_json`], `json.rs`), CSV ([`parse_csv`], `csv.rs`) or the lecture's `L C x y
//! diameter` text ([`parse_lecture`], `lecture.rs`), validated, and written back as stable JSON
//! ([`to_json`]: `landmarks.json`, the form attached to an MCAP). `posefix run --landmarks`
//! reads it with [`from_path`]; the LEGO import attaches it; eval, plot and viz draw it.
//!
//! Everything here is pure except [`from_path`], the one function that reads a file.

mod csv;
mod json;
mod lecture;
mod text;

pub use csv::parse_csv;
pub use json::{parse_json, to_json};
pub use lecture::parse_lecture;
pub(crate) use text::{end_column, fields, parse_finite};

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::error::ParseError;

/// One cylindrical landmark, in the map frame (metres).
#[derive(Debug, Clone, PartialEq)]
pub struct Landmark {
    pub id: u32,
    pub x: f64,
    pub y: f64,
    /// Cylinder diameter in metres; 0 when unknown.
    pub diameter: f64,
}

/// A validated landmark map: at least one landmark, finite coordinates, diameters >= 0, unique
/// ids (as returned by the parsers).
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkMap {
    /// The frame the coordinates are in (`"map"` unless the input says otherwise).
    pub frame_id: String,
    pub landmarks: Vec<Landmark>,
}

/// The frame id used when the input does not name one.
pub const DEFAULT_FRAME_ID: &str = "map";

/// Reading a landmark file failed: either the file could not be read, or its content is wrong.
#[derive(Debug, thiserror::Error)]
pub enum LandmarksError {
    #[error("cannot read landmark file {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Parse(#[from] ParseError),
}

/// Reads a landmark map from a file. The extension chooses the parser (`.json` → [`parse_json`],
/// `.csv` → [`parse_csv`], `.txt` → [`parse_lecture`], case-insensitive); any other extension
/// falls back to [`parse_auto`]. Messages name the file by its path.
pub fn from_path(path: &Path) -> Result<LandmarkMap, LandmarksError> {
    let text = std::fs::read_to_string(path).map_err(|source| LandmarksError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let source = path.display().to_string();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let map = match ext.as_deref() {
        Some("json") => parse_json(&text, &source)?,
        Some("csv") => parse_csv(&text, &source)?,
        Some("txt") => parse_lecture(&text, &source)?,
        _ => parse_auto(&text, &source)?,
    };
    Ok(map)
}

/// Picks the parser by content: text starting with `{` is JSON; if the first line that is
/// neither blank nor a `#` comment starts with `L` followed by whitespace, the lecture format;
/// anything else is CSV.
pub fn parse_auto(text: &str, source: &str) -> Result<LandmarkMap, ParseError> {
    let trimmed = text.trim_start_matches('\u{feff}').trim_start();
    if trimmed.starts_with('{') {
        return parse_json(text, source);
    }
    let first = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'));
    match first {
        Some(l) if l.starts_with("L ") || l.starts_with("L\t") => parse_lecture(text, source),
        _ => parse_csv(text, source),
    }
}

/// The checks every parser applies to a landmark (index = its 0-based position in the input).
/// Returns the message on failure.
fn check_landmark(
    l: &Landmark,
    index: usize,
    seen: &mut HashMap<u32, usize>,
) -> Result<(), String> {
    for (name, v) in [("x", l.x), ("y", l.y), ("diameter", l.diameter)] {
        if !v.is_finite() {
            return Err(format!(
                "landmark {index}: expected a finite {name}, found {v}"
            ));
        }
    }
    if l.diameter < 0.0 {
        return Err(format!(
            "landmark {index}: expected a diameter >= 0, found {}",
            l.diameter
        ));
    }
    if let Some(prev) = seen.insert(l.id, index) {
        return Err(format!(
            "landmark {index}: duplicate id {} (already used by landmark {prev})",
            l.id
        ));
    }
    Ok(())
}

fn non_empty(map: LandmarkMap, source: &str) -> Result<LandmarkMap, ParseError> {
    if map.landmarks.is_empty() {
        return Err(ParseError::new(
            source,
            0,
            0,
            "expected at least one landmark, found none",
        ));
    }
    Ok(map)
}

#[cfg(test)]
mod tests;
