//! Foxglove protobuf: messages of MCAP `message_encoding` `protobuf`, whose Schema record holds
//! a binary `google.protobuf.FileDescriptorSet` and names the message (`foxglove.LaserScan`).
//!
//! - Writing: [`file_descriptor_set`] / [`schema_data`] are compiled at build time from
//!   `schemas/foxglove/**/*.proto` (build.rs, with `protox`); each set holds the message's file
//!   and every file it imports, `google/protobuf/timestamp.proto` included. The `encode_*`
//!   functions write canonical proto3 (fields in number order, zero scalars and empty lists
//!   left out, sub-messages always written, doubles packed).
//! - Reading: a [`ProtoDecoder`] is made from the *input's* Schema record, so a message is
//!   decoded by the definition its writer used, whatever the file layout, field order or
//!   numbering: fields are found by name (the descriptor gives their numbers) and their types
//!   checked once, when the decoder is made. A definition posefix cannot read (a field missing
//!   or of another type) is rejected then with a [`SchemaError`]; it is never misread.
//!   `float` is accepted where Foxglove has `double`, any integer type where it has one, and
//!   the timestamp may be `google.protobuf.Timestamp` (`seconds`, `nanos`) or any message with
//!   `sec` / `nsec` (or `nanosec`) integer fields. Fields posefix does not read are ignored.

use super::*;
use prost::encoding::{encode_key, encode_varint, WireType};
use prost::Message as _;
use prost_reflect::prost_types::FileDescriptorSet;
use prost_reflect::{
    DescriptorPool, DynamicMessage, FieldDescriptor, Kind, MessageDescriptor, ReflectMessage, Value,
};
use std::borrow::Cow;

const ALL_FDS: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/all.fds"));

macro_rules! fds {
    ($name:literal) => {
        include_bytes!(concat!(env!("OUT_DIR"), "/", $name, ".fds"))
    };
}

/// A binary FileDescriptorSet of every `.proto` file in `schemas/foxglove/` and their imports
/// (`google/protobuf/timestamp.proto`): valid MCAP Schema data for any of [`SCHEMA_NAMES`].
pub fn file_descriptor_set() -> &'static [u8] {
    ALL_FDS
}

/// The smallest FileDescriptorSet for one message (its file and all it imports), for the data
/// of an MCAP Schema record of encoding `protobuf` named `name`; `None` for a name this codec
/// has no `.proto` file for. Besides [`SCHEMA_NAMES`] it knows `foxglove.Pose`,
/// `foxglove.Vector3` and `foxglove.Quaternion`.
pub fn schema_data(name: &str) -> Option<&'static [u8]> {
    Some(match name {
        LASER_SCAN => fds!("foxglove.LaserScan"),
        POSE_IN_FRAME => fds!("foxglove.PoseInFrame"),
        POSES_IN_FRAME => fds!("foxglove.PosesInFrame"),
        FRAME_TRANSFORM => fds!("foxglove.FrameTransform"),
        FRAME_TRANSFORMS => fds!("foxglove.FrameTransforms"),
        ALIGNMENT => fds!("posefix.Alignment"),
        "foxglove.Pose" => fds!("foxglove.Pose"),
        "foxglove.Vector3" => fds!("foxglove.Vector3"),
        "foxglove.Quaternion" => fds!("foxglove.Quaternion"),
        scene::SCENE_UPDATE => fds!("foxglove.SceneUpdate"),
        _ => return None,
    })
}

// ---------------------------------------------------------------------------------------------
// Decoding
// ---------------------------------------------------------------------------------------------

/// Why a protobuf schema (an input's Schema record) cannot be used to decode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaError {
    /// The schema name as given.
    pub schema: String,
    pub message: String,
}

impl fmt::Display for SchemaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "protobuf schema {}: {}", self.schema, self.message)
    }
}

impl std::error::Error for SchemaError {}

/// Decodes the protobuf messages of one MCAP channel, by the FileDescriptorSet of its Schema
/// record. Cheap to clone, `Send + Sync`.
#[derive(Debug, Clone)]
pub struct ProtoDecoder {
    schema_name: &'static str,
    desc: MessageDescriptor,
    layout: Layout,
    /// The schema is laid out as posefix's own (names, numbers, types, recursively), so that
    /// [`super::wire`] may read its messages.
    wire: bool,
}

#[derive(Debug, Clone)]
enum Layout {
    LaserScan(LaserScanL),
    PoseInFrame(PoseInFrameL),
    PosesInFrame(PosesInFrameL),
    FrameTransform(FrameTransformL),
    FrameTransforms(FrameTransformsL),
    Alignment(AlignmentL),
}

impl ProtoDecoder {
    /// A decoder for messages of `schema_name` (one of [`SCHEMA_NAMES`]; a leading `.` is
    /// ignored) as defined by `schema_data`, a binary FileDescriptorSet. When the set leaves out
    /// `google/protobuf/timestamp.proto` though a file imports it, posefix's copy is used.
    pub fn new(schema_name: &str, schema_data: &[u8]) -> Result<Self, SchemaError> {
        let err = |message: String| SchemaError {
            schema: schema_name.to_owned(),
            message,
        };
        let name = schema_name.strip_prefix('.').unwrap_or(schema_name);
        let Some(&known) = SCHEMA_NAMES.iter().find(|n| **n == name) else {
            return Err(err(format!(
                "posefix cannot decode this schema, it knows {}",
                SCHEMA_NAMES.join(", ")
            )));
        };
        let pool = pool_of(schema_data).map_err(err)?;
        let Some(desc) = pool.get_message_by_name(name) else {
            let mut names: Vec<String> = pool
                .all_messages()
                .map(|m| m.full_name().to_owned())
                .collect();
            names.sort();
            names.truncate(20);
            return Err(err(format!(
                "the FileDescriptorSet defines no message {name} (it has: {})",
                if names.is_empty() {
                    "none".to_owned()
                } else {
                    names.join(", ")
                }
            )));
        };
        let layout = match known {
            LASER_SCAN => LaserScanL::new(&desc).map(Layout::LaserScan),
            POSE_IN_FRAME => PoseInFrameL::new(&desc).map(Layout::PoseInFrame),
            POSES_IN_FRAME => PosesInFrameL::new(&desc).map(Layout::PosesInFrame),
            FRAME_TRANSFORM => FrameTransformL::new(&desc).map(Layout::FrameTransform),
            FRAME_TRANSFORMS => FrameTransformsL::new(&desc).map(Layout::FrameTransforms),
            _ => AlignmentL::new(&desc).map(Layout::Alignment),
        }
        .map_err(err)?;
        let wire = matches!(known, LASER_SCAN | POSE_IN_FRAME)
            && pool_of(self::schema_data(known).expect("posefix's own schema"))
                .ok()
                .and_then(|own| own.get_message_by_name(known))
                .is_some_and(|own| same_layout(&desc, &own));
        Ok(ProtoDecoder {
            schema_name: known,
            desc,
            layout,
            wire,
        })
    }

    /// A decoder by posefix's own definition of `schema_name` ([`schema_data`]).
    pub fn builtin(schema_name: &str) -> Result<Self, SchemaError> {
        Self::new(schema_name, file_descriptor_set())
    }

