//! `foxglove.SceneUpdate`: entities for Foxglove's 3D panel, in both Foxglove encodings.
//!
//! The structs cover what posefix draws (arrows, cubes, spheres, cylinders, lines, texts and
//! metadata); the schema's other primitive lists (`triangles`, `models`) are always
//! empty: written as `[]` in JSON (the published JSON Schema requires every field) and left out
//! in protobuf. The protobuf schema is the full published `foxglove.SceneUpdate`
//! (`schemas/foxglove/foxglove/SceneUpdate.proto` and the files it imports; its Schema data is
//! [`proto::schema_data`]`(SCENE_UPDATE)`), the JSON Schema `schemas/foxglove/foxglove.SceneUpdate.json`
//! ([`json_schema`]).
//!
//! Only finite numbers validate against the JSON Schema; the JSON encoder writes a non-finite
//! number as `null` (serde_json's spelling), so callers give finite values.
//!
//! [`proto::schema_data`]: super::proto::schema_data

use super::json::Writer;
use super::{DecodeError, DecodeErrorKind, Pose, Quaternion, Timestamp, Vector3};
use prost::encoding::{decode_key, decode_varint, WireType};
use serde_json::Value;

/// Schema name of `foxglove.SceneUpdate`.
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";

const SCENE_UPDATE_SCHEMA: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/schemas/foxglove/foxglove.SceneUpdate.json"
));

/// The JSON Schema of `foxglove.SceneUpdate` (one self-contained document), for an MCAP Schema
/// record of encoding `jsonschema`.
pub fn json_schema() -> &'static str {
    SCENE_UPDATE_SCHEMA
}

/// `foxglove.Color`, components from 0 to 1.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    pub const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Self {
        Color { r, g, b, a }
    }
}

/// A Foxglove duration (`google.protobuf.Duration` in protobuf, `{"sec", "nsec"}` in JSON).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Duration {
    pub sec: i32,
    pub nsec: u32,
}

impl Duration {
    /// The duration of `nanos` nanoseconds (saturating at `i32::MAX` seconds).
    pub fn from_nanos(nanos: u64) -> Self {
        Duration {
            sec: i32::try_from(nanos / 1_000_000_000).unwrap_or(i32::MAX),
            nsec: (nanos % 1_000_000_000) as u32,
        }
    }
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

/// `foxglove.ArrowPrimitive`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ArrowPrimitive {
    pub pose: Pose,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

/// `foxglove.CubePrimitive`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CubePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.SpherePrimitive` (`size`: the diameters).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SpherePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.CylinderPrimitive`: flat faces perpendicular to z; `bottom_scale` / `top_scale`
/// (1 for a plain cylinder) scale the faces' diameters.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CylinderPrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

/// `foxglove.LinePrimitive.Type`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LineType {
    /// 0-1, 1-2, ..., (n-1)-n.
    #[default]
    LineStrip = 0,
    /// A strip closed back to the first point.
    LineLoop = 1,
    /// 0-1, 2-3, ...
    LineList = 2,
}

/// `foxglove.LinePrimitive` (`points` are `foxglove.Point3`; one colour for the whole line,
/// no per-point colours or indices).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinePrimitive {
    pub r#type: LineType,
    pub pose: Pose,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Vector3>,
    pub color: Color,
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TextPrimitive {
    pub pose: Pose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

/// `foxglove.SceneEntityDeletion.Type`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeletionType {
    /// The entity with the deletion's `id`.
    #[default]
    MatchingId = 0,
    /// Every entity of the topic.
    All = 1,
}

/// `foxglove.SceneEntityDeletion`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneEntityDeletion {
    pub timestamp: Timestamp,
    pub r#type: DeletionType,
    pub id: String,
}

/// `foxglove.SceneEntity` (without `triangles` and `models`, always empty here).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneEntity {
    pub timestamp: Timestamp,
    pub frame_id: String,
    pub id: String,
    /// Zero: until replaced or deleted.
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: Vec<ArrowPrimitive>,
    pub cubes: Vec<CubePrimitive>,
    pub spheres: Vec<SpherePrimitive>,
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub texts: Vec<TextPrimitive>,
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneUpdate {
    pub deletions: Vec<SceneEntityDeletion>,
    pub entities: Vec<SceneEntity>,
}

// ---------------------------------------------------------------------------------------------
// JSON
// ---------------------------------------------------------------------------------------------

/// The `json` message bytes of a SceneUpdate: every field of the schema, compact, the members
/// of every object in the order of their names (as serde_json writes a `Value`'s), non-finite
/// numbers as `null`.
pub fn encode_json(m: &SceneUpdate) -> Vec<u8> {
    let mut out = Vec::with_capacity(512);
    encode_json_into(m, &mut out);
    out
}

