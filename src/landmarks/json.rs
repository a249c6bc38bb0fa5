//! Landmark maps as JSON: [`parse_json`] validates each landmark while serde_json stands inside
//! it (so errors point at it), [`to_json`] writes the stable form attached to MCAP files.

use std::collections::HashMap;
use std::fmt;

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;

use super::{check_landmark, Landmark, LandmarkMap, DEFAULT_FRAME_ID};
use crate::error::ParseError;

/// Parses `{"frame_id": "map", "landmarks": [{"id": 0, "x": 1.291, "y": 1.881, "diameter":
/// 0.055}, ...]}` (metres). `frame_id` defaults to `"map"`, `id` to the landmark's index,
/// `diameter` to 0; unknown fields are errors. Errors carry serde_json's line and column; a
/// landmark that fails validation is reported at its closing `}`.
pub fn parse_json(text: &str, source: &str) -> Result<LandmarkMap, ParseError> {
    // a spreadsheet's or an editor's UTF-8 byte-order mark is not JSON's
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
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