    /// The schema this decoder decodes, e.g. `foxglove.LaserScan`.
    pub fn schema_name(&self) -> &'static str {
        self.schema_name
    }

    /// Decodes a message of this decoder's schema: LaserScan and PoseInFrame straight from the
    /// wire when the schema is laid out as posefix's own (the `wire` module), anything else (and
    /// the typed `decode_*` methods below, always) through a dynamic message, with the same
    /// result.
    pub fn decode(&self, bytes: &[u8]) -> Result<Message, DecodeError> {
        if self.wire {
            let read = match self.layout {
                Layout::LaserScan(_) => super::wire::laser_scan(bytes).map(Message::LaserScan),
                Layout::PoseInFrame(_) => {
                    super::wire::pose_in_frame(bytes).map(Message::PoseInFrame)
                }
                _ => None,
            };
            if let Some(m) = read {
                return Ok(m);
            }
        }
        self.decode_dynamic(bytes)
    }

    /// [`ProtoDecoder::decode`] through a dynamic message of the schema, always.
    pub fn decode_dynamic(&self, bytes: &[u8]) -> Result<Message, DecodeError> {
        let name = self.schema_name;
        let msg = self.parse(bytes)?;
        let decoded = match &self.layout {
            Layout::LaserScan(l) => l.read(&msg).map(Message::LaserScan),
            Layout::PoseInFrame(l) => l.read(&msg).map(Message::PoseInFrame),
            Layout::PosesInFrame(l) => l.read(&msg).map(Message::PosesInFrame),
            Layout::FrameTransform(l) => l.read(&msg).map(Message::FrameTransform),
            Layout::FrameTransforms(l) => l.read(&msg).map(Message::FrameTransforms),
            Layout::Alignment(l) => l.read(&msg).map(Message::Alignment),
        };
        decoded.map_err(|e| e.at(name))
    }

    pub fn decode_laser_scan(&self, bytes: &[u8]) -> Result<LaserScan, DecodeError> {
        match &self.layout {
            Layout::LaserScan(l) => self.run(bytes, |m| l.read(m)),
            _ => Err(self.wrong(LASER_SCAN)),
        }
    }

    pub fn decode_pose_in_frame(&self, bytes: &[u8]) -> Result<PoseInFrame, DecodeError> {
        match &self.layout {
            Layout::PoseInFrame(l) => self.run(bytes, |m| l.read(m)),
            _ => Err(self.wrong(POSE_IN_FRAME)),
        }
    }

    pub fn decode_poses_in_frame(&self, bytes: &[u8]) -> Result<PosesInFrame, DecodeError> {
        match &self.layout {
            Layout::PosesInFrame(l) => self.run(bytes, |m| l.read(m)),
            _ => Err(self.wrong(POSES_IN_FRAME)),
        }
    }

    pub fn decode_frame_transform(&self, bytes: &[u8]) -> Result<FrameTransform, DecodeError> {
        match &self.layout {
            Layout::FrameTransform(l) => self.run(bytes, |m| l.read(m)),
            _ => Err(self.wrong(FRAME_TRANSFORM)),
        }
    }

    pub fn decode_frame_transforms(&self, bytes: &[u8]) -> Result<FrameTransforms, DecodeError> {
        match &self.layout {
            Layout::FrameTransforms(l) => self.run(bytes, |m| l.read(m)),
            _ => Err(self.wrong(FRAME_TRANSFORMS)),
        }
    }

    pub fn decode_alignment(&self, bytes: &[u8]) -> Result<Alignment, DecodeError> {
        match &self.layout {
            Layout::Alignment(l) => self.run(bytes, |m| l.read(m)),
            _ => Err(self.wrong(ALIGNMENT)),
        }
    }

    fn parse(&self, bytes: &[u8]) -> Result<DynamicMessage, DecodeError> {
        DynamicMessage::decode(self.desc.clone(), bytes).map_err(|e| {
            DecodeError::new(DecodeErrorKind::Protobuf {
                message: e.to_string(),
            })
            .at(self.schema_name)
        })
    }

    fn run<T>(
        &self,
        bytes: &[u8],
        read: impl FnOnce(&DynamicMessage) -> Result<T, DecodeError>,
    ) -> Result<T, DecodeError> {
        read(&self.parse(bytes)?).map_err(|e| e.at(self.schema_name))
    }

    fn wrong(&self, requested: &'static str) -> DecodeError {
        DecodeError::new(DecodeErrorKind::WrongSchema {
            decoder: self.schema_name.to_owned(),
            requested,
        })
        .at(requested)
    }
}

/// The descriptor pool of a binary FileDescriptorSet, with posefix's
/// `google/protobuf/timestamp.proto` added when a file imports it and the set lacks it.
/// Whether two message types have the same fields: names, numbers, types, lists (recursively).
fn same_layout(a: &MessageDescriptor, b: &MessageDescriptor) -> bool {
    a.fields().len() == b.fields().len()
        && a.fields().all(|fa| {
            b.get_field(fa.number()).is_some_and(|fb| {
                fa.name() == fb.name()
                    && fa.is_list() == fb.is_list()
                    && fa.is_map() == fb.is_map()
                    && match (fa.kind(), fb.kind()) {
                        (Kind::Message(ma), Kind::Message(mb)) => same_layout(&ma, &mb),
                        (Kind::Enum(_), _) | (_, Kind::Enum(_)) => false,
                        (ka, kb) => std::mem::discriminant(&ka) == std::mem::discriminant(&kb),
                    }
            })
        })
}

fn pool_of(schema_data: &[u8]) -> Result<DescriptorPool, String> {
    let mut set = FileDescriptorSet::decode(schema_data)
        .map_err(|e| format!("schema data is not a binary FileDescriptorSet: {e}"))?;
    const TIMESTAMP: &str = "google/protobuf/timestamp.proto";
    let has = |set: &FileDescriptorSet| set.file.iter().any(|f| f.name() == TIMESTAMP);
    let imports = set
        .file
        .iter()
        .any(|f| f.dependency.iter().any(|d| d == TIMESTAMP));
    if imports && !has(&set) {
        if let Ok(ours) = FileDescriptorSet::decode(ALL_FDS) {
            if let Some(ts) = ours.file.into_iter().find(|f| f.name() == TIMESTAMP) {
                set.file.insert(0, ts);
            }
        }
    }
    // prost-reflect 0.16 panics while reporting a syntax it does not know (it labels the error
    // with a file it has not added yet): such a file is rejected here, before it sees it
    if let Some(f) = set
        .file
        .iter()
        .find(|f| !matches!(f.syntax.as_deref(), None | Some("proto2") | Some("proto3")))
    {
        return Err(format!(
            "invalid FileDescriptorSet: file `{}` has syntax `{}`, expected proto2 or proto3",
            f.name(),
            f.syntax()
        ));
    }
    let mut pool = DescriptorPool::new();
    pool.add_file_descriptor_set(set)
        .map_err(|e| format!("invalid FileDescriptorSet: {e}"))?;
    Ok(pool)
}

// ---- schema checks: which fields to read, of which types, found once per decoder ----------

#[derive(Clone, Copy, PartialEq)]
enum Want {
    Float,
    Int,
    Str,
    Bool,
    Message,
}

impl Want {
    fn describe(self) -> &'static str {
        match self {
            Want::Float => "double (or float)",
            Want::Int => "an integer type",
            Want::Str => "string",
            Want::Bool => "bool",
            Want::Message => "a message",
        }
    }

    fn accepts(self, kind: &Kind) -> bool {
        match self {
            Want::Float => matches!(kind, Kind::Double | Kind::Float),
            Want::Int => matches!(
                kind,
                Kind::Int32
                    | Kind::Int64
                    | Kind::Uint32
                    | Kind::Uint64
                    | Kind::Sint32
                    | Kind::Sint64
                    | Kind::Fixed32
                    | Kind::Fixed64
                    | Kind::Sfixed32
                    | Kind::Sfixed64
                    | Kind::Enum(_)
            ),
            Want::Str => matches!(kind, Kind::String),
            Want::Bool => matches!(kind, Kind::Bool),
            Want::Message => matches!(kind, Kind::Message(_)),
        }
    }
}

fn kind_name(kind: &Kind) -> String {
    match kind {
        Kind::Double => "double".into(),
        Kind::Float => "float".into(),
        Kind::Int32 => "int32".into(),
        Kind::Int64 => "int64".into(),
        Kind::Uint32 => "uint32".into(),
        Kind::Uint64 => "uint64".into(),
        Kind::Sint32 => "sint32".into(),
        Kind::Sint64 => "sint64".into(),
        Kind::Fixed32 => "fixed32".into(),
        Kind::Fixed64 => "fixed64".into(),
        Kind::Sfixed32 => "sfixed32".into(),
        Kind::Sfixed64 => "sfixed64".into(),
        Kind::Bool => "bool".into(),
        Kind::String => "string".into(),
        Kind::Bytes => "bytes".into(),
        Kind::Message(m) => format!("message {}", m.full_name()),
        Kind::Enum(e) => format!("enum {}", e.full_name()),
    }
}