/// Appends [`encode_json`]'s bytes to `out`.
pub fn encode_json_into(m: &SceneUpdate, out: &mut Vec<u8>) {
    let w = &mut Writer(out);
    w.object(|w| {
        w.key("deletions").list(&m.deletions, |w, d| {
            w.object(|w| {
                w.key("id").serde_string(&d.id);
                w.key("timestamp");
                j_time(w, d.timestamp);
                w.key("type").integer(d.r#type as u64);
            });
        });
        w.key("entities").list(&m.entities, j_entity);
    });
}

fn j_time(w: &mut Writer<'_>, t: Timestamp) {
    let t = Timestamp::from_nanos(t.to_nanos());
    w.object(|w| {
        w.key("nsec").integer(u64::from(t.nsec));
        w.key("sec").integer(u64::from(t.sec));
    });
}

fn j_vec(w: &mut Writer<'_>, v: &Vector3) {
    w.object(|w| {
        w.key("x").number_or_null(v.x);
        w.key("y").number_or_null(v.y);
        w.key("z").number_or_null(v.z);
    });
}

fn j_pose(w: &mut Writer<'_>, p: &Pose) {
    let q = &p.orientation;
    w.object(|w| {
        w.key("orientation").object(|w| {
            w.key("w").number_or_null(q.w);
            w.key("x").number_or_null(q.x);
            w.key("y").number_or_null(q.y);
            w.key("z").number_or_null(q.z);
        });
        w.key("position");
        j_vec(w, &p.position);
    });
}

fn j_color(w: &mut Writer<'_>, c: &Color) {
    w.object(|w| {
        w.key("a").number_or_null(c.a);
        w.key("b").number_or_null(c.b);
        w.key("g").number_or_null(c.g);
        w.key("r").number_or_null(c.r);
    });
}

/// A primitive of a pose, a size and a colour (a cube's, a sphere's).
fn j_shape(w: &mut Writer<'_>, pose: &Pose, size: &Vector3, color: &Color) {
    w.object(|w| {
        w.key("color");
        j_color(w, color);
        w.key("pose");
        j_pose(w, pose);
        w.key("size");
        j_vec(w, size);
    });
}

fn j_entity(w: &mut Writer<'_>, e: &SceneEntity) {
    w.object(|w| {
        w.key("arrows").list(&e.arrows, |w, a| {
            w.object(|w| {
                w.key("color");
                j_color(w, &a.color);
                w.key("head_diameter").number_or_null(a.head_diameter);
                w.key("head_length").number_or_null(a.head_length);
                w.key("pose");
                j_pose(w, &a.pose);
                w.key("shaft_diameter").number_or_null(a.shaft_diameter);
                w.key("shaft_length").number_or_null(a.shaft_length);
            });
        });
        w.key("cubes")
            .list(&e.cubes, |w, c| j_shape(w, &c.pose, &c.size, &c.color));
        w.key("cylinders").list(&e.cylinders, |w, c| {
            w.object(|w| {
                w.key("bottom_scale").number_or_null(c.bottom_scale);
                w.key("color");
                j_color(w, &c.color);
                w.key("pose");
                j_pose(w, &c.pose);
                w.key("size");
                j_vec(w, &c.size);
                w.key("top_scale").number_or_null(c.top_scale);
            });
        });
        w.key("frame_id").serde_string(&e.frame_id);
        w.key("frame_locked").boolean(e.frame_locked);
        w.key("id").serde_string(&e.id);
        w.key("lifetime").object(|w| {
            w.key("nsec").integer(u64::from(e.lifetime.nsec));
            w.key("sec").signed(i64::from(e.lifetime.sec));
        });
        w.key("lines").list(&e.lines, |w, l| {
            w.object(|w| {
                w.key("color");
                j_color(w, &l.color);
                w.key("colors").raw("[]");
                w.key("indices").raw("[]");
                w.key("points").list(&l.points, j_vec);
                w.key("pose");
                j_pose(w, &l.pose);
                w.key("scale_invariant").boolean(l.scale_invariant);
                w.key("thickness").number_or_null(l.thickness);
                w.key("type").integer(l.r#type as u64);
            });
        });
        w.key("metadata").list(&e.metadata, |w, m| {
            w.object(|w| {
                w.key("key").serde_string(&m.key);
                w.key("value").serde_string(&m.value);
            });
        });
        w.key("models").raw("[]");
        w.key("spheres")
            .list(&e.spheres, |w, s| j_shape(w, &s.pose, &s.size, &s.color));
        w.key("texts").list(&e.texts, |w, t| {
            w.object(|w| {
                w.key("billboard").boolean(t.billboard);
                w.key("color");
                j_color(w, &t.color);
                w.key("font_size").number_or_null(t.font_size);
                w.key("pose");
                j_pose(w, &t.pose);
                w.key("scale_invariant").boolean(t.scale_invariant);
                w.key("text").serde_string(&t.text);
            });
        });
        w.key("timestamp");
        j_time(w, e.timestamp);
        w.key("triangles").raw("[]");
    });
}

/// Decodes a `json` SceneUpdate (missing fields take their proto3 defaults; the lists posefix
/// does not model are ignored). For tests and tools; errors name the field.
pub fn decode_json(bytes: &[u8]) -> Result<SceneUpdate, DecodeError> {
    let v: Value = serde_json::from_slice(bytes).map_err(|e| {
        DecodeError::new(DecodeErrorKind::Json {
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })
        .at(SCENE_UPDATE)
    })?;
    JsonReader.update(&v).map_err(|e| e.at(SCENE_UPDATE))
}

struct JsonReader;

impl JsonReader {
    fn field<'v>(&self, v: &'v Value, name: &str) -> Option<&'v Value> {
        v.get(name).filter(|x| !x.is_null())
    }
    fn f64(&self, v: &Value, name: &str) -> Result<f64, DecodeError> {
        match self.field(v, name) {
            None => Ok(0.0),
            Some(x) => x
                .as_f64()
                .ok_or_else(|| DecodeError::mismatch("a number", x.to_string()).at(name)),
        }
    }
    fn int(&self, v: &Value, name: &str) -> Result<i64, DecodeError> {
        match self.field(v, name) {
            None => Ok(0),
            Some(x) => x
                .as_i64()
                .ok_or_else(|| DecodeError::mismatch("an integer", x.to_string()).at(name)),
        }
    }
    fn u32(&self, v: &Value, name: &str) -> Result<u32, DecodeError> {
        let n = self.int(v, name)?;
        u32::try_from(n).map_err(|_| DecodeError::mismatch("a u32", n.to_string()).at(name))
    }
    fn bool(&self, v: &Value, name: &str) -> Result<bool, DecodeError> {
        match self.field(v, name) {
            None => Ok(false),
            Some(x) => x
                .as_bool()
                .ok_or_else(|| DecodeError::mismatch("a bool", x.to_string()).at(name)),
        }
    }
    fn string(&self, v: &Value, name: &str) -> Result<String, DecodeError> {
        match self.field(v, name) {
            None => Ok(String::new()),
            Some(x) => x
                .as_str()
                .map(str::to_owned)
                .ok_or_else(|| DecodeError::mismatch("a string", x.to_string()).at(name)),
        }
    }
    fn list<T>(
        &self,
        v: &Value,
        name: &str,
        f: impl Fn(&Value) -> Result<T, DecodeError>,
    ) -> Result<Vec<T>, DecodeError> {
        match self.field(v, name) {
            None => Ok(Vec::new()),
            Some(Value::Array(xs)) => xs
                .iter()
                .enumerate()
                .map(|(i, x)| f(x).map_err(|e| e.at_index(i).at(name)))
                .collect(),
            Some(x) => Err(DecodeError::mismatch("a list", x.to_string()).at(name)),
        }
    }
    fn sub<T: Default>(
        &self,
        v: &Value,
        name: &str,
        f: impl Fn(&Value) -> Result<T, DecodeError>,
    ) -> Result<T, DecodeError> {
        match self.field(v, name) {
            None => Ok(T::default()),
            Some(x @ Value::Object(_)) => f(x).map_err(|e| e.at(name)),
            Some(x) => Err(DecodeError::mismatch("an object", x.to_string()).at(name)),
        }
    }
    fn time(&self, v: &Value) -> Result<Timestamp, DecodeError> {
        Ok(Timestamp {
            sec: self.u32(v, "sec")?,
            nsec: self.u32(v, "nsec")?,
        })
    }
    fn vec3(&self, v: &Value) -> Result<Vector3, DecodeError> {
        Ok(Vector3 {
            x: self.f64(v, "x")?,
            y: self.f64(v, "y")?,
            z: self.f64(v, "z")?,
        })
    }
    fn pose(&self, v: &Value) -> Result<Pose, DecodeError> {
        Ok(Pose {
            position: self.sub(v, "position", |p| self.vec3(p))?,
            orientation: self.sub(v, "orientation", |q| {
                Ok(Quaternion {
                    x: self.f64(q, "x")?,
                    y: self.f64(q, "y")?,
                    z: self.f64(q, "z")?,
                    w: self.f64(q, "w")?,
                })
            })?,
        })
    }
    fn color(&self, v: &Value) -> Result<Color, DecodeError> {
        Ok(Color {
            r: self.f64(v, "r")?,
            g: self.f64(v, "g")?,
            b: self.f64(v, "b")?,
            a: self.f64(v, "a")?,
        })
    }
    fn entity(&self, v: &Value) -> Result<SceneEntity, DecodeError> {
        Ok(SceneEntity {
            timestamp: self.sub(v, "timestamp", |t| self.time(t))?,
            frame_id: self.string(v, "frame_id")?,
            id: self.string(v, "id")?,
            lifetime: self.sub(v, "lifetime", |d| {
                Ok(Duration {
                    sec: {
                        let n = self.int(d, "sec")?;
                        i32::try_from(n)
                            .map_err(|_| DecodeError::mismatch("an i32", n.to_string()).at("sec"))?
                    },
                    nsec: self.u32(d, "nsec")?,
                })
            })?,
            frame_locked: self.bool(v, "frame_locked")?,
            metadata: self.list(v, "metadata", |m| {
                Ok(KeyValuePair {
                    key: self.string(m, "key")?,
                    value: self.string(m, "value")?,
                })
            })?,
            arrows: self.list(v, "arrows", |a| {
                Ok(ArrowPrimitive {
                    pose: self.sub(a, "pose", |p| self.pose(p))?,
                    shaft_length: self.f64(a, "shaft_length")?,
                    shaft_diameter: self.f64(a, "shaft_diameter")?,
                    head_length: self.f64(a, "head_length")?,
                    head_diameter: self.f64(a, "head_diameter")?,
                    color: self.sub(a, "color", |c| self.color(c))?,
                })
            })?,
            cubes: self.list(v, "cubes", |c| {
                Ok(CubePrimitive {
                    pose: self.sub(c, "pose", |p| self.pose(p))?,
                    size: self.sub(c, "size", |s| self.vec3(s))?,
                    color: self.sub(c, "color", |c| self.color(c))?,
                })
            })?,
            spheres: self.list(v, "spheres", |c| {
                Ok(SpherePrimitive {
                    pose: self.sub(c, "pose", |p| self.pose(p))?,
                    size: self.sub(c, "size", |s| self.vec3(s))?,
                    color: self.sub(c, "color", |c| self.color(c))?,
                })
            })?,
            cylinders: self.list(v, "cylinders", |c| {
                Ok(CylinderPrimitive {
                    pose: self.sub(c, "pose", |p| self.pose(p))?,
                    size: self.sub(c, "size", |s| self.vec3(s))?,
                    bottom_scale: self.f64(c, "bottom_scale")?,
                    top_scale: self.f64(c, "top_scale")?,
                    color: self.sub(c, "color", |c| self.color(c))?,
                })
            })?,
            lines: self.list(v, "lines", |l| {
                Ok(LinePrimitive {
                    r#type: line_type(self.int(l, "type")?)?,
                    pose: self.sub(l, "pose", |p| self.pose(p))?,
                    thickness: self.f64(l, "thickness")?,
                    scale_invariant: self.bool(l, "scale_invariant")?,
                    points: self.list(l, "points", |p| self.vec3(p))?,
                    color: self.sub(l, "color", |c| self.color(c))?,
                })
            })?,
            texts: self.list(v, "texts", |t| {
                Ok(TextPrimitive {
                    pose: self.sub(t, "pose", |p| self.pose(p))?,
                    billboard: self.bool(t, "billboard")?,
                    font_size: self.f64(t, "font_size")?,
                    scale_invariant: self.bool(t, "scale_invariant")?,
                    color: self.sub(t, "color", |c| self.color(c))?,
                    text: self.string(t, "text")?,
                })
            })?,
        })
    }
    fn update(&self, v: &Value) -> Result<SceneUpdate, DecodeError> {
        Ok(SceneUpdate {
            deletions: self.list(v, "deletions", |d| {
                Ok(SceneEntityDeletion {
                    timestamp: self.sub(d, "timestamp", |t| self.time(t))?,
                    r#type: match self.int(d, "type")? {
                        0 => DeletionType::MatchingId,
                        1 => DeletionType::All,
                        n => {
                            return Err(
                                DecodeError::mismatch("a deletion type", n.to_string()).at("type")
                            )
                        }
                    },
                    id: self.string(d, "id")?,
                })
            })?,
            entities: self.list(v, "entities", |e| self.entity(e))?,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Protobuf
// ---------------------------------------------------------------------------------------------

use super::proto::Writer as W;

/// posefix's SceneUpdate fields on the shared proto3 writer.
trait SceneFields {
    fn color(&mut self, c: &Color);
    fn entity(&mut self, e: &SceneEntity);
}

impl SceneFields for W {
    fn color(&mut self, c: &Color) {
        self.double(1, c.r);
        self.double(2, c.g);
        self.double(3, c.b);
        self.double(4, c.a);
    }
    fn entity(&mut self, e: &SceneEntity) {
        self.message(1, |w| w.timestamp(e.timestamp));
        self.string(2, &e.frame_id);
        self.string(3, &e.id);
        self.message(4, |w| {
            // google.protobuf.Duration: int64 seconds = 1, int32 nanos = 2 (two's complement
            // varint for a negative int64)
            w.varint(1, e.lifetime.sec as i64 as u64);
            w.varint(2, u64::from(e.lifetime.nsec));
        });
        self.varint(5, u64::from(e.frame_locked));
        for m in &e.metadata {
            self.message(6, |w| {
                w.string(1, &m.key);
                w.string(2, &m.value);
            });
        }
        for a in &e.arrows {
            self.message(7, |w| {
                w.message(1, |w| w.pose(&a.pose));
                w.double(2, a.shaft_length);
                w.double(3, a.shaft_diameter);
                w.double(4, a.head_length);
                w.double(5, a.head_diameter);
                w.message(6, |w| w.color(&a.color));
            });
        }
        for c in &e.cubes {
            self.message(8, |w| {
                w.message(1, |w| w.pose(&c.pose));
                w.message(2, |w| w.vector3(&c.size));
                w.message(3, |w| w.color(&c.color));
            });
        }
        for s in &e.spheres {
            self.message(9, |w| {
                w.message(1, |w| w.pose(&s.pose));
                w.message(2, |w| w.vector3(&s.size));
                w.message(3, |w| w.color(&s.color));
            });
        }
        for c in &e.cylinders {
            self.message(10, |w| {
                w.message(1, |w| w.pose(&c.pose));
                w.message(2, |w| w.vector3(&c.size));
                w.double(3, c.bottom_scale);
                w.double(4, c.top_scale);
                w.message(5, |w| w.color(&c.color));
            });
        }
        for l in &e.lines {
            self.message(11, |w| {
                w.varint(1, l.r#type as u64);
                w.message(2, |w| w.pose(&l.pose));
                w.double(3, l.thickness);
                w.varint(4, u64::from(l.scale_invariant));
                for p in &l.points {
                    w.message(5, |w| w.vector3(p));
                }
                w.message(6, |w| w.color(&l.color));
            });
        }
        for t in &e.texts {
            self.message(13, |w| {
                w.message(1, |w| w.pose(&t.pose));
                w.varint(2, u64::from(t.billboard));
                w.double(3, t.font_size);
                w.varint(4, u64::from(t.scale_invariant));
                w.message(5, |w| w.color(&t.color));
                w.string(6, &t.text);
            });
        }
    }
}

/// The `protobuf` message bytes of a SceneUpdate (schema data:
/// `proto::schema_data(SCENE_UPDATE)`).
pub fn encode_proto(m: &SceneUpdate) -> Vec<u8> {
    let mut w = W::default();
    for d in &m.deletions {
        w.message(1, |w| {
            w.message(1, |w| w.timestamp(d.timestamp));
            w.varint(2, d.r#type as u64);
            w.string(3, &d.id);
        });
    }
    for e in &m.entities {
        w.message(2, |w| w.entity(e));
    }
    w.0
}

/// Decodes a `protobuf` SceneUpdate written by posefix's numbering (the published one);
/// unknown fields (triangles, models) are skipped. For tests and tools.
pub fn decode_proto(bytes: &[u8]) -> Result<SceneUpdate, DecodeError> {
    let mut out = SceneUpdate::default();
    each_field(bytes, |tag, f| {
        match tag {
            1 => {
                let mut d = SceneEntityDeletion::default();
                each_field(f.bytes()?, |tag, f| {
                    match tag {
                        1 => d.timestamp = timestamp(f.bytes()?)?,
                        2 => {
                            d.r#type = match f.varint()? {
                                0 => DeletionType::MatchingId,
                                1 => DeletionType::All,
                                n => {
                                    return Err(DecodeError::mismatch(
                                        "a deletion type",
                                        n.to_string(),
                                    ))
                                }
                            }
                        }
                        3 => d.id = f.string()?,
                        _ => {}
                    }
                    Ok(())
                })?;
                out.deletions.push(d);
            }
            2 => out.entities.push(entity(f.bytes()?)?),
            _ => {}
        }
        Ok(())
    })
    .map_err(|e| e.at(SCENE_UPDATE))?;
    Ok(out)
}

/// A protobuf message that does not parse as a SceneUpdate.
fn invalid(message: impl std::fmt::Display) -> DecodeError {
    DecodeError::new(DecodeErrorKind::Protobuf {
        message: message.to_string(),
    })
}

/// The path segment of a protobuf field (posefix does not name them in protobuf).
fn field(tag: u32) -> String {
    format!("field {tag}")
}

/// One field's value as read by [`each_field`].
enum F<'a> {
    Varint(u64),
    Fixed64(u64),
    Bytes(&'a [u8]),
}

impl<'a> F<'a> {
    fn varint(&self) -> Result<u64, DecodeError> {
        match self {
            F::Varint(v) => Ok(*v),
            _ => Err(invalid("expected a varint")),
        }
    }
    fn double(&self) -> Result<f64, DecodeError> {
        match self {
            F::Fixed64(v) => Ok(f64::from_bits(*v)),
            _ => Err(invalid("expected a double")),
        }
    }
    fn bytes(&self) -> Result<&'a [u8], DecodeError> {
        match self {
            F::Bytes(b) => Ok(b),
            _ => Err(invalid("expected a length-delimited field")),
        }
    }
    fn string(&self) -> Result<String, DecodeError> {
        String::from_utf8(self.bytes()?.to_vec()).map_err(invalid)
    }
}

fn each_field<'a>(
    mut buf: &'a [u8],
    mut f: impl FnMut(u32, F<'a>) -> Result<(), DecodeError>,
) -> Result<(), DecodeError> {
    while !buf.is_empty() {
        let (tag, wire) = decode_key(&mut buf).map_err(invalid)?;
        let value = match wire {
            WireType::Varint => F::Varint(decode_varint(&mut buf).map_err(invalid)?),
            WireType::SixtyFourBit => {
                let (head, rest) = buf
                    .split_first_chunk::<8>()
                    .ok_or_else(|| invalid("truncated fixed64 field"))?;
                buf = rest;
                F::Fixed64(u64::from_le_bytes(*head))
            }
            WireType::ThirtyTwoBit => {
                buf = buf
                    .get(4..)
                    .ok_or_else(|| invalid("truncated fixed32 field"))?;
                continue;
            }
            WireType::LengthDelimited => {
                let n = decode_varint(&mut buf).map_err(invalid)?;
                let n = usize::try_from(n).map_err(|_| invalid("length out of range"))?;
                if n > buf.len() {
                    return Err(invalid(format!("length {n} past the end")).at(&field(tag)));
                }
                let (head, rest) = buf.split_at(n);
                buf = rest;
                F::Bytes(head)
            }
            other => {
                return Err(invalid(format!("unsupported wire type {other:?}")).at(&field(tag)))
            }
        };
        f(tag, value).map_err(|e| e.at(&field(tag)))?;
    }
    Ok(())
}

fn timestamp(b: &[u8]) -> Result<Timestamp, DecodeError> {
    let mut nanos: i128 = 0;
    each_field(b, |tag, f| {
        match tag {
            1 => nanos += i128::from(f.varint()? as i64) * 1_000_000_000,
            2 => nanos += i128::from(f.varint()? as i64),
            _ => {}
        }
        Ok(())
    })?;
    let nanos = u64::try_from(nanos)
        .map_err(|_| DecodeError::mismatch("a time after the epoch", format!("{nanos} ns")))?;
    Ok(Timestamp::from_nanos(nanos))
}

fn vec3(b: &[u8]) -> Result<Vector3, DecodeError> {
    let mut v = Vector3::default();
    each_field(b, |tag, f| {
        match tag {
            1 => v.x = f.double()?,
            2 => v.y = f.double()?,
            3 => v.z = f.double()?,
            _ => {}
        }
        Ok(())
    })?;
    Ok(v)
}

fn color(b: &[u8]) -> Result<Color, DecodeError> {
    let mut c = Color::default();
    each_field(b, |tag, f| {
        match tag {
            1 => c.r = f.double()?,
            2 => c.g = f.double()?,
            3 => c.b = f.double()?,
            4 => c.a = f.double()?,
            _ => {}
        }
        Ok(())
    })?;
    Ok(c)
}

fn pose(b: &[u8]) -> Result<Pose, DecodeError> {
    let mut p = Pose::default();
    each_field(b, |tag, f| {
        match tag {
            1 => p.position = vec3(f.bytes()?)?,
            2 => {
                let mut q = Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 0.0,
                };
                each_field(f.bytes()?, |tag, f| {
                    match tag {
                        1 => q.x = f.double()?,
                        2 => q.y = f.double()?,
                        3 => q.z = f.double()?,
                        4 => q.w = f.double()?,
                        _ => {}
                    }
                    Ok(())
                })?;
                p.orientation = q;
            }
            _ => {}
        }
        Ok(())
    })?;
    Ok(p)
}

fn line_type(n: i64) -> Result<LineType, DecodeError> {
    match n {
        0 => Ok(LineType::LineStrip),
        1 => Ok(LineType::LineLoop),
        2 => Ok(LineType::LineList),
        n => Err(DecodeError::mismatch("a line type", n.to_string()).at("type")),
    }
}

/// Pose, size and colour of a cube or sphere (fields 1, 2, 3).
fn shape(b: &[u8]) -> Result<(Pose, Vector3, Color), DecodeError> {
    let (mut p, mut s, mut c) = Default::default();
    each_field(b, |tag, f| {
        match tag {
            1 => p = pose(f.bytes()?)?,
            2 => s = vec3(f.bytes()?)?,
            3 => c = color(f.bytes()?)?,
            _ => {}
        }
        Ok(())
    })?;
    Ok((p, s, c))
}

fn entity(b: &[u8]) -> Result<SceneEntity, DecodeError> {
    let mut e = SceneEntity::default();
    each_field(b, |tag, f| {
        match tag {
            1 => e.timestamp = timestamp(f.bytes()?)?,
            2 => e.frame_id = f.string()?,
            3 => e.id = f.string()?,
            4 => each_field(f.bytes()?, |tag, f| {
                match tag {
                    1 => {
                        e.lifetime.sec = i32::try_from(f.varint()? as i64)
                            .map_err(|_| invalid("duration seconds out of range"))?
                    }
                    2 => {
                        e.lifetime.nsec =
                            u32::try_from(f.varint()?).map_err(|_| invalid("nanos out of range"))?
                    }
                    _ => {}
                }
                Ok(())
            })?,
            5 => e.frame_locked = f.varint()? != 0,
            6 => {
                let mut kv = KeyValuePair::default();
                each_field(f.bytes()?, |tag, f| {
                    match tag {
                        1 => kv.key = f.string()?,
                        2 => kv.value = f.string()?,
                        _ => {}
                    }
                    Ok(())
                })?;
                e.metadata.push(kv);
            }
            7 => {
                let mut a = ArrowPrimitive::default();
                each_field(f.bytes()?, |tag, f| {
                    match tag {
                        1 => a.pose = pose(f.bytes()?)?,
                        2 => a.shaft_length = f.double()?,
                        3 => a.shaft_diameter = f.double()?,
                        4 => a.head_length = f.double()?,
                        5 => a.head_diameter = f.double()?,
                        6 => a.color = color(f.bytes()?)?,
                        _ => {}
                    }
                    Ok(())
                })?;
                e.arrows.push(a);
            }
            8 => {
                let (pose, size, color) = shape(f.bytes()?)?;
                e.cubes.push(CubePrimitive { pose, size, color });
            }
            9 => {
                let (pose, size, color) = shape(f.bytes()?)?;
                e.spheres.push(SpherePrimitive { pose, size, color });
            }
            10 => {
                let mut c = CylinderPrimitive::default();
                each_field(f.bytes()?, |tag, f| {
                    match tag {
                        1 => c.pose = pose(f.bytes()?)?,
                        2 => c.size = vec3(f.bytes()?)?,
                        3 => c.bottom_scale = f.double()?,
                        4 => c.top_scale = f.double()?,
                        5 => c.color = color(f.bytes()?)?,
                        _ => {}
                    }
                    Ok(())
                })?;
                e.cylinders.push(c);
            }
            11 => {
                let mut l = LinePrimitive::default();
                each_field(f.bytes()?, |tag, f| {
                    match tag {
                        1 => l.r#type = line_type(f.varint()? as i64)?,
                        2 => l.pose = pose(f.bytes()?)?,
                        3 => l.thickness = f.double()?,
                        4 => l.scale_invariant = f.varint()? != 0,
                        5 => l.points.push(vec3(f.bytes()?)?),
                        6 => l.color = color(f.bytes()?)?,
                        _ => {}
                    }
                    Ok(())
                })?;
                e.lines.push(l);
            }
            13 => {
                let mut t = TextPrimitive::default();
                each_field(f.bytes()?, |tag, f| {
                    match tag {
                        1 => t.pose = pose(f.bytes()?)?,
                        2 => t.billboard = f.varint()? != 0,
                        3 => t.font_size = f.double()?,
                        4 => t.scale_invariant = f.varint()? != 0,
                        5 => t.color = color(f.bytes()?)?,
                        6 => t.text = f.string()?,
                        _ => {}
                    }
                    Ok(())
                })?;
                e.texts.push(t);
            }
            _ => {}
        }
        Ok(())
    })?;
    Ok(e)
}

#[cfg(test)]
mod tests {
    use super::super::proto;
    use super::*;
    use prost::Message as _;
    use prost_reflect::{DescriptorPool, DynamicMessage};

    /// The JSON encoder as it was before it wrote the bytes itself (a `json!` value tree,
    /// serialised by serde_json), to hold the bytes.
    mod reference {
        use super::*;
        use serde_json::json;

        fn r_time(t: Timestamp) -> Value {
            let t = Timestamp::from_nanos(t.to_nanos());
            json!({"sec": t.sec, "nsec": t.nsec})
        }

        fn r_vec(v: &Vector3) -> Value {
            json!({"x": v.x, "y": v.y, "z": v.z})
        }

        fn r_pose(p: &Pose) -> Value {
            let q = &p.orientation;
            json!({"position": r_vec(&p.position), "orientation": {"x": q.x, "y": q.y, "z": q.z, "w": q.w}})
        }

        fn r_color(c: &Color) -> Value {
            json!({"r": c.r, "g": c.g, "b": c.b, "a": c.a})
        }

        fn r_entity(e: &SceneEntity) -> Value {
            json!({
                "timestamp": r_time(e.timestamp),
                "frame_id": e.frame_id,
                "id": e.id,
                "lifetime": {"sec": e.lifetime.sec, "nsec": e.lifetime.nsec},
                "frame_locked": e.frame_locked,
                "metadata": e.metadata.iter().map(|m| json!({"key": m.key, "value": m.value})).collect::<Vec<_>>(),
                "arrows": e.arrows.iter().map(|a| json!({
                    "pose": r_pose(&a.pose),
                    "shaft_length": a.shaft_length,
                    "shaft_diameter": a.shaft_diameter,
                    "head_length": a.head_length,
                    "head_diameter": a.head_diameter,
                    "color": r_color(&a.color),
                })).collect::<Vec<_>>(),
                "cubes": e.cubes.iter().map(|c| json!({
                    "pose": r_pose(&c.pose), "size": r_vec(&c.size), "color": r_color(&c.color),
                })).collect::<Vec<_>>(),
                "spheres": e.spheres.iter().map(|s| json!({
                    "pose": r_pose(&s.pose), "size": r_vec(&s.size), "color": r_color(&s.color),
                })).collect::<Vec<_>>(),
                "cylinders": e.cylinders.iter().map(|c| json!({
                    "pose": r_pose(&c.pose),
                    "size": r_vec(&c.size),
                    "bottom_scale": c.bottom_scale,
                    "top_scale": c.top_scale,
                    "color": r_color(&c.color),
                })).collect::<Vec<_>>(),
                "lines": e.lines.iter().map(|l| json!({
                    "type": l.r#type as u8,
                    "pose": r_pose(&l.pose),
                    "thickness": l.thickness,
                    "scale_invariant": l.scale_invariant,
                    "points": l.points.iter().map(r_vec).collect::<Vec<_>>(),
                    "color": r_color(&l.color),
                    "colors": [],
                    "indices": [],
                })).collect::<Vec<_>>(),
                "triangles": [],
                "texts": e.texts.iter().map(|t| json!({
                    "pose": r_pose(&t.pose),
                    "billboard": t.billboard,
                    "font_size": t.font_size,
                    "scale_invariant": t.scale_invariant,
                    "color": r_color(&t.color),
                    "text": t.text,
                })).collect::<Vec<_>>(),
                "models": [],
            })
        }

        pub(super) fn reference_json(m: &SceneUpdate) -> Vec<u8> {
            let v = json!({
                "deletions": m.deletions.iter().map(|d| json!({
                    "timestamp": r_time(d.timestamp),
                    "type": d.r#type as u8,
                    "id": d.id,
                })).collect::<Vec<_>>(),
                "entities": m.entities.iter().map(r_entity).collect::<Vec<_>>(),
            });
            serde_json::to_vec(&v).expect("a JSON value always serialises")
        }
    }

    #[test]
    fn json_bytes_are_serde_jsons_of_the_value_tree() {
        let mut odd = sample();
        for e in &mut odd.entities {
            e.id = "a \"quoted\"\\ \u{8}\u{c}\n\r\t\u{1} é ✓ \u{7f}".into();
            e.frame_id = "/map\u{0}".into();
            e.lifetime.sec = -3;
            e.metadata.push(KeyValuePair {
                key: "k\u{1f}".into(),
                value: String::new(),
            });
            for s in &mut e.spheres {
                s.pose.position.x = f64::NAN;
                s.size.y = f64::INFINITY;
                s.color.a = f64::NEG_INFINITY;
                s.pose.orientation.w = -0.0;
            }
            for l in &mut e.lines {
                l.points.push(Vector3 {
                    x: 5e-324,
                    y: 1e308,
                    z: 0.1 + 0.2,
                });
            }
        }
        odd.deletions.push(SceneEntityDeletion {
            timestamp: Timestamp {
                sec: 7,
                nsec: 2_000_000_001,
            },
            r#type: DeletionType::All,
            id: "x\u{8}".into(),
        });
        for m in [sample(), odd, SceneUpdate::default()] {
            let ours = encode_json(&m);
            let theirs = reference::reference_json(&m);
            assert_eq!(
                String::from_utf8(ours).unwrap(),
                String::from_utf8(theirs).unwrap()
            );
        }
    }

    pub(crate) fn sample() -> SceneUpdate {
        let pose = Pose {
            position: Vector3 {
                x: 1.5,
                y: -2.0,
                z: 0.15,
            },
            orientation: Quaternion::from_yaw(0.5),
        };
        SceneUpdate {
            deletions: vec![SceneEntityDeletion {
                timestamp: Timestamp { sec: 5, nsec: 6 },
                r#type: DeletionType::All,
                id: String::new(),
            }],
            entities: vec![SceneEntity {
                timestamp: Timestamp {
                    sec: 1_700_000_000,
                    nsec: 42,
                },
                frame_id: "map".into(),
                id: "landmarks".into(),
                lifetime: Duration::from_nanos(200_000_000),
                frame_locked: true,
                metadata: vec![KeyValuePair {
                    key: "k".into(),
                    value: "v \"q\"".into(),
                }],
                arrows: vec![ArrowPrimitive {
                    pose,
                    shaft_length: 0.3,
                    shaft_diameter: 0.02,
                    head_length: 0.1,
                    head_diameter: 0.05,
                    color: Color::rgba(1.0, 0.0, 0.0, 1.0),
                }],
                cubes: vec![CubePrimitive {
                    pose,
                    size: Vector3 {
                        x: 1.0,
                        y: 2.0,
                        z: 3.0,
                    },
                    color: Color::rgba(0.0, 1.0, 0.0, 0.5),
                }],
                spheres: vec![SpherePrimitive::default()],
                cylinders: vec![CylinderPrimitive {
                    pose,
                    size: Vector3 {
                        x: 0.1,
                        y: 0.1,
                        z: 0.3,
                    },
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Color::rgba(0.5, 0.5, 0.5, 1.0),
                }],
                lines: vec![LinePrimitive {
                    r#type: LineType::LineList,
                    pose,
                    thickness: 0.03,
                    scale_invariant: false,
                    points: vec![
                        Vector3::default(),
                        Vector3 {
                            x: 1.0,
                            y: -0.5,
                            z: 0.0,
                        },
                    ],
                    color: Color::rgba(1.0, 0.7, 0.0, 1.0),
                }],
                texts: vec![TextPrimitive {
                    pose,
                    billboard: true,
                    font_size: 0.2,
                    scale_invariant: false,
                    color: Color::rgba(1.0, 1.0, 1.0, 1.0),
                    text: "7".into(),
                }],
            }],
        }
    }

    #[test]
    fn json_round_trips_and_has_every_field() {
        let m = sample();
        let bytes = encode_json(&m);
        assert_eq!(decode_json(&bytes).unwrap(), m);
        let v: Value = serde_json::from_slice(&bytes).unwrap();
        let e = &v["entities"][0];
        for key in [
            "timestamp",
            "frame_id",
            "id",
            "lifetime",
            "frame_locked",
            "metadata",
            "arrows",
            "cubes",
            "spheres",
            "cylinders",
            "lines",
            "triangles",
            "texts",
            "models",
        ] {
            assert!(e.get(key).is_some(), "{key}");
        }
        assert_eq!(v["deletions"][0]["type"], 1);
    }

    #[test]
    fn json_schema_names_every_entity_field() {
        let s: Value = serde_json::from_str(json_schema()).unwrap();
        assert_eq!(s["title"], SCENE_UPDATE);
        let req = &s["properties"]["entities"]["items"]["required"];
        assert_eq!(req.as_array().unwrap().len(), 14);
    }

    #[test]
    fn proto_round_trips_and_matches_the_descriptor() {
        let m = sample();
        let bytes = encode_proto(&m);
        assert_eq!(decode_proto(&bytes).unwrap(), m);
        // decoded by the compiled descriptor: the numbering and wire types are the schema's
        let data = proto::schema_data(SCENE_UPDATE).unwrap();
        let pool = DescriptorPool::decode(data).unwrap();
        let desc = pool.get_message_by_name(SCENE_UPDATE).unwrap();
        let dynamic = DynamicMessage::decode(desc.clone(), bytes.as_slice()).unwrap();
        assert_eq!(dynamic.encode_to_vec().len(), bytes.len());
        let entity = desc.get_field_by_name("entities").unwrap();
        let fields: Vec<String> = match entity.kind() {
            prost_reflect::Kind::Message(e) => e.fields().map(|f| f.name().to_owned()).collect(),
            _ => panic!("entities is not a message"),
        };
        for name in ["lines", "triangles", "models", "cylinders", "texts"] {
            assert!(fields.iter().any(|f| f == name), "{name}");
        }
        let set = prost_reflect::prost_types::FileDescriptorSet::decode(data).unwrap();
        let files: Vec<_> = set.file.iter().map(|f| f.name().to_owned()).collect();
        assert!(files.contains(&"google/protobuf/duration.proto".to_owned()));
        assert!(files.contains(&"foxglove/ModelPrimitive.proto".to_owned()));
    }

    #[test]
    fn proto_rejects_truncation() {
        let bytes = encode_proto(&sample());
        for n in 1..bytes.len() {
            // a cut inside a length-delimited field is an error; a cut between top-level
            // fields is a shorter valid message
            let _ = decode_proto(&bytes[..n]);
        }
        assert!(decode_proto(&bytes[..bytes.len() - 1]).is_err());
    }

    #[test]
    fn decode_errors_name_the_value_and_what_was_found() {
        let e = decode_json(br#"{"entities":[{},{"spheres":[{"size":{"x":"a"}}]}]}"#).unwrap_err();
        assert_eq!(e.path, "foxglove.SceneUpdate.entities[1].spheres[0].size.x");
        assert_eq!(
            e.kind,
            DecodeErrorKind::Mismatch {
                expected: "a number".into(),
                found: "\"a\"".into()
            }
        );
        let e = decode_json(b"{").unwrap_err();
        assert!(
            matches!(e.kind, DecodeErrorKind::Json { line: 1, .. }),
            "{e}"
        );
        // a sphere whose size is a varint, not a message
        let e = decode_proto(&[0x12, 0x04, 0x4a, 0x02, 0x10, 0x01]).unwrap_err();
        assert_eq!(e.path, "foxglove.SceneUpdate.field 2.field 9.field 2");
        assert!(matches!(e.kind, DecodeErrorKind::Protobuf { .. }), "{e}");
    }
}
