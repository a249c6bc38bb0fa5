//! Landmark maps as CSV in metres, with a header naming the columns.

use std::collections::HashMap;

use super::text::{end_column, parse_finite, quoted};
use super::{check_landmark, non_empty, Landmark, LandmarkMap, DEFAULT_FRAME_ID};
use crate::error::ParseError;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Column {
    Id,
    X,
    Y,
    Diameter,
}

/// Parses CSV in metres, as a spreadsheet exports it: a UTF-8 byte-order mark, quoted fields
/// (commas, quotes and line breaks inside them), CRLF or LF line ends, read by the `csv` crate.
/// The first record that is neither blank nor a `#` comment is the header, naming the columns
/// among `id`, `x`, `y`, `diameter` in any order (`x` and `y` required). An absent or empty `id`
/// defaults to the row's index, an absent or empty `diameter` to 0. Blank lines and `#` comment
/// lines are skipped anywhere; fields are trimmed. Errors name the line and the column (in
/// characters) of the field at fault.
pub fn parse_csv(text: &str, source: &str) -> Result<LandmarkMap, ParseError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = ::csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(::csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let mut header: Option<Vec<Column>> = None;
    let mut landmarks = Vec::new();
    let mut seen = HashMap::new();
    let mut record = ::csv::StringRecord::new();
    // lines counted up to `counted`, for the line numbers of records
    let (mut counted, mut lines_before) = (0, 0);
    loop {
        match reader.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(csv_error(&e, source)),
        }
        let at = record.position().expect("a record read has a position");
        let offset = record_start(text, at.byte() as usize);
        lines_before += text[counted..offset].matches('\n').count();
        counted = offset;
        let lineno = lines_before + 1;
        // the record's first line as written, for the columns of its fields
        let line = text[offset..].lines().next().unwrap_or("");
        let cols = field_columns(line);
        let cells: Vec<(usize, &str)> = record
            .iter()
            .enumerate()
            .map(|(i, cell)| (cols.get(i).copied().unwrap_or(1), cell))
            .collect();
        // a blank line of spaces, or an indented comment
        if cells.iter().all(|(_, c)| c.is_empty()) || cells[0].1.starts_with('#') {
            continue;
        }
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

/// The 1-based column (in characters) of each field of a CSV line: its first non-blank
/// character (the opening quote of a quoted field), or the field's start when it is empty.
/// Commas inside quotes do not split.
fn field_columns(line: &str) -> Vec<usize> {
    let mut out = Vec::new();
    let (mut col, mut start, mut quoted) = (0, 1, false);
    let mut first = None;
    for c in line.chars() {
        col += 1;
        if c == ',' && !quoted {
            out.push(first.unwrap_or(start));
            (start, first) = (col + 1, None);
            continue;
        }
        if c == '"' {
            quoted = !quoted;
        }
        if first.is_none() && !c.is_whitespace() {
            first = Some(col);
        }
    }
    out.push(first.unwrap_or(start));
    out
}

/// Where a record's first field starts: the `csv` crate's position of a record may be before the
/// line end (the `\n` of a CRLF), blank lines and `#` comment lines it skipped.
fn record_start(text: &str, mut at: usize) -> usize {
    loop {
        let rest = &text[at..];
        if rest.starts_with(['\r', '\n']) {
            at += 1;
        } else if rest.starts_with('#') {
            at += rest.find('\n').map_or(rest.len(), |i| i + 1);
        } else {
            return at;
        }
    }
}

/// A record the `csv` crate could not read, at its line.
fn csv_error(e: &::csv::Error, source: &str) -> ParseError {
    let line = e.position().map_or(0, |p| p.line() as usize);
    ParseError::new(source, line, 1, format!("invalid CSV: {e}"))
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