/// The field of `md` called one of `names`, checked to be `want` (repeated or not).
fn field(
    md: &MessageDescriptor,
    names: &[&str],
    want: Want,
    repeated: bool,
) -> Result<FieldDescriptor, String> {
    let Some(fd) = names.iter().find_map(|n| md.get_field_by_name(n)) else {
        let have: Vec<String> = md.fields().map(|f| f.name().to_owned()).collect();
        return Err(format!(
            "{}: no field {} (it has: {})",
            md.full_name(),
            names.join(" or "),
            if have.is_empty() {
                "none".to_owned()
            } else {
                have.join(", ")
            }
        ));
    };
    let kind = fd.kind();
    if fd.is_map() || fd.is_list() != repeated || !want.accepts(&kind) {
        let shape = |list: bool| if list { "repeated " } else { "" };
        let found = if fd.is_map() {
            "a map".to_owned()
        } else {
            format!("{}{}", shape(fd.is_list()), kind_name(&kind))
        };
        return Err(format!(
            "{}: expected {}{}, found {found}",
            fd.full_name(),
            shape(repeated),
            want.describe(),
        ));
    }
    Ok(fd)
}

/// [`field`] for a field that a schema may lack (one added to posefix's own since): `None`
/// when it is absent, an error when it is there with another type.
fn optional_field(
    md: &MessageDescriptor,
    name: &str,
    want: Want,
) -> Result<Option<FieldDescriptor>, String> {
    md.get_field_by_name(name)
        .map(|_| field(md, &[name], want, false))
        .transpose()
}

/// A message-typed field and the layout of its message.
#[derive(Debug, Clone)]
struct Sub<T> {
    field: FieldDescriptor,
    layout: T,
}

impl<T> Sub<T> {
    fn new(
        md: &MessageDescriptor,
        names: &[&str],
        repeated: bool,
        layout: impl FnOnce(&MessageDescriptor) -> Result<T, String>,
    ) -> Result<Self, String> {
        let field = field(md, names, Want::Message, repeated)?;
        let Kind::Message(sub) = field.kind() else {
            unreachable!("field() checked the kind")
        };
        Ok(Sub {
            layout: layout(&sub)?,
            field,
        })
    }
}

#[derive(Debug, Clone)]
struct TimeL {
    sec: FieldDescriptor,
    nsec: FieldDescriptor,
}

impl TimeL {
    fn new(md: &MessageDescriptor) -> Result<Self, String> {
        Ok(TimeL {
            sec: field(md, &["seconds", "sec"], Want::Int, false)?,
            nsec: field(md, &["nanos", "nsec", "nanosec"], Want::Int, false)?,
        })
    }
}

#[derive(Debug, Clone)]
struct Vec3L {
    x: FieldDescriptor,
    y: FieldDescriptor,
    z: FieldDescriptor,
}

impl Vec3L {
    fn new(md: &MessageDescriptor) -> Result<Self, String> {
        Ok(Vec3L {
            x: field(md, &["x"], Want::Float, false)?,
            y: field(md, &["y"], Want::Float, false)?,
            z: field(md, &["z"], Want::Float, false)?,
        })
    }
}

#[derive(Debug, Clone)]
struct QuatL {
    x: FieldDescriptor,
    y: FieldDescriptor,
    z: FieldDescriptor,
    w: FieldDescriptor,
}

impl QuatL {
    fn new(md: &MessageDescriptor) -> Result<Self, String> {
        Ok(QuatL {
            x: field(md, &["x"], Want::Float, false)?,
            y: field(md, &["y"], Want::Float, false)?,
            z: field(md, &["z"], Want::Float, false)?,
            w: field(md, &["w"], Want::Float, false)?,
        })
    }
}

#[derive(Debug, Clone)]
struct PoseL {
    position: Sub<Vec3L>,
    orientation: Sub<QuatL>,
}

impl PoseL {
    fn new(md: &MessageDescriptor) -> Result<Self, String> {
        Ok(PoseL {
            position: Sub::new(md, &["position"], false, Vec3L::new)?,
            orientation: Sub::new(md, &["orientation"], false, QuatL::new)?,
        })
    }
}

#[derive(Debug, Clone)]
struct LaserScanL {
    timestamp: Sub<TimeL>,
    frame_id: FieldDescriptor,
    pose: Sub<PoseL>,
    start_angle: FieldDescriptor,
    end_angle: FieldDescriptor,
    ranges: FieldDescriptor,
    intensities: FieldDescriptor,
}

impl LaserScanL {
    fn new(md: &MessageDescriptor) -> Result<Self, String> {
        Ok(LaserScanL {
            timestamp: Sub::new(md, &["timestamp"], false, TimeL::new)?,
            frame_id: field(md, &["frame_id"], Want::Str, false)?,
            pose: Sub::new(md, &["pose"], false, PoseL::new)?,
            start_angle: field(md, &["start_angle"], Want::Float, false)?,
            end_angle: field(md, &["end_angle"], Want::Float, false)?,
            ranges: field(md, &["ranges"], Want::Float, true)?,
            intensities: field(md, &["intensities"], Want::Float, true)?,
        })
    }

    fn read(&self, m: &DynamicMessage) -> Result<LaserScan, DecodeError> {
        Ok(LaserScan {
            timestamp: read_time(m, &self.timestamp)?,
            frame_id: read_string(m, &self.frame_id)?,
            pose: read_pose(m, &self.pose)?,
            start_angle: read_f64(m, &self.start_angle)?,
            end_angle: read_f64(m, &self.end_angle)?,
            ranges: read_f64_list(m, &self.ranges)?,
            intensities: read_f64_list(m, &self.intensities)?,
        })
    }
}

#[derive(Debug, Clone)]
struct PoseInFrameL {
    timestamp: Sub<TimeL>,
    frame_id: FieldDescriptor,
    pose: Sub<PoseL>,
}

impl PoseInFrameL {
    fn new(md: &MessageDescriptor) -> Result<Self, String> {
        Ok(PoseInFrameL {
            timestamp: Sub::new(md, &["timestamp"], false, TimeL::new)?,
            frame_id: field(md, &["frame_id"], Want::Str, false)?,
            pose: Sub::new(md, &["pose"], false, PoseL::new)?,
        })
    }

    fn read(&self, m: &DynamicMessage) -> Result<PoseInFrame, DecodeError> {
        Ok(PoseInFrame {
            timestamp: read_time(m, &self.timestamp)?,
            frame_id: read_string(m, &self.frame_id)?,
            pose: read_pose(m, &self.pose)?,
        })
    }
}

#[derive(Debug, Clone)]
struct PosesInFrameL {
    timestamp: Sub<TimeL>,
    frame_id: FieldDescriptor,
    poses: Sub<PoseL>,
}

impl PosesInFrameL {
    fn new(md: &MessageDescriptor) -> Result<Self, String> {
        Ok(PosesInFrameL {
            timestamp: Sub::new(md, &["timestamp"], false, TimeL::new)?,
            frame_id: field(md, &["frame_id"], Want::Str, false)?,
            poses: Sub::new(md, &["poses"], true, PoseL::new)?,
        })
    }

    fn read(&self, m: &DynamicMessage) -> Result<PosesInFrame, DecodeError> {
        Ok(PosesInFrame {
            timestamp: read_time(m, &self.timestamp)?,
            frame_id: read_string(m, &self.frame_id)?,
            poses: read_message_list(m, &self.poses.field, |p| {
                read_pose_fields(p, &self.poses.layout)
            })?,
        })
    }
}

#[derive(Debug, Clone)]
struct FrameTransformL {
    timestamp: Sub<TimeL>,
    parent_frame_id: FieldDescriptor,
    child_frame_id: FieldDescriptor,
    translation: Sub<Vec3L>,
    rotation: Sub<QuatL>,
}

impl FrameTransformL {
    fn new(md: &MessageDescriptor) -> Result<Self, String> {
        Ok(FrameTransformL {
            timestamp: Sub::new(md, &["timestamp"], false, TimeL::new)?,
            parent_frame_id: field(md, &["parent_frame_id"], Want::Str, false)?,
            child_frame_id: field(md, &["child_frame_id"], Want::Str, false)?,
            translation: Sub::new(md, &["translation"], false, Vec3L::new)?,
            rotation: Sub::new(md, &["rotation"], false, QuatL::new)?,
        })
    }

