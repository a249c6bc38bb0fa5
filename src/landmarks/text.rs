//! Line and field helpers of the text parsers: the CSV and lecture landmark maps, and the
//! lecture's LEGO log files ([`crate::import::lego`]). Columns are 1-based, in characters.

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

pub(super) fn is_skipped(line: &str) -> bool {
    let t = line.trim();
    t.is_empty() || t.starts_with('#')
}

pub(super) fn quoted(s: &str) -> String {
    format!("{s:?}")
}
