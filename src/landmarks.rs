//! The landmark map: the cylinders' positions in the map frame, parsed from JSON, CSV or the
//! lecture's `L C x y diameter` text, validated, and written back as stable JSON
//! (`landmarks.json`, the form attached to an MCAP).
//!
//! Everything here is pure except [`from_path`], the one function that reads a file.

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;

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
    #[error("cannot read landmark file {}: {source}", path.display())]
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

// ---------------------------------------------------------------------------------------------
// JSON

/// Parses `{"frame_id": "map", "landmarks": [{"id": 0, "x": 1.291, "y": 1.881, "diameter":
/// 0.055}, ...]}` (metres). `frame_id` defaults to `"map"`, `id` to the landmark's index,
/// `diameter` to 0; unknown fields are errors. Errors carry serde_json's line and column; a
/// landmark that fails validation is reported at its closing `}`.
pub fn parse_json(text: &str, source: &str) -> Result<LandmarkMap, ParseError> {
    let raw: RawMap = serde_json::from_str(text).map_err(|e| json_error(&e, source))?;
    Ok(LandmarkMap {
        frame_id: raw.frame_id.0,
        landmarks: raw.landmarks.0,
    })
}

fn json_error(e: &serde_json::Error, source: &str) -> ParseError {
    let full = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    let message = full.strip_suffix(&suffix).unwrap_or(&full);
    ParseError::new(
        source,
        e.line(),
        e.column(),
        format!("invalid landmark JSON: {message}"),
    )
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    #[serde(default)]
    frame_id: FrameId,
    landmarks: LandmarkList,
}

struct FrameId(String);

impl Default for FrameId {
    fn default() -> Self {
        FrameId(DEFAULT_FRAME_ID.to_string())
    }
}

impl<'de> Deserialize<'de> for FrameId {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        if s.trim().is_empty() {
            return Err(de::Error::custom(
                "expected a non-empty frame_id, found \"\"",
            ));
        }
        Ok(FrameId(s))
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLandmark {
    id: Option<u32>,
    x: f64,
    y: f64,
    #[serde(default)]
    diameter: f64,
}

struct LandmarkList(Vec<Landmark>);

impl<'de> Deserialize<'de> for LandmarkList {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct ListVisitor;
        impl<'de> Visitor<'de> for ListVisitor {
            type Value = LandmarkList;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an array of landmarks")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<LandmarkList, A::Error> {
                let mut out = Vec::new();
                let mut seen = HashMap::new();
                loop {
                    let seed = LandmarkSeed {
                        index: out.len(),
                        seen: &mut seen,
                    };
                    match seq.next_element_seed(seed)? {
                        Some(l) => out.push(l),
                        None => break,
                    }
                }
                if out.is_empty() {
                    return Err(de::Error::custom(
                        "expected at least one landmark, found an empty array",
                    ));
                }
                Ok(LandmarkList(out))
            }
        }
        d.deserialize_seq(ListVisitor)
    }
}

/// Deserializes one landmark and validates it while the parser still stands inside its object,
/// so that serde_json reports a validation error at this landmark (its closing `}`).
struct LandmarkSeed<'a> {
    index: usize,
    seen: &'a mut HashMap<u32, usize>,
}