    fn read(&self, m: &DynamicMessage) -> Result<FrameTransform, DecodeError> {
        Ok(FrameTransform {
            timestamp: read_time(m, &self.timestamp)?,
            parent_frame_id: read_string(m, &self.parent_frame_id)?,
            child_frame_id: read_string(m, &self.child_frame_id)?,
            translation: read_vector3(m, &self.translation)?,
            rotation: read_quaternion(m, &self.rotation)?,
        })
    }
}

#[derive(Debug, Clone)]
struct FrameTransformsL {
    transforms: Sub<FrameTransformL>,
}

impl FrameTransformsL {
    fn new(md: &MessageDescriptor) -> Result<Self, String> {
        Ok(FrameTransformsL {
            transforms: Sub::new(md, &["transforms"], true, FrameTransformL::new)?,
        })
    }

    fn read(&self, m: &DynamicMessage) -> Result<FrameTransforms, DecodeError> {
        Ok(FrameTransforms {
            transforms: read_message_list(m, &self.transforms.field, |t| {
                self.transforms.layout.read(t)
            })?,
        })
    }
}

#[derive(Debug, Clone)]
struct AlignmentL {
    timestamp: Sub<TimeL>,
    frame_id: FieldDescriptor,
    status: FieldDescriptor,
    detections: FieldDescriptor,
    pairs: FieldDescriptor,
    has_transform: FieldDescriptor,
    scale: FieldDescriptor,
    cos: FieldDescriptor,
    sin: FieldDescriptor,
    tx: FieldDescriptor,
    ty: FieldDescriptor,
    residual_rms: FieldDescriptor,
    /// Absent from the schema of an older posefix (read as 0).
    inliers: Option<FieldDescriptor>,
    outliers: Option<FieldDescriptor>,
    /// Absent from the schema of an older posefix (read as empty).
    landmarks: Option<FieldDescriptor>,
}

impl AlignmentL {
    fn new(md: &MessageDescriptor) -> Result<Self, String> {
        let float = |name: &str| field(md, &[name], Want::Float, false);
        Ok(AlignmentL {
            timestamp: Sub::new(md, &["timestamp"], false, TimeL::new)?,
            frame_id: field(md, &["frame_id"], Want::Str, false)?,
            status: field(md, &["status"], Want::Int, false)?,
            detections: field(md, &["detections"], Want::Int, false)?,
            pairs: field(md, &["pairs"], Want::Int, false)?,
            has_transform: field(md, &["has_transform"], Want::Bool, false)?,
            scale: float("scale")?,
            cos: float("cos")?,
            sin: float("sin")?,
            tx: float("tx")?,
            ty: float("ty")?,
            residual_rms: float("residual_rms")?,
            inliers: optional_field(md, "inliers", Want::Int)?,
            outliers: optional_field(md, "outliers", Want::Int)?,
            landmarks: md
                .get_field_by_name("landmarks")
                .map(|_| field(md, &["landmarks"], Want::Int, true))
                .transpose()?,
        })
    }

    fn read(&self, m: &DynamicMessage) -> Result<Alignment, DecodeError> {
        Ok(Alignment {
            timestamp: read_time(m, &self.timestamp)?,
            frame_id: read_string(m, &self.frame_id)?,
            status: read_int(m, &self.status, 0, u8::MAX.into())? as u8,
            detections: read_int(m, &self.detections, 0, u32::MAX.into())? as u32,
            pairs: read_int(m, &self.pairs, 0, u32::MAX.into())? as u32,
            has_transform: read_bool(m, &self.has_transform)?,
            scale: read_f64(m, &self.scale)?,
            cos: read_f64(m, &self.cos)?,
            sin: read_f64(m, &self.sin)?,
            tx: read_f64(m, &self.tx)?,
            ty: read_f64(m, &self.ty)?,
            residual_rms: read_f64(m, &self.residual_rms)?,
            inliers: read_optional_u32(m, self.inliers.as_ref())?,
            outliers: read_optional_u32(m, self.outliers.as_ref())?,
            landmarks: match &self.landmarks {
                Some(fd) => read_i32_list(m, fd)?,
                None => Vec::new(),
            },
        })
    }
}

/// The int32 values of a repeated integer field.
fn read_i32_list(m: &DynamicMessage, fd: &FieldDescriptor) -> Result<Vec<i32>, DecodeError> {
    let expected = format!("an integer in {}..={}", i32::MIN, i32::MAX);
    match &*m.get_field(fd) {
        Value::List(items) => items
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let n = match v {
                    Value::I32(n) => Some(i64::from(*n)),
                    Value::I64(n) => Some(*n),
                    Value::U32(n) => Some(i64::from(*n)),
                    Value::U64(n) => i64::try_from(*n).ok(),
                    Value::EnumNumber(n) => Some(i64::from(*n)),
                    _ => None,
                };
                n.and_then(|n| i32::try_from(n).ok()).ok_or_else(|| {
                    DecodeError::mismatch(expected.clone(), describe(v))
                        .at_index(i)
                        .at(fd.name())
                })
            })
            .collect(),
        other => Err(DecodeError::mismatch("repeated int32", describe(other)).at(fd.name())),
    }
}

/// A u32 of a field the schema may lack (0 then).
fn read_optional_u32(m: &DynamicMessage, fd: Option<&FieldDescriptor>) -> Result<u32, DecodeError> {
    fd.map_or(Ok(0), |fd| {
        read_int(m, fd, 0, u32::MAX.into()).map(|v| v as u32)
    })
}

// ---- reading values; the schema checks make a mismatch impossible, but it is an error anyway --

fn describe(v: &Value) -> String {
    match v {
        Value::Bool(b) => format!("bool {b}"),
        Value::I32(n) => format!("int32 {n}"),
        Value::I64(n) => format!("int64 {n}"),
        Value::U32(n) => format!("uint32 {n}"),
        Value::U64(n) => format!("uint64 {n}"),
        Value::F32(n) => format!("float {n}"),
        Value::F64(n) => format!("double {n}"),
        Value::String(_) => "a string".into(),
        Value::Bytes(_) => "bytes".into(),
        Value::EnumNumber(n) => format!("enum value {n}"),
        Value::Message(m) => format!("message {}", m.descriptor().full_name()),
        Value::List(l) => format!("a list of {}", l.len()),
        Value::Map(_) => "a map".into(),
    }
}

fn float_of(v: &Value) -> Result<f64, DecodeError> {
    match v {
        Value::F64(x) => Ok(*x),
        Value::F32(x) => Ok(f64::from(*x)),
        other => Err(DecodeError::mismatch("double", describe(other))),
    }
}

fn read_f64(m: &DynamicMessage, fd: &FieldDescriptor) -> Result<f64, DecodeError> {
    float_of(&m.get_field(fd)).map_err(|e| e.at(fd.name()))
}

fn read_f64_list(m: &DynamicMessage, fd: &FieldDescriptor) -> Result<Vec<f64>, DecodeError> {
    match &*m.get_field(fd) {
        Value::List(items) => items
            .iter()
            .enumerate()
            .map(|(i, v)| float_of(v).map_err(|e| e.at_index(i).at(fd.name())))
            .collect(),
        other => Err(DecodeError::mismatch("repeated double", describe(other)).at(fd.name())),
    }
}

/// An integer field as a value in `min..=max`.
fn read_int(
    m: &DynamicMessage,
    fd: &FieldDescriptor,
    min: i128,
    max: i128,
) -> Result<i128, DecodeError> {
    let v = m.get_field(fd);
    let n = match &*v {
        Value::I32(n) => i128::from(*n),
        Value::I64(n) => i128::from(*n),
        Value::U32(n) => i128::from(*n),
        Value::U64(n) => i128::from(*n),
        Value::EnumNumber(n) => i128::from(*n),
        other => {
            return Err(DecodeError::mismatch("an integer", describe(other)).at(fd.name()));
        }
    };
    if (min..=max).contains(&n) {
        Ok(n)
    } else {
        Err(
            DecodeError::mismatch(format!("an integer in {min}..={max}"), describe(&v))
                .at(fd.name()),
        )
    }
}

