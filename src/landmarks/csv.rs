//! Landmark maps as CSV in metres, with a header naming the columns.

use std::collections::HashMap;

use super::text::{end_column, is_skipped, parse_finite, quoted};
use super::{check_landmark, non_empty, Landmark, LandmarkMap, DEFAULT_FRAME_ID};
use crate::error::ParseError;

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