impl<'de> DeserializeSeed<'de> for LandmarkSeed<'_> {
    type Value = Landmark;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Landmark, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for LandmarkSeed<'_> {
    type Value = Landmark;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a landmark object {\"id\", \"x\", \"y\", \"diameter\"}")
    }
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Landmark, A::Error> {
        let raw = RawLandmark::deserialize(de::value::MapAccessDeserializer::new(map))?;
        let index = self.index;
        let id = match raw.id {
            Some(id) => id,
            None => u32::try_from(index).map_err(|_| {
                de::Error::custom(format!(
                    "landmark {index}: too many landmarks for default ids"
                ))
            })?,
        };
        let l = Landmark {
            id,
            x: raw.x,
            y: raw.y,
            diameter: raw.diameter,
        };
        check_landmark(&l, index, self.seen).map_err(de::Error::custom)?;
        Ok(l)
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

// ---------------------------------------------------------------------------------------------
// Text helpers shared with the lecture log parsers (`crate::lego`).

/// Splits a line into whitespace-separated fields, each with its 1-based column (in characters).
pub(crate) fn fields(line: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut start: Option<(usize, usize)> = None; // (byte offset, column)
    let mut col = 0;
    for (i, c) in line.char_indices() {
        col += 1;
        if c.is_whitespace() {
            if let Some((b, sc)) = start.take() {
                out.push((sc, &line[b..i]));
            }
        } else if start.is_none() {
            start = Some((i, col));
        }
    }
    if let Some((b, sc)) = start {
        out.push((sc, &line[b..]));
    }
    out
}

/// The 1-based column just after the last character of `line` (ignoring trailing whitespace):
/// where a missing field would have been.
pub(crate) fn end_column(line: &str) -> usize {
    line.trim_end().chars().count() + 1
}

/// Parses a finite decimal number (`nan`/`inf` and overflowing values are refused).
pub(crate) fn parse_finite(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

fn is_skipped(line: &str) -> bool {
    let t = line.trim();
    t.is_empty() || t.starts_with('#')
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

// ---------------------------------------------------------------------------------------------
// CSV

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Column {
    Id,
    X,
    Y,
    Diameter,
}

/// Parses CSV in metres. The first line that is neither blank nor a `#` comment is the header,
/// naming the columns among `id`, `x`, `y`, `diameter` in any order (`x` and `y` required). An
/// absent or empty `id` defaults to the row's index, an absent or empty `diameter` to 0. Blank
/// lines and `#` comment lines are skipped anywhere; fields are trimmed; quoting is not supported.
pub fn parse_csv(text: &str, source: &str) -> Result<LandmarkMap, ParseError> {
    let mut header: Option<Vec<Column>> = None;
    let mut landmarks = Vec::new();
    let mut seen = HashMap::new();
    for (n, line) in text.lines().enumerate() {
        let lineno = n + 1;
        if is_skipped(line) {
            continue;
        }
        let cells = csv_cells(line);
        let Some(columns) = &header else {
            header = Some(csv_header(&cells, line, lineno, source)?);
            continue;
        };
        if cells.len() != columns.len() {
            let col = cells
                .get(columns.len())
                .map_or_else(|| end_column(line), |c| c.0);
            return Err(ParseError::new(
                source,
                lineno,
                col,
                format!(
                    "expected {} comma-separated fields as in the header, found {}",
                    columns.len(),
                    cells.len()
                ),
            ));
        }
        let index = landmarks.len();
        let (mut id, mut x, mut y, mut diameter) = (None, None, None, 0.0);
        for (&column, &(col, cell)) in columns.iter().zip(&cells) {
            let bad = |what: &str| {
                ParseError::new(
                    source,
                    lineno,
                    col,
                    format!("expected {what}, found {}", quoted(cell)),
                )
            };
            match column {
                Column::Id if cell.is_empty() => {}
                Column::Id => {
                    id = Some(cell.parse::<u32>().map_err(|_| bad("an integer id >= 0"))?)
                }
                Column::X => x = Some(parse_finite(cell).ok_or_else(|| bad("x in metres"))?),
                Column::Y => y = Some(parse_finite(cell).ok_or_else(|| bad("y in metres"))?),
                Column::Diameter if cell.is_empty() => {}
                Column::Diameter => {
                    diameter = parse_finite(cell).ok_or_else(|| bad("a diameter in metres"))?
                }
            }
        }
        let (Some(x), Some(y)) = (x, y) else {
            unreachable!("the header requires x and y")
        };
        let id = match id {
            Some(id) => id,
            None => u32::try_from(index).map_err(|_| {
                ParseError::new(source, lineno, 1, "too many landmarks for default ids")
            })?,
        };
        let l = Landmark { id, x, y, diameter };
        if let Err(message) = check_landmark(&l, index, &mut seen) {
            // Point at the cell at fault: the id for duplicates, the diameter otherwise.
            let want = if message.contains("duplicate") {
                Column::Id
            } else {
                Column::Diameter
            };
            let col = columns
                .iter()
                .position(|&c| c == want)
                .map_or(1, |i| cells[i].0);
            return Err(ParseError::new(source, lineno, col, message));
        }
        landmarks.push(l);
    }
    if header.is_none() {
        return Err(ParseError::new(
            source,
            0,
            0,
            "expected a CSV header naming columns x,y[,id,diameter], found no lines",
        ));
    }
    non_empty(
        LandmarkMap {
            frame_id: DEFAULT_FRAME_ID.to_string(),
            landmarks,
        },
        source,
    )
}

/// Splits a CSV line at commas into trimmed cells with the 1-based column of each cell's first
/// non-blank character (or of the cell's start when it is empty).
fn csv_cells(line: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut col = 1;
    for raw in line.split(',') {
        let lead = raw.chars().take_while(|c| c.is_whitespace()).count();
        let cell = raw.trim();
        out.push((if cell.is_empty() { col } else { col + lead }, cell));
        col += raw.chars().count() + 1;
    }
    out
}

fn csv_header(
    cells: &[(usize, &str)],
    line: &str,
    lineno: usize,
    source: &str,
) -> Result<Vec<Column>, ParseError> {
    let mut columns = Vec::new();
    for &(col, name) in cells {
        let c = match name.to_ascii_lowercase().as_str() {
            "id" => Column::Id,
            "x" => Column::X,
            "y" => Column::Y,
            "diameter" => Column::Diameter,
            _ => {
                return Err(ParseError::new(
                    source,
                    lineno,
                    col,
                    format!(
                        "expected a column name among id, x, y, diameter, found {}",
                        quoted(name)
                    ),
                ))
            }
        };
        if columns.contains(&c) {
            return Err(ParseError::new(
                source,
                lineno,
                col,
                format!("duplicate column {}", quoted(name)),
            ));
        }
        columns.push(c);
    }
    for (need, name) in [(Column::X, "x"), (Column::Y, "y")] {
        if !columns.contains(&need) {
            return Err(ParseError::new(
                source,
                lineno,
                end_column(line),
                format!("expected a header with columns x and y, found no column {name:?}"),
            ));
        }
    }
    Ok(columns)
}

fn quoted(s: &str) -> String {
    format!("{s:?}")
}

// ---------------------------------------------------------------------------------------------
// Lecture text

/// Parses the lecture's map `L C x y diameter` (whitespace separated, millimetres, one cylinder
/// a line), converting to metres; ids are 0, 1, ... in order. Blank lines and `#` comment lines
/// are skipped.
pub fn parse_lecture(text: &str, source: &str) -> Result<LandmarkMap, ParseError> {
    let mut landmarks = Vec::new();
    let mut seen = HashMap::new();
    for (n, line) in text.lines().enumerate() {
        let lineno = n + 1;
        if is_skipped(line) {
            continue;
        }
        let f = fields(line);
        let err = |col: usize, msg: String| ParseError::new(source, lineno, col, msg);
        if f[0].1 != "L" {
            return Err(err(
                f[0].0,
                format!(
                    "expected a landmark line starting with \"L\", found {}",
                    quoted(f[0].1)
                ),
            ));
        }
        if f.len() != 5 {
            let col = f.get(5).map_or_else(|| end_column(line), |t| t.0);
            return Err(err(
                col,
                format!("expected 5 fields \"L C x y diameter\", found {}", f.len()),
            ));
        }
        if f[1].1 != "C" {
            return Err(err(
                f[1].0,
                format!(
                    "expected landmark type \"C\" (cylinder), found {}",
                    quoted(f[1].1)
                ),
            ));
        }
        let mut v = [0.0; 3];
        for (slot, (&(col, tok), what)) in
            v.iter_mut().zip(f[2..].iter().zip(["x", "y", "diameter"]))
        {
            *slot = parse_finite(tok)
                .ok_or_else(|| err(col, format!("expected {what} in mm, found {}", quoted(tok))))?
                / 1000.0;
        }
        let index = landmarks.len();
        let id = u32::try_from(index).map_err(|_| err(1, "too many landmarks".to_string()))?;
        let l = Landmark {
            id,
            x: v[0],
            y: v[1],
            diameter: v[2],
        };
        check_landmark(&l, index, &mut seen).map_err(|m| err(f[4].0, m))?;
        landmarks.push(l);
    }
    non_empty(
        LandmarkMap {
            frame_id: DEFAULT_FRAME_ID.to_string(),
            landmarks,
        },
        source,
    )
}

// ---------------------------------------------------------------------------------------------
// Output

/// Writes the map as pretty JSON in the format [`parse_json`] reads, one landmark a line, keys
/// in the order `id, x, y, diameter`, numbers in their shortest round-trip form, ending with a
/// newline. Same map → same bytes, and `parse_json(&to_json(m))` gives `m` back (for maps that
/// pass validation; a non-finite value would be written as `null`).
pub fn to_json(map: &LandmarkMap) -> String {
    let num = |v: f64| serde_json::to_string(&v).expect("f64 serializes");
    let mut out = String::new();
    out.push_str("{\n");
    out.push_str(&format!(
        "  \"frame_id\": {},\n",
        serde_json::to_string(&map.frame_id).expect("string serializes")
    ));
    out.push_str("  \"landmarks\": [");
    for (i, l) in map.landmarks.iter().enumerate() {
        out.push_str(if i == 0 { "\n" } else { ",\n" });
        out.push_str(&format!(
            "    {{\"id\": {}, \"x\": {}, \"y\": {}, \"diameter\": {}}}",
            l.id,
            num(l.x),
            num(l.y),
            num(l.diameter)
        ));
    }
    out.push_str(if map.landmarks.is_empty() {
        "]\n"
    } else {
        "\n  ]\n"
    });
    out.push_str("}\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The content of the lecture's `robot_arena_landmarks.txt` (tabs, CRLF, no final newline).
    const LECTURE: &str = "L C 1291.0\t1881.0\t55.0\r\nL C 482.0\t682.0\t55.0\r\nL C 1191.0\t747.0\t55.0\r\n\
                           L C 1693.0\t1043.0\t55.0\r\nL C 383.0\t1458.0\t55.0\r\nL C 1805.0\t190.0\t55.0";

    fn lm(id: u32, x: f64, y: f64, diameter: f64) -> Landmark {
        Landmark { id, x, y, diameter }
    }

    fn at(e: &ParseError) -> (usize, usize) {
        (e.line, e.column)
    }

    #[test]
    fn lecture_file_gives_six_landmarks_in_metres() {
        let m = parse_lecture(LECTURE, "robot_arena_landmarks.txt").unwrap();
        assert_eq!(m.frame_id, "map");
        assert_eq!(m.landmarks.len(), 6);
        assert_eq!(m.landmarks[0], lm(0, 1.291, 1.881, 0.055));
        assert_eq!(m.landmarks[5], lm(5, 1.805, 0.190, 0.055));
        assert_eq!(parse_auto(LECTURE, "x").unwrap(), m);
    }

    #[test]
    fn lecture_errors() {
        let e = parse_lecture("L C 1 2 3\n\nL C 1291.0 1881.0\n", "lm.txt").unwrap_err();
        assert_eq!(at(&e), (3, 18), "{e}");
        assert!(
            e.message.contains("expected 5 fields") && e.message.contains("found 4"),
            "{e}"
        );
        let e = parse_lecture("L C 1 2 3 4\n", "lm.txt").unwrap_err();
        assert_eq!(at(&e), (1, 11), "{e}");
        let e = parse_lecture("L C 1 2x 3\n", "lm.txt").unwrap_err();
        assert_eq!(at(&e), (1, 7), "{e}");
        assert_eq!(e.to_string(), "lm.txt:1:7: expected y in mm, found \"2x\"");
        let e = parse_lecture("L X 1 2 3\n", "lm.txt").unwrap_err();
        assert_eq!(at(&e), (1, 3), "{e}");
        let e = parse_lecture("  P C 1 2 3\n", "lm.txt").unwrap_err();
        assert_eq!(at(&e), (1, 3), "{e}");
        let e = parse_lecture("L C 1 2 -3\n", "lm.txt").unwrap_err();
        assert_eq!(at(&e), (1, 9), "{e}");
        assert!(e.message.contains("diameter >= 0"), "{e}");
        let e = parse_lecture("L C nan 2 3\n", "lm.txt").unwrap_err();
        assert_eq!(at(&e), (1, 5), "{e}");
        let e = parse_lecture("# nothing\n\n", "lm.txt").unwrap_err();
        assert_eq!(
            e.to_string(),
            "lm.txt: expected at least one landmark, found none"
        );
    }

    #[test]
    fn json_with_defaults() {
        let text = r#"{"landmarks": [{"x": 1, "y": 2}, {"id": 7, "x": -0.5, "y": 3.25, "diameter": 0.1}]}"#;
        let m = parse_json(text, "lm.json").unwrap();
        assert_eq!(m.frame_id, "map");
        assert_eq!(
            m.landmarks,
            vec![lm(0, 1.0, 2.0, 0.0), lm(7, -0.5, 3.25, 0.1)]
        );
        let m = parse_auto(
            "\n  {\"frame_id\": \"world\", \"landmarks\": [{\"x\": 1, \"y\": 2}]}",
            "s",
        )
        .unwrap();
        assert_eq!(m.frame_id, "world");
    }

    #[test]
    fn json_errors_keep_line_and_column() {
        let text = "{\n  \"landmarks\": [\n    {\"id\": 0, \"x\": 1, \"y\": 2},\n    {\"id\": 1, \"y\": 2}\n  ]\n}\n";
        let e = parse_json(text, "lm.json").unwrap_err();
        assert_eq!(e.line, 4, "{e}");
        assert!(e.message.contains("missing field `x`"), "{e}");
        assert!(!e.message.contains("at line"), "{e}");
        assert_eq!(
            e.to_string(),
            format!(
                "lm.json:4:{}: invalid landmark JSON: missing field `x`",
                e.column
            )
        );

        let text = "{\"landmarks\": [\n{\"x\": 1, \"y\": 2, \"z\": 3}]}";
        let e = parse_json(text, "lm.json").unwrap_err();
        assert_eq!(e.line, 2, "{e}");
        assert!(e.message.contains("unknown field `z`"), "{e}");

        let text = "{\"landmarks\": [{\"x\": 1, \"y\": 2}], \"units\": \"m\"}";
        let e = parse_json(text, "lm.json").unwrap_err();
        assert!(e.message.contains("unknown field `units`"), "{e}");

        let text = "{\"landmarks\": [\n{\"x\": 1, \"y\": \"2\"}]}";
        let e = parse_json(text, "lm.json").unwrap_err();
        assert_eq!(e.line, 2, "{e}");
        assert!(e.message.contains("expected f64"), "{e}");

        let text = "{\"landmarks\": [\n  {\"id\": 3, \"x\": 1, \"y\": 2},\n  {\"id\": 3, \"x\": 5, \"y\": 6}\n]}";
        let e = parse_json(text, "lm.json").unwrap_err();
        assert_eq!(e.line, 3, "{e}");
        assert!(e.message.contains("duplicate id 3"), "{e}");

        let text = "{\"landmarks\": [\n  {\"x\": 1, \"y\": 2, \"diameter\": -1}\n]}";
        let e = parse_json(text, "lm.json").unwrap_err();
        assert_eq!(e.line, 2, "{e}");
        assert!(e.message.contains("diameter >= 0"), "{e}");

        let e = parse_json("{\"landmarks\": []}", "lm.json").unwrap_err();
        assert!(e.message.contains("at least one landmark"), "{e}");
        let e = parse_json(
            "{\"frame_id\": \"\", \"landmarks\": [{\"x\": 1, \"y\": 2}]}",
            "lm.json",
        )
        .unwrap_err();
        assert!(e.message.contains("non-empty frame_id"), "{e}");
    }

    #[test]
    fn csv_any_column_order() {
        let text = "# my map\n\ny, x ,diameter,id\n1.881,1.291,0.055,4\n\n# second\n2,1,,\n";
        let m = parse_csv(text, "lm.csv").unwrap();
        assert_eq!(
            m.landmarks,
            vec![lm(4, 1.291, 1.881, 0.055), lm(1, 1.0, 2.0, 0.0)]
        );
        let m = parse_auto("x,y\n1,2\r\n3,4\r\n", "s").unwrap();
        assert_eq!(
            m.landmarks,
            vec![lm(0, 1.0, 2.0, 0.0), lm(1, 3.0, 4.0, 0.0)]
        );
    }

    #[test]
    fn csv_errors() {
        let e = parse_csv("id,x,y\n0,1.0,2.0\n1, 1.5a,2\n", "lm.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "lm.csv:3:4: expected x in metres, found \"1.5a\""
        );
        let e = parse_csv("id,x,y\n0,1.0\n", "lm.csv").unwrap_err();
        assert_eq!(at(&e), (2, 6), "{e}");
        assert!(
            e.message.contains("expected 3") && e.message.contains("found 2"),
            "{e}"
        );
        let e = parse_csv("id,x,y\n0,1.0,2,9\n", "lm.csv").unwrap_err();
        assert_eq!(at(&e), (2, 9), "{e}");
        let e = parse_csv("id,x,z\n", "lm.csv").unwrap_err();
        assert_eq!(at(&e), (1, 6), "{e}");
        let e = parse_csv("id,x\n", "lm.csv").unwrap_err();
        assert!(e.message.contains("no column \"y\""), "{e}");
        let e = parse_csv("x,y,id\n1,2,5\n3,4,5\n", "lm.csv").unwrap_err();
        assert_eq!(at(&e), (3, 5), "{e}");
        assert!(e.message.contains("duplicate id 5"), "{e}");
        let e = parse_csv("x,y,id\n1,2,-1\n", "lm.csv").unwrap_err();
        assert_eq!(at(&e), (2, 5), "{e}");
        let e = parse_csv("x,y,diameter\n1,2,-0.1\n", "lm.csv").unwrap_err();
        assert_eq!(at(&e), (2, 5), "{e}");
        let e = parse_csv("x,y\n", "lm.csv").unwrap_err();
        assert!(e.message.contains("at least one landmark"), "{e}");
        let e = parse_csv("", "lm.csv").unwrap_err();
        assert_eq!(e.line, 0, "{e}");
    }

    #[test]
    fn to_json_round_trips_and_is_stable() {
        let m = LandmarkMap {
            frame_id: "map \"a\"".to_string(),
            landmarks: vec![
                lm(0, 1.291, 1.881, 0.055),
                lm(9, -0.1, 1e-7, 0.0),
                lm(2, 1.0 / 3.0, 12345.678, 0.5),
            ],
        };
        let j = to_json(&m);
        assert_eq!(j, to_json(&m.clone()));
        let back = parse_json(&j, "landmarks.json").unwrap();
        assert_eq!(back, m);
        assert_eq!(to_json(&back), j);
        assert_eq!(parse_auto(&j, "s").unwrap(), m);
        let lecture = parse_lecture(LECTURE, "l").unwrap();
        let j = to_json(&lecture);
        assert!(j.starts_with("{\n  \"frame_id\": \"map\",\n  \"landmarks\": [\n    {\"id\": 0, \"x\": 1.291, \"y\": 1.881, \"diameter\": 0.055},\n"), "{j}");
        assert!(j.ends_with("\n  ]\n}\n"), "{j}");
        assert_eq!(parse_json(&j, "l").unwrap(), lecture);
    }

    #[test]
    fn from_path_picks_by_extension_and_names_the_path() {
        let dir =
            std::env::temp_dir().join(format!("posefix-landmarks-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("map.csv");
        std::fs::write(&csv, "x,y\n1,2\n").unwrap();
        assert_eq!(
            from_path(&csv).unwrap().landmarks,
            vec![lm(0, 1.0, 2.0, 0.0)]
        );
        let txt = dir.join("map.txt");
        std::fs::write(&txt, "x,y\n1,2\n").unwrap();
        let e = from_path(&txt).unwrap_err();
        assert!(
            matches!(&e, LandmarksError::Parse(p) if p.source == txt.display().to_string() && p.line == 1),
            "{e}"
        );
        let other = dir.join("map.landmarks");
        std::fs::write(&other, LECTURE).unwrap();
        assert_eq!(from_path(&other).unwrap().landmarks.len(), 6);
        let missing = dir.join("nope.json");
        let e = from_path(&missing).unwrap_err();
        assert!(matches!(e, LandmarksError::Io { .. }));
        assert!(e.to_string().contains("nope.json"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