fn read_bool(m: &DynamicMessage, fd: &FieldDescriptor) -> Result<bool, DecodeError> {
    match &*m.get_field(fd) {
        Value::Bool(b) => Ok(*b),
        other => Err(DecodeError::mismatch("bool", describe(other)).at(fd.name())),
    }
}

fn read_string(m: &DynamicMessage, fd: &FieldDescriptor) -> Result<String, DecodeError> {
    match m.get_field(fd) {
        Cow::Borrowed(Value::String(s)) => Ok(s.clone()),
        Cow::Owned(Value::String(s)) => Ok(s),
        other => Err(DecodeError::mismatch("string", describe(&other)).at(fd.name())),
    }
}

/// The sub-message of a singular message field; `None` when it is not set.
fn read_message<T>(
    m: &DynamicMessage,
    fd: &FieldDescriptor,
    read: impl FnOnce(&DynamicMessage) -> Result<T, DecodeError>,
) -> Result<Option<T>, DecodeError> {
    if !m.has_field(fd) {
        return Ok(None);
    }
    match &*m.get_field(fd) {
        Value::Message(sub) => read(sub).map(Some),
        other => Err(DecodeError::mismatch("a message", describe(other))),
    }
    .map_err(|e| e.at(fd.name()))
}

fn read_message_list<T>(
    m: &DynamicMessage,
    fd: &FieldDescriptor,
    read: impl Fn(&DynamicMessage) -> Result<T, DecodeError>,
) -> Result<Vec<T>, DecodeError> {
    match &*m.get_field(fd) {
        Value::List(items) => items
            .iter()
            .enumerate()
            .map(|(i, v)| {
                match v {
                    Value::Message(sub) => read(sub),
                    other => Err(DecodeError::mismatch("a message", describe(other))),
                }
                .map_err(|e| e.at_index(i).at(fd.name()))
            })
            .collect(),
        other => Err(DecodeError::mismatch("a repeated message", describe(other)).at(fd.name())),
    }
}

fn read_time(m: &DynamicMessage, l: &Sub<TimeL>) -> Result<Timestamp, DecodeError> {
    let t = read_message(m, &l.field, |t| {
        Ok(Timestamp {
            sec: read_int(t, &l.layout.sec, 0, u32::MAX.into())? as u32,
            nsec: read_int(t, &l.layout.nsec, 0, u32::MAX.into())? as u32,
        })
    })?;
    Ok(t.unwrap_or_default())
}

fn read_vector3_fields(v: &DynamicMessage, l: &Vec3L) -> Result<Vector3, DecodeError> {
    Ok(Vector3 {
        x: read_f64(v, &l.x)?,
        y: read_f64(v, &l.y)?,
        z: read_f64(v, &l.z)?,
    })
}

fn read_vector3(m: &DynamicMessage, l: &Sub<Vec3L>) -> Result<Vector3, DecodeError> {
    let v = read_message(m, &l.field, |v| read_vector3_fields(v, &l.layout))?;
    Ok(v.unwrap_or_default())
}

fn read_quaternion(m: &DynamicMessage, l: &Sub<QuatL>) -> Result<Quaternion, DecodeError> {
    let q = read_message(m, &l.field, |q| {
        Ok(Quaternion {
            x: read_f64(q, &l.layout.x)?,
            y: read_f64(q, &l.layout.y)?,
            z: read_f64(q, &l.layout.z)?,
            w: read_f64(q, &l.layout.w)?,
        })
    })?;
    Ok(q.unwrap_or(Quaternion::IDENTITY))
}

fn read_pose_fields(p: &DynamicMessage, l: &PoseL) -> Result<Pose, DecodeError> {
    Ok(Pose {
        position: read_vector3(p, &l.position)?,
        orientation: read_quaternion(p, &l.orientation)?,
    })
}

fn read_pose(m: &DynamicMessage, l: &Sub<PoseL>) -> Result<Pose, DecodeError> {
    let p = read_message(m, &l.field, |p| read_pose_fields(p, &l.layout))?;
    Ok(p.unwrap_or_default())
}

// ---------------------------------------------------------------------------------------------
// Encoding
// ---------------------------------------------------------------------------------------------

/// Encodes a [`Message`] of any schema.
pub fn encode(message: &Message) -> Vec<u8> {
    match message {
        Message::LaserScan(m) => encode_laser_scan(m),
        Message::PoseInFrame(m) => encode_pose_in_frame(m),
        Message::PosesInFrame(m) => encode_poses_in_frame(m),
        Message::FrameTransform(m) => encode_frame_transform(m),
        Message::FrameTransforms(m) => encode_frame_transforms(m),
        Message::Alignment(m) => encode_alignment(m),
    }
}

pub fn encode_laser_scan(m: &LaserScan) -> Vec<u8> {
    let mut w =
        Writer::with_capacity(64 + m.frame_id.len() + 8 * (m.ranges.len() + m.intensities.len()));
    w.message(1, |w| w.timestamp(m.timestamp));
    w.string(2, &m.frame_id);
    w.message(3, |w| w.pose(&m.pose));
    w.double(4, m.start_angle);
    w.double(5, m.end_angle);
    w.packed_doubles(6, &m.ranges);
    w.packed_doubles(7, &m.intensities);
    w.0
}

pub fn encode_pose_in_frame(m: &PoseInFrame) -> Vec<u8> {
    let mut w = Writer::with_capacity(128 + m.frame_id.len());
    w.message(1, |w| w.timestamp(m.timestamp));
    w.string(2, &m.frame_id);
    w.message(3, |w| w.pose(&m.pose));
    w.0
}

pub fn encode_poses_in_frame(m: &PosesInFrame) -> Vec<u8> {
    let mut w = Writer::with_capacity(32 + m.frame_id.len() + 80 * m.poses.len());
    w.message(1, |w| w.timestamp(m.timestamp));
    w.string(2, &m.frame_id);
    for p in &m.poses {
        w.message(3, |w| w.pose(p));
    }
    w.0
}

pub fn encode_frame_transform(m: &FrameTransform) -> Vec<u8> {
    let mut w = Writer::with_capacity(128);
    w.frame_transform(m);
    w.0
}

pub fn encode_frame_transforms(m: &FrameTransforms) -> Vec<u8> {
    let mut w = Writer::with_capacity(128 * m.transforms.len());
    for t in &m.transforms {
        w.message(1, |w| w.frame_transform(t));
    }
    w.0
}

pub fn encode_alignment(m: &Alignment) -> Vec<u8> {
    let mut w = Writer::with_capacity(128);
    w.message(1, |w| w.timestamp(m.timestamp));
    w.string(2, &m.frame_id);
    w.varint(3, u64::from(m.status));
    w.varint(4, u64::from(m.detections));
    w.varint(5, u64::from(m.pairs));
    w.varint(6, u64::from(m.has_transform));
    w.double(7, m.scale);
    w.double(8, m.cos);
    w.double(9, m.sin);
    w.double(10, m.tx);
    w.double(11, m.ty);
    w.double(12, m.residual_rms);
    w.varint(13, u64::from(m.inliers));
    w.varint(14, u64::from(m.outliers));
    w.packed_int32s(15, &m.landmarks);
    w.0
}

/// Canonical proto3 writer: scalars equal to their default (0, "", false) are left out.
/// The canonical proto3 writer of posefix's own messages (also for `super::scene`): zero
/// scalars and empty strings left out, sub-messages always written, fields in number order.
#[derive(Default)]
pub(crate) struct Writer(pub(crate) Vec<u8>);

impl Writer {
    fn with_capacity(n: usize) -> Self {
        Writer(Vec::with_capacity(n))
    }

    pub(crate) fn varint(&mut self, tag: u32, v: u64) {
        if v != 0 {
            encode_key(tag, WireType::Varint, &mut self.0);
            encode_varint(v, &mut self.0);
        }
    }

