//! Landmark maps in the lecture's text form, `L C x y diameter` in millimetres.

use std::collections::HashMap;

use super::text::{end_column, fields, is_skipped, parse_finite, quoted};
use super::{check_landmark, non_empty, Landmark, LandmarkMap, DEFAULT_FRAME_ID};
use crate::error::ParseError;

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