    /// A double; left out only when it is +0.0 (its bits are all zero), so -0.0 survives.
    pub(crate) fn double(&mut self, tag: u32, v: f64) {
        if v.to_bits() != 0 {
            encode_key(tag, WireType::SixtyFourBit, &mut self.0);
            self.0.extend_from_slice(&v.to_le_bytes());
        }
    }

    pub(crate) fn string(&mut self, tag: u32, s: &str) {
        if !s.is_empty() {
            encode_key(tag, WireType::LengthDelimited, &mut self.0);
            encode_varint(s.len() as u64, &mut self.0);
            self.0.extend_from_slice(s.as_bytes());
        }
    }

    pub(crate) fn packed_doubles(&mut self, tag: u32, xs: &[f64]) {
        if !xs.is_empty() {
            encode_key(tag, WireType::LengthDelimited, &mut self.0);
            encode_varint(8 * xs.len() as u64, &mut self.0);
            for x in xs {
                self.0.extend_from_slice(&x.to_le_bytes());
            }
        }
    }

    /// A packed repeated int32, each a varint (a negative one sign-extended to ten bytes, as
    /// protobuf writes an int32); left out when empty.
    pub(crate) fn packed_int32s(&mut self, tag: u32, xs: &[i32]) {
        if !xs.is_empty() {
            let mut body = Vec::with_capacity(xs.len());
            for &x in xs {
                encode_varint(i64::from(x) as u64, &mut body);
            }
            encode_key(tag, WireType::LengthDelimited, &mut self.0);
            encode_varint(body.len() as u64, &mut self.0);
            self.0.extend_from_slice(&body);
        }
    }

    /// A sub-message, always written (presence is what tells an identity pose from a zero one).
    pub(crate) fn message(&mut self, tag: u32, f: impl FnOnce(&mut Writer)) {
        let mut sub = Writer(Vec::new());
        f(&mut sub);
        encode_key(tag, WireType::LengthDelimited, &mut self.0);
        encode_varint(sub.0.len() as u64, &mut self.0);
        self.0.extend_from_slice(&sub.0);
    }

    /// `google.protobuf.Timestamp`: int64 seconds = 1, int32 nanos = 2.
    pub(crate) fn timestamp(&mut self, t: Timestamp) {
        // nanos is an int32 below one second: carry any excess into the seconds
        let t = Timestamp::from_nanos(t.to_nanos());
        self.varint(1, u64::from(t.sec));
        self.varint(2, u64::from(t.nsec));
    }

    pub(crate) fn vector3(&mut self, v: &Vector3) {
        self.double(1, v.x);
        self.double(2, v.y);
        self.double(3, v.z);
    }

    pub(crate) fn quaternion(&mut self, q: &Quaternion) {
        self.double(1, q.x);
        self.double(2, q.y);
        self.double(3, q.z);
        self.double(4, q.w);
    }

    pub(crate) fn pose(&mut self, p: &Pose) {
        self.message(1, |w| w.vector3(&p.position));
        self.message(2, |w| w.quaternion(&p.orientation));
    }

    fn frame_transform(&mut self, t: &FrameTransform) {
        self.message(1, |w| w.timestamp(t.timestamp));
        self.string(2, &t.parent_frame_id);
        self.string(3, &t.child_frame_id);
        self.message(4, |w| w.vector3(&t.translation));
        self.message(5, |w| w.quaternion(&t.rotation));
    }
}

#[cfg(test)]
mod tests {
    use super::super::samples;
    use super::*;
    use prost_reflect::prost_types::{
        field_descriptor_proto::{Label, Type},
        DescriptorProto, FieldDescriptorProto, FileDescriptorProto,
    };

    fn all_samples() -> Vec<Message> {
        vec![
            Message::LaserScan(samples::laser_scan()),
            Message::PoseInFrame(samples::pose_in_frame()),
            Message::PosesInFrame(samples::poses_in_frame()),
            Message::FrameTransform(samples::frame_transform()),
            Message::FrameTransforms(samples::frame_transforms()),
            Message::Alignment(samples::alignment()),
        ]
    }

    #[test]
    fn round_trips_every_type_through_our_own_descriptors() {
        for m in all_samples() {
            let name = m.schema_name();
            let bytes = encode(&m);
            for data in [file_descriptor_set(), schema_data(name).unwrap()] {
                let d = ProtoDecoder::new(name, data).unwrap();
                assert_eq!(d.schema_name(), name);
                assert_eq!(d.decode(&bytes).unwrap(), m, "{name}");
            }
        }
        // the typed entry points
        let scan = samples::laser_scan();
        let d = ProtoDecoder::builtin(LASER_SCAN).unwrap();
        assert_eq!(
            d.decode_laser_scan(&encode_laser_scan(&scan)).unwrap(),
            scan
        );
        let d = ProtoDecoder::builtin(POSE_IN_FRAME).unwrap();
        let p = samples::pose_in_frame();
        assert_eq!(
            d.decode_pose_in_frame(&encode_pose_in_frame(&p)).unwrap(),
            p
        );
        let d = ProtoDecoder::builtin(POSES_IN_FRAME).unwrap();
        let p = samples::poses_in_frame();
        assert_eq!(
            d.decode_poses_in_frame(&encode_poses_in_frame(&p)).unwrap(),
            p
        );
        let d = ProtoDecoder::builtin(FRAME_TRANSFORM).unwrap();
        let t = samples::frame_transform();
        assert_eq!(
            d.decode_frame_transform(&encode_frame_transform(&t))
                .unwrap(),
            t
        );
        let d = ProtoDecoder::builtin(FRAME_TRANSFORMS).unwrap();
        let t = samples::frame_transforms();
        assert_eq!(
            d.decode_frame_transforms(&encode_frame_transforms(&t))
                .unwrap(),
            t
        );
        let d = ProtoDecoder::builtin(ALIGNMENT).unwrap();
        let a = samples::alignment();
        assert_eq!(d.decode_alignment(&encode_alignment(&a)).unwrap(), a);
        // defaults: an empty message is the identity pose, not a zero quaternion
        let d = ProtoDecoder::builtin(LASER_SCAN).unwrap();
        assert_eq!(d.decode_laser_scan(&[]).unwrap(), LaserScan::default());
        assert_eq!(
            d.decode_laser_scan(&encode_laser_scan(&LaserScan::default()))
                .unwrap(),
            LaserScan::default()
        );
    }

    #[test]
    fn proto3_presence_semantics() {
        // a present rotation whose w is 0 is not written as w, and decodes as 0, not 1
        let t = FrameTransform {
            rotation: Quaternion {
                x: 1.0,
                y: 0.0,
                z: 0.0,
                w: 0.0,
            },
            ..FrameTransform::default()
        };
        let d = ProtoDecoder::builtin(FRAME_TRANSFORM).unwrap();
        assert_eq!(
            d.decode_frame_transform(&encode_frame_transform(&t))
                .unwrap(),
            t
        );
        // -0.0 and NaN survive, non-finite ranges too
        let s = LaserScan {
            start_angle: -0.0,
            ranges: vec![f64::INFINITY, f64::NAN, 0.0, -0.0],
            ..LaserScan::default()
        };
        let back = ProtoDecoder::builtin(LASER_SCAN)
            .unwrap()
            .decode_laser_scan(&encode_laser_scan(&s))
            .unwrap();
        assert_eq!(back.start_angle.to_bits(), (-0.0f64).to_bits());
        let bits: Vec<u64> = back.ranges.iter().map(|x| x.to_bits()).collect();
        let want: Vec<u64> = s.ranges.iter().map(|x| x.to_bits()).collect();
        assert_eq!(bits, want);
        // an nsec of a second or more is carried into the seconds
        let p = PoseInFrame {
            timestamp: Timestamp {
                sec: 1,
                nsec: 2_500_000_000,
            },
            ..PoseInFrame::default()
        };
        let back = ProtoDecoder::builtin(POSE_IN_FRAME)
            .unwrap()
            .decode_pose_in_frame(&encode_pose_in_frame(&p))
            .unwrap();
        assert_eq!(
            back.timestamp,
            Timestamp {
                sec: 3,
                nsec: 500_000_000
            }
        );
    }

    /// Our encoder writes canonical proto3: prost-reflect, decoding and re-encoding by our
    /// descriptors, gives the same bytes.
    #[test]
    fn encoding_is_canonical() {
        let pool = DescriptorPool::decode(file_descriptor_set()).unwrap();
        for m in all_samples() {
            let bytes = encode(&m);
            let desc = pool.get_message_by_name(m.schema_name()).unwrap();
            let dynamic = DynamicMessage::decode(desc, bytes.as_slice()).unwrap();
            assert_eq!(dynamic.encode_to_vec(), bytes, "{}", m.schema_name());
        }
        assert_eq!(
            encode_pose_in_frame(&PoseInFrame::default()),
            // timestamp {}, pose { position {}, orientation { w: 1.0 } }
            [0x0a, 0x00, 0x1a, 0x0d, 0x0a, 0x00, 0x12, 0x09, 0x21, 0, 0, 0, 0, 0, 0, 0xf0, 0x3f]
        );
    }

    #[test]
    fn descriptor_sets_hold_every_dependency() {
        let set = FileDescriptorSet::decode(file_descriptor_set()).unwrap();
        let names: Vec<&str> = set.file.iter().map(|f| f.name()).collect();
        for f in [
            "google/protobuf/timestamp.proto",
            "foxglove/LaserScan.proto",
            "foxglove/Pose.proto",
            "foxglove/Vector3.proto",
            "foxglove/Quaternion.proto",
            "foxglove/PoseInFrame.proto",
            "foxglove/PosesInFrame.proto",
            "foxglove/FrameTransform.proto",
            "foxglove/FrameTransforms.proto",
            "posefix/Alignment.proto",
        ] {
            assert!(names.contains(&f), "{f} missing from {names:?}");
        }
        let pool = DescriptorPool::decode(file_descriptor_set()).unwrap();
        let scan = pool.get_message_by_name("foxglove.LaserScan").unwrap();
        let fields: Vec<(u32, String)> = scan
            .fields()
            .map(|f| (f.number(), f.name().to_owned()))
            .collect();
        let fields: Vec<(u32, &str)> = fields.iter().map(|(n, s)| (*n, s.as_str())).collect();
        assert_eq!(
            fields,
            [
                (1, "timestamp"),
                (2, "frame_id"),
                (3, "pose"),
                (4, "start_angle"),
                (5, "end_angle"),
                (6, "ranges"),
                (7, "intensities")
            ]
        );
        assert_eq!(
            scan.get_field_by_name("timestamp")
                .unwrap()
                .kind()
                .as_message()
                .unwrap()
                .full_name(),
            "google.protobuf.Timestamp"
        );
        // each message's own set: its file and imports, resolvable on its own
        for name in SCHEMA_NAMES {
            let data = schema_data(name).unwrap();
            let pool = DescriptorPool::decode(data).unwrap();
            assert!(pool.get_message_by_name(name).is_some(), "{name}");
        }
        let scan_set = FileDescriptorSet::decode(schema_data(LASER_SCAN).unwrap()).unwrap();
        let mut files: Vec<&str> = scan_set.file.iter().map(|f| f.name()).collect();
        files.sort();
        assert_eq!(
            files,
            [
                "foxglove/LaserScan.proto",
                "foxglove/Pose.proto",
                "foxglove/Quaternion.proto",
                "foxglove/Vector3.proto",
                "google/protobuf/timestamp.proto"
            ]
        );
        assert_eq!(schema_data("foxglove.Nope"), None);
    }

    // ---- third-party descriptor sets, built by hand ----

    fn fld(
        name: &str,
        number: i32,
        ty: Type,
        repeated: bool,
        type_name: Option<&str>,
    ) -> FieldDescriptorProto {
        FieldDescriptorProto {
            name: Some(name.into()),
            number: Some(number),
            label: Some(if repeated {
                Label::Repeated
            } else {
                Label::Optional
            } as i32),
            r#type: Some(ty as i32),
            type_name: type_name.map(Into::into),
            ..Default::default()
        }
    }

    fn msg(name: &str, fields: Vec<FieldDescriptorProto>) -> DescriptorProto {
        DescriptorProto {
            name: Some(name.into()),
            field: fields,
            ..Default::default()
        }
    }

    fn timestamp_file() -> FileDescriptorProto {
        FileDescriptorProto {
            name: Some("google/protobuf/timestamp.proto".into()),
            package: Some("google.protobuf".into()),
            syntax: Some("proto3".into()),
            message_type: vec![msg(
                "Timestamp",
                vec![
                    fld("nanos", 2, Type::Int32, false, None),
                    fld("seconds", 1, Type::Int64, false, None),
                ],
            )],
            ..Default::default()
        }
    }

    /// One file holding every foxglove message, messages and fields in reverse order; with
    /// `renumber`, LaserScan's fields get other numbers and `ranges` is a float list.
    fn third_party_file(renumber: bool) -> FileDescriptorProto {
        use Type::*;
        let (ranges_ty, n) = if renumber { (Float, 10) } else { (Double, 0) };
        FileDescriptorProto {
            name: Some("vendor/all_foxglove.proto".into()),
            package: Some("foxglove".into()),
            syntax: Some("proto3".into()),
            dependency: vec!["google/protobuf/timestamp.proto".into()],
            message_type: vec![
                msg(
                    "FrameTransforms",
                    vec![fld(
                        "transforms",
                        1,
                        Message,
                        true,
                        Some(".foxglove.FrameTransform"),
                    )],
                ),
                msg(
                    "FrameTransform",
                    vec![
                        fld("rotation", 5, Message, false, Some(".foxglove.Quaternion")),
                        fld("translation", 4, Message, false, Some(".foxglove.Vector3")),
                        fld("child_frame_id", 3, String, false, None),
                        fld("parent_frame_id", 2, String, false, None),
                        fld(
                            "timestamp",
                            1,
                            Message,
                            false,
                            Some(".google.protobuf.Timestamp"),
                        ),
                    ],
                ),
                msg(
                    "LaserScan",
                    vec![
                        fld("intensities", 7 + n, Double, true, None),
                        fld("ranges", 6 + n, ranges_ty, true, None),
                        fld("end_angle", 5 + n, Double, false, None),
                        fld("start_angle", 4 + n, Double, false, None),
                        fld("pose", 3 + n, Message, false, Some(".foxglove.Pose")),
                        fld("frame_id", 2 + n, String, false, None),
                        fld(
                            "timestamp",
                            1 + n,
                            Message,
                            false,
                            Some(".google.protobuf.Timestamp"),
                        ),
                        fld("vendor_extra", 99, String, false, None),
                    ],
                ),
                msg(
                    "Pose",
                    vec![
                        fld(
                            "orientation",
                            2,
                            Message,
                            false,
                            Some(".foxglove.Quaternion"),
                        ),
                        fld("position", 1, Message, false, Some(".foxglove.Vector3")),
                    ],
                ),
                msg(
                    "Quaternion",
                    vec![
                        fld("w", 4, Double, false, None),
                        fld("z", 3, Double, false, None),
                        fld("y", 2, Double, false, None),
                        fld("x", 1, Double, false, None),
                    ],
                ),
                msg(
                    "Vector3",
                    vec![
                        fld("z", 3, Double, false, None),
                        fld("y", 2, Double, false, None),
                        fld("x", 1, Double, false, None),
                    ],
                ),
            ],
            ..Default::default()
        }
    }

    fn set_bytes(files: Vec<FileDescriptorProto>) -> Vec<u8> {
        FileDescriptorSet { file: files }.encode_to_vec()
    }

    #[test]
    fn decodes_our_bytes_by_a_differently_built_descriptor_set() {
        // files in another order, the dependency listed after its user
        let data = set_bytes(vec![third_party_file(false), timestamp_file()]);
        let scan = samples::laser_scan();
        let d = ProtoDecoder::new(LASER_SCAN, &data).unwrap();
        assert_eq!(
            d.decode_laser_scan(&encode_laser_scan(&scan)).unwrap(),
            scan
        );
        let t = samples::frame_transforms();
        let d = ProtoDecoder::new(FRAME_TRANSFORMS, &data).unwrap();
        assert_eq!(
            d.decode_frame_transforms(&encode_frame_transforms(&t))
                .unwrap(),
            t
        );
        let d = ProtoDecoder::new(".foxglove.FrameTransform", &data).unwrap();
        let t = samples::frame_transform();
        assert_eq!(
            d.decode_frame_transform(&encode_frame_transform(&t))
                .unwrap(),
            t
        );
        // without google/protobuf/timestamp.proto in the set: posefix's copy stands in
        let data = set_bytes(vec![third_party_file(false)]);
        let d = ProtoDecoder::new(LASER_SCAN, &data).unwrap();
        assert_eq!(
            d.decode_laser_scan(&encode_laser_scan(&scan)).unwrap(),
            scan
        );
    }

    /// A writer whose LaserScan has other field numbers and float ranges: its bytes (written
    /// here by prost-reflect from that definition) are decoded by that definition.
    #[test]
    fn decodes_a_renumbered_definition_by_its_own_numbers() {
        let data = set_bytes(vec![timestamp_file(), third_party_file(true)]);
        let pool = DescriptorPool::decode(data.as_slice()).unwrap();
        let desc = pool.get_message_by_name(LASER_SCAN).unwrap();
        let mut m = DynamicMessage::new(desc.clone());
        let mut ts = DynamicMessage::new(
            pool.get_message_by_name("google.protobuf.Timestamp")
                .unwrap(),
        );
        ts.set_field_by_name("seconds", Value::I64(42));
        ts.set_field_by_name("nanos", Value::I32(7));
        m.set_field_by_name("timestamp", Value::Message(ts));
        m.set_field_by_name("frame_id", Value::String("laser".into()));
        m.set_field_by_name("start_angle", Value::F64(-1.0));
        m.set_field_by_name("end_angle", Value::F64(1.0));
        m.set_field_by_name(
            "ranges",
            Value::List(vec![Value::F32(1.5), Value::F32(2.25)]),
        );
        m.set_field_by_name("vendor_extra", Value::String("ignored".into()));
        let bytes = m.encode_to_vec();
        let d = ProtoDecoder::new(LASER_SCAN, &data).unwrap();
        let scan = d.decode_laser_scan(&bytes).unwrap();
        assert_eq!(scan.timestamp, Timestamp { sec: 42, nsec: 7 });
        assert_eq!(scan.frame_id, "laser");
        assert_eq!(scan.pose, Pose::default());
        assert_eq!((scan.start_angle, scan.end_angle), (-1.0, 1.0));
        assert_eq!(scan.ranges, vec![1.5, 2.25]);
        // ... while our own definition reads the same bytes differently (no misreading is
        // possible only because the decoder follows the input's schema)
        let ours = ProtoDecoder::builtin(LASER_SCAN)
            .unwrap()
            .decode_laser_scan(&bytes);
        assert_ne!(ours.ok().map(|s| s.ranges), Some(vec![1.5, 2.25]));
    }

    #[test]
    fn rejects_definitions_it_cannot_read() {
        let reject =
            |data: &[u8], name: &str| ProtoDecoder::new(name, data).unwrap_err().to_string();
        // ranges of another type
        let mut file = third_party_file(false);
        file.message_type[2].field[1] = fld("ranges", 6, Type::String, true, None);
        let e = reject(&set_bytes(vec![timestamp_file(), file]), LASER_SCAN);
        assert!(e.contains("foxglove.LaserScan.ranges: expected repeated double (or float), found repeated string"), "{e}");
        // singular where a list is needed
        let mut file = third_party_file(false);
        file.message_type[2].field[1] = fld("ranges", 6, Type::Double, false, None);
        let e = reject(&set_bytes(vec![timestamp_file(), file]), LASER_SCAN);
        assert!(
            e.contains("expected repeated double (or float), found double"),
            "{e}"
        );
        // a field missing
        let mut file = third_party_file(false);
        file.message_type[4].field.retain(|f| f.name() != "w");
        let e = reject(&set_bytes(vec![timestamp_file(), file]), FRAME_TRANSFORM);
        assert!(
            e.contains("foxglove.Quaternion: no field w (it has: x, y, z)"),
            "{e}"
        );
        // the message is not in the set
        let e = reject(
            &set_bytes(vec![timestamp_file(), third_party_file(false)]),
            POSE_IN_FRAME,
        );
        assert!(e.contains("defines no message foxglove.PoseInFrame"), "{e}");
        // a schema posefix does not read
        let e = reject(file_descriptor_set(), "foxglove.Pose");
        assert!(e.contains("posefix cannot decode this schema"), "{e}");
        // not a descriptor set at all, or an inconsistent one
        let e = reject(b"\xff\xff\xff", LASER_SCAN);
        assert!(e.contains("not a binary FileDescriptorSet"), "{e}");
        let mut file = third_party_file(false);
        file.dependency.clear();
        let e = reject(&set_bytes(vec![file]), LASER_SCAN);
        assert!(e.contains("invalid FileDescriptorSet"), "{e}");
        assert!(e.starts_with("protobuf schema foxglove.LaserScan: "), "{e}");
    }

    #[test]
    fn wrong_decoder_for_the_type_is_an_error() {
        let d = ProtoDecoder::builtin(LASER_SCAN).unwrap();
        let e = d.decode_pose_in_frame(&[]).unwrap_err();
        assert!(matches!(e.kind, DecodeErrorKind::WrongSchema { .. }));
        assert_eq!(
            e.to_string(),
            "foxglove.PoseInFrame: this protobuf decoder was made for foxglove.LaserScan, cannot decode foxglove.PoseInFrame"
        );
    }

    #[test]
    fn truncated_and_garbage_bytes_error_without_panic() {
        let d = ProtoDecoder::builtin(LASER_SCAN).unwrap();
        let full = encode_laser_scan(&samples::laser_scan());
        let mut errors = 0;
        for n in 0..full.len() {
            if let Err(e) = d.decode_laser_scan(&full[..n]) {
                assert!(e.path.starts_with("foxglove.LaserScan"), "{e}");
                assert!(matches!(e.kind, DecodeErrorKind::Protobuf { .. }), "{e}");
                errors += 1;
            }
        }
        // a cut inside a field is an error (cuts between top-level fields are valid messages)
        assert!(errors > full.len() / 2, "{errors} of {}", full.len());
        // a length prefix far past the end: an error, no 4 GiB allocation
        let e = d
            .decode_laser_scan(&[0x32, 0xff, 0xff, 0xff, 0xff, 0x0f, 0, 0])
            .unwrap_err();
        assert!(e.to_string().contains("invalid protobuf message"), "{e}");
        // a wire type that does not match the field's type
        assert!(d.decode_laser_scan(&[0x22, 0x01, 0x00]).is_err());
        // pseudo-random garbage, every decoder
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let decoders: Vec<ProtoDecoder> = SCHEMA_NAMES
            .iter()
            .map(|n| ProtoDecoder::builtin(n).unwrap())
            .collect();
        for len in 0..400 {
            let bytes: Vec<u8> = (0..len % 97)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x >> 24) as u8
                })
                .collect();
            for d in &decoders {
                let _ = d.decode(&bytes);
            }
        }
        // a timestamp that does not fit a Foxglove time is named
        let pool = DescriptorPool::decode(file_descriptor_set()).unwrap();
        let mut m = DynamicMessage::new(pool.get_message_by_name(POSE_IN_FRAME).unwrap());
        let mut ts = DynamicMessage::new(
            pool.get_message_by_name("google.protobuf.Timestamp")
                .unwrap(),
        );
        ts.set_field_by_name("seconds", Value::I64(-5));
        m.set_field_by_name("timestamp", Value::Message(ts));
        let e = ProtoDecoder::builtin(POSE_IN_FRAME)
            .unwrap()
            .decode_pose_in_frame(&m.encode_to_vec())
            .unwrap_err();
        assert_eq!(e.path, "foxglove.PoseInFrame.timestamp.seconds");
        assert_eq!(e.to_string(), "foxglove.PoseInFrame.timestamp.seconds: expected an integer in 0..=4294967295, found int64 -5");
    }

    #[test]
    fn decoder_is_send_and_sync() {
        fn check<T: Send + Sync + Clone>() {}
        check::<ProtoDecoder>();
    }
}
