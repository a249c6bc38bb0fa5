//! Foxglove JSON: messages of MCAP `message_encoding` `json`, schemas `jsonschema`.
//!
//! The JSON Schemas are `schemas/foxglove/<name>.json`, embedded at build time ([`schema`]).
//! Timestamps are `{"sec": u32, "nsec": u32}`; field names snake_case as Foxglove writes them
//! (the lowerCamelCase spelling of the protobuf JSON mapping, `frameId`, is accepted too).
//!
//! Decoding accepts what Foxglove's own writers and common hand-rolled ones produce:
//! - missing fields and `null` take the proto3 defaults (0, "", [], identity pose);
//! - unknown fields are ignored (newer schemas add `message_id`, `lineage`, ...);
//! - doubles may be the strings `"NaN"`, `"Infinity"`, `"-Infinity"` or a number in a string
//!   (protobuf's JSON mapping), and the bare tokens `NaN`, `Infinity`, `-Infinity` that Python's
//!   `json.dumps` writes; a `null` inside a number list (serde_json's spelling of a non-finite
//!   value) is NaN;
//! - integers may be integral floats (`3.0`) or decimal strings (`"3"`).
//!
//! Anything else of the wrong type is an error naming the field's path.
//!
//! Encoding writes every field, in schema order, compactly. Non-finite doubles are written as
//! the strings `"NaN"`, `"Infinity"`, `"-Infinity"` (JSON has no such numbers; this decodes
//! back exactly, but does not validate against a `"type": "number"` schema: write finite values
//! where the output must validate).

use super::*;
use serde_json::{Map, Value};

const LASER_SCAN_SCHEMA: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/schemas/foxglove/foxglove.LaserScan.json"
));
const POSE_IN_FRAME_SCHEMA: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/schemas/foxglove/foxglove.PoseInFrame.json"
));
const POSES_IN_FRAME_SCHEMA: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/schemas/foxglove/foxglove.PosesInFrame.json"
));
const FRAME_TRANSFORM_SCHEMA: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/schemas/foxglove/foxglove.FrameTransform.json"
));
const FRAME_TRANSFORMS_SCHEMA: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/schemas/foxglove/foxglove.FrameTransforms.json"
));
const ALIGNMENT_SCHEMA: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/schemas/foxglove/posefix.Alignment.json"
));

/// The JSON Schema text of a schema name (for an MCAP Schema record of encoding `jsonschema`),
/// `None` for a name this codec does not write.
pub fn schema(name: &str) -> Option<&'static str> {
    Some(match name {
        LASER_SCAN => LASER_SCAN_SCHEMA,
        POSE_IN_FRAME => POSE_IN_FRAME_SCHEMA,
        POSES_IN_FRAME => POSES_IN_FRAME_SCHEMA,
        FRAME_TRANSFORM => FRAME_TRANSFORM_SCHEMA,
        FRAME_TRANSFORMS => FRAME_TRANSFORMS_SCHEMA,
        ALIGNMENT => ALIGNMENT_SCHEMA,
        _ => return None,
    })
}

// ---------------------------------------------------------------------------------------------
// Decoding
// ---------------------------------------------------------------------------------------------

/// Decodes a message of any of [`SCHEMA_NAMES`] by its schema name.
pub fn decode(schema_name: &str, bytes: &[u8]) -> Result<Message, DecodeError> {
    Ok(match schema_name {
        LASER_SCAN => Message::LaserScan(decode_laser_scan(bytes)?),
        POSE_IN_FRAME => Message::PoseInFrame(decode_pose_in_frame(bytes)?),
        POSES_IN_FRAME => Message::PosesInFrame(decode_poses_in_frame(bytes)?),
        FRAME_TRANSFORM => Message::FrameTransform(decode_frame_transform(bytes)?),
        FRAME_TRANSFORMS => Message::FrameTransforms(decode_frame_transforms(bytes)?),
        ALIGNMENT => Message::Alignment(decode_alignment(bytes)?),
        other => {
            return Err(DecodeError::new(DecodeErrorKind::UnknownSchema {
                name: other.to_owned(),
            }))
        }
    })
}

/// Every message is first read by a typed reader that streams through the text and builds no
/// `Value` (`fast`), a scan's `ranges` and `intensities` straight into their `Vec<f64>`. Any
/// message it does not take as it is (bare `NaN` tokens, a camelCase field name, a wrong type
/// anywhere) is read again by the general path, which decodes it or names the field at fault:
/// the values are the same either way (`tests::the_fast_path_reads_what_the_general_one_reads`).
pub fn decode_laser_scan(bytes: &[u8]) -> Result<LaserScan, DecodeError> {
    direct::laser_scan(bytes)
        .or_else(|| fast::read(bytes))
        .map_or_else(|| decode_laser_scan_general(bytes), Ok)
}

/// The general reader of a scan: every field through a `Value`, with the errors naming it.
fn decode_laser_scan_general(bytes: &[u8]) -> Result<LaserScan, DecodeError> {
    top(LASER_SCAN, bytes, |o| {
        Ok(LaserScan {
            timestamp: o.timestamp("timestamp")?,
            frame_id: o.string("frame_id")?,
            pose: o.pose("pose")?,
            start_angle: o.f64("start_angle")?,
            end_angle: o.f64("end_angle")?,
            ranges: o.f64_list("ranges")?,
            intensities: o.f64_list("intensities")?,
        })
    })
}

pub fn decode_pose_in_frame(bytes: &[u8]) -> Result<PoseInFrame, DecodeError> {
    direct::pose_in_frame(bytes)
        .or_else(|| fast::read(bytes))
        .map_or_else(|| decode_pose_in_frame_general(bytes), Ok)
}

fn decode_pose_in_frame_general(bytes: &[u8]) -> Result<PoseInFrame, DecodeError> {
    top(POSE_IN_FRAME, bytes, |o| {
        Ok(PoseInFrame {
            timestamp: o.timestamp("timestamp")?,
            frame_id: o.string("frame_id")?,
            pose: o.pose("pose")?,
        })
    })
}

pub fn decode_poses_in_frame(bytes: &[u8]) -> Result<PosesInFrame, DecodeError> {
    fast::read(bytes).map_or_else(|| decode_poses_in_frame_general(bytes), Ok)
}

fn decode_poses_in_frame_general(bytes: &[u8]) -> Result<PosesInFrame, DecodeError> {
    top(POSES_IN_FRAME, bytes, |o| {
        Ok(PosesInFrame {
            timestamp: o.timestamp("timestamp")?,
            frame_id: o.string("frame_id")?,
            poses: o.object_list("poses", |p| p.pose_fields())?,
        })
    })
}

pub fn decode_frame_transform(bytes: &[u8]) -> Result<FrameTransform, DecodeError> {
    fast::read(bytes).map_or_else(|| decode_frame_transform_general(bytes), Ok)
}

fn decode_frame_transform_general(bytes: &[u8]) -> Result<FrameTransform, DecodeError> {
    top(FRAME_TRANSFORM, bytes, |o| o.frame_transform_fields())
}

pub fn decode_frame_transforms(bytes: &[u8]) -> Result<FrameTransforms, DecodeError> {
    fast::read(bytes).map_or_else(|| decode_frame_transforms_general(bytes), Ok)
}

fn decode_frame_transforms_general(bytes: &[u8]) -> Result<FrameTransforms, DecodeError> {
    top(FRAME_TRANSFORMS, bytes, |o| {
        Ok(FrameTransforms {
            transforms: o.object_list("transforms", |t| t.frame_transform_fields())?,
        })
    })
}

pub fn decode_alignment(bytes: &[u8]) -> Result<Alignment, DecodeError> {
    top(ALIGNMENT, bytes, |o| {
        let status = o.u32("status")?;
        let status = u8::try_from(status).map_err(|_| {
            DecodeError::mismatch("an integer in 0..=255", format!("number {status}")).at("status")
        })?;
        Ok(Alignment {
            timestamp: o.timestamp("timestamp")?,
            frame_id: o.string("frame_id")?,
            status,
            detections: o.u32("detections")?,
            pairs: o.u32("pairs")?,
            has_transform: o.bool("has_transform")?,
            scale: o.f64("scale")?,
            cos: o.f64("cos")?,
            sin: o.f64("sin")?,
            tx: o.f64("tx")?,
            ty: o.f64("ty")?,
            residual_rms: o.f64("residual_rms")?,
            inliers: o.u32("inliers")?,
            outliers: o.u32("outliers")?,
            landmarks: int32_list(o, "landmarks")?,
        })
    })
}

/// The int32 elements of an array field (an empty list when it is missing, as in the
/// alignment of a posefix before its `landmarks`).
fn int32_list(o: &Obj<'_>, name: &str) -> Result<Vec<i32>, DecodeError> {
    o.list(name)?
        .iter()
        .enumerate()
        .map(|(i, v)| {
            v.as_i64()
                .and_then(|n| i32::try_from(n).ok())
                .ok_or_else(|| {
                    DecodeError::mismatch("an integer in -2147483648..=2147483647", describe(v))
                        .at_index(i)
                        .at(name)
                })
        })
        .collect()
}

/// The fastest path, of the two messages every log has many of (scans and odometry): a reader
/// of the bytes themselves for the JSON posefix, Foxglove and most writers write: only the
/// schema's snake_case fields, strings without escapes, numbers (correctly rounded, by
/// fast-float2, as serde_json's `float_roundtrip` reads them),
/// `null`, and the strings `"NaN"`, `"Infinity"`, `"-Infinity"` for doubles. Anything else
/// (an unknown field, an escape, a number in a string) is `None`, for the serde reader.
mod direct {
    use super::fast::number_at;
    use super::{LaserScan, Pose, PoseInFrame, Quaternion, Timestamp, Vector3};

    pub(super) fn laser_scan(bytes: &[u8]) -> Option<LaserScan> {
        let mut p = P::new(bytes)?;
        let mut m = LaserScan::default();
        p.object(|p, key| {
            match key {
                b"timestamp" => m.timestamp = p.timestamp()?,
                b"frame_id" => m.frame_id = p.string()?,
                b"pose" => m.pose = p.pose()?,
                b"start_angle" => m.start_angle = p.double(0.0)?,
                b"end_angle" => m.end_angle = p.double(0.0)?,
                b"ranges" => m.ranges = p.doubles()?,
                b"intensities" => m.intensities = p.doubles()?,
                _ => return None,
            }
            Some(())
        })?;
        p.end().then_some(m)
    }

    pub(super) fn pose_in_frame(bytes: &[u8]) -> Option<PoseInFrame> {
        let mut p = P::new(bytes)?;
        let mut m = PoseInFrame::default();
        p.object(|p, key| {
            match key {
                b"timestamp" => m.timestamp = p.timestamp()?,
                b"frame_id" => m.frame_id = p.string()?,
                b"pose" => m.pose = p.pose()?,
                _ => return None,
            }
            Some(())
        })?;
        p.end().then_some(m)
    }

    /// A reader of a message's text (valid UTF-8, so that a token is a `&str` as it is).
    struct P<'a> {
        t: &'a str,
        b: &'a [u8],
        i: usize,
    }

    impl<'a> P<'a> {
        fn new(bytes: &'a [u8]) -> Option<Self> {
            let t = std::str::from_utf8(bytes).ok()?;
            Some(P { t, b: bytes, i: 0 })
        }

        fn ws(&mut self) {
            while matches!(self.b.get(self.i), Some(b' ' | b'\n' | b'\r' | b'\t')) {
                self.i += 1;
            }
        }

        /// The next byte after white space, consumed when it is `c`.
        fn eat(&mut self, c: u8) -> bool {
            self.ws();
            let yes = self.b.get(self.i) == Some(&c);
            self.i += usize::from(yes);
            yes
        }

        /// Nothing but white space is left.
        fn end(&mut self) -> bool {
            self.ws();
            self.i == self.b.len()
        }

        /// `null`, consumed.
        fn null(&mut self) -> bool {
            self.ws();
            let yes = self.b[self.i..].starts_with(b"null");
            self.i += 4 * usize::from(yes);
            yes
        }

        /// An object, `f` reading each member's value after its key.
        fn object(&mut self, mut f: impl FnMut(&mut Self, &'a [u8]) -> Option<()>) -> Option<()> {
            if !self.eat(b'{') {
                return None;
            }
            if self.eat(b'}') {
                return Some(());
            }
            loop {
                let key = self.raw_string()?;
                if !self.eat(b':') {
                    return None;
                }
                f(self, key)?;
                if self.eat(b'}') {
                    return Some(());
                }
                if !self.eat(b',') {
                    return None;
                }
            }
        }

        /// A string's bytes between its quotes: no escapes, no control characters, UTF-8.
        fn raw_string(&mut self) -> Option<&'a [u8]> {
            if !self.eat(b'"') {
                return None;
            }
            let start = self.i;
            loop {
                match *self.b.get(self.i)? {
                    b'"' => break,
                    b'\\' | 0..=0x1f => return None,
                    _ => self.i += 1,
                }
            }
            let s = &self.b[start..self.i];
            self.i += 1;
            Some(s)
        }

        fn string(&mut self) -> Option<String> {
            if self.null() {
                return Some(String::new());
            }
            let len = self.raw_string()?.len();
            // the string's text ends before the closing quote just read
            let (start, end) = (self.i - 1 - len, self.i - 1);
            Some(self.t[start..end].to_owned())
        }

        /// A number token (JSON's grammar), correctly rounded as serde_json reads it; a number
        /// out of range is `None` (serde_json rejects it).
        fn number(&mut self) -> Option<f64> {
            let (x, end) = number_at(self.t, self.i)?;
            self.i = end;
            Some(x)
        }

        /// A double; `null` is `null_is` (0 for a field, NaN in a list).
        fn double(&mut self, null_is: f64) -> Option<f64> {
            self.ws();
            match self.b.get(self.i)? {
                b'n' => self.null().then_some(null_is),
                b'"' => match self.raw_string()? {
                    b"NaN" => Some(f64::NAN),
                    b"Infinity" => Some(f64::INFINITY),
                    b"-Infinity" => Some(f64::NEG_INFINITY),
                    _ => None,
                },
                _ => self.number(),
            }
        }

        fn doubles(&mut self) -> Option<Vec<f64>> {
            if self.null() {
                return Some(Vec::new());
            }
            if !self.eat(b'[') {
                return None;
            }
            let mut out = Vec::with_capacity(512);
            if self.eat(b']') {
                return Some(out);
            }
            loop {
                out.push(self.double(f64::NAN)?);
                // compact text first: the separator right after the number
                let c = match self.b.get(self.i) {
                    Some(b' ' | b'\n' | b'\r' | b'\t') => {
                        self.ws();
                        self.b.get(self.i)
                    }
                    c => c,
                };
                match c {
                    Some(b',') => self.i += 1,
                    Some(b']') => {
                        self.i += 1;
                        return Some(out);
                    }
                    _ => return None,
                }
            }
        }

        /// A `uint32`: an integer token in range (or `null`, 0).
        fn u32(&mut self) -> Option<u32> {
            if self.null() {
                return Some(0);
            }
            self.ws();
            let start = self.i;
            while self.b.get(self.i).is_some_and(u8::is_ascii_digit) {
                self.i += 1;
            }
            let digits = &self.b[start..self.i];
            if digits.is_empty() || (digits.len() > 1 && digits[0] == b'0') {
                return None;
            }
            std::str::from_utf8(digits).ok()?.parse().ok()
        }

        fn timestamp(&mut self) -> Option<Timestamp> {
            let mut t = Timestamp::default();
            if self.null() {
                return Some(t);
            }
            self.object(|p, key| {
                match key {
                    b"sec" => t.sec = p.u32()?,
                    b"nsec" => t.nsec = p.u32()?,
                    _ => return None,
                }
                Some(())
            })?;
            Some(t)
        }

        fn pose(&mut self) -> Option<Pose> {
            let mut pose = Pose::default();
            if self.null() {
                return Some(pose);
            }
            self.object(|p, key| {
                match key {
                    b"position" => {
                        let mut v = Vector3::default();
                        if !p.null() {
                            p.object(|p, key| {
                                match key {
                                    b"x" => v.x = p.double(0.0)?,
                                    b"y" => v.y = p.double(0.0)?,
                                    b"z" => v.z = p.double(0.0)?,
                                    _ => return None,
                                }
                                Some(())
                            })?;
                        }
                        pose.position = v;
                    }
                    b"orientation" => {
                        let mut q = Quaternion::IDENTITY;
                        if !p.null() {
                            // a present rotation keeps its fields' defaults
                            q = Quaternion {
                                x: 0.0,
                                y: 0.0,
                                z: 0.0,
                                w: 0.0,
                            };
                            p.object(|p, key| {
                                match key {
                                    b"x" => q.x = p.double(0.0)?,
                                    b"y" => q.y = p.double(0.0)?,
                                    b"z" => q.z = p.double(0.0)?,
                                    b"w" => q.w = p.double(0.0)?,
                                    _ => return None,
                                }
                                Some(())
                            })?;
                        }
                        pose.orientation = q;
                    }
                    _ => return None,
                }
                Some(())
            })?;
            Some(pose)
        }
    }
}

/// The fast path: typed readers of the messages, each field read as the general path reads
/// it (missing or `null`: the proto3 default; a double a JSON number as serde_json parses it, or
/// the strings `"NaN"`, `"Infinity"`, `"-Infinity"` or a number in a string; `null` in a number
/// list NaN; an integer an integral number or a decimal string; duplicate fields: the last),
/// the fields nobody reads parsed as a `Value` would parse them (so what the general path
/// rejects, this one does too) but kept nowhere. Whatever it does not take, a camelCase field
/// name included (the general path prefers the snake_case one wherever they stand), is `None`
/// and left to the general path, with its errors.
mod fast {
    use super::{
        FrameTransform, FrameTransforms, LaserScan, Pose, PoseInFrame, PosesInFrame, Quaternion,
        Timestamp, Vector3,
    };
    use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
    use std::fmt;
    use std::marker::PhantomData;

    /// A message, or `None` for the general path to read.
    pub(super) fn read<T: Fields>(bytes: &[u8]) -> Option<T> {
        serde_json::from_slice::<Top<T>>(bytes).ok().map(|t| t.0)
    }

    /// The field names the messages read, and the camelCase spellings the fast path leaves to
    /// the general one.
    #[derive(Clone, Copy, PartialEq, Eq)]
    pub(super) enum Key {
        Timestamp,
        FrameId,
        Pose,
        StartAngle,
        EndAngle,
        Ranges,
        Intensities,
        Sec,
        Nsec,
        X,
        Y,
        Z,
        W,
        Position,
        Orientation,
        ParentFrameId,
        ChildFrameId,
        Translation,
        Rotation,
        Transforms,
        Poses,
        Other,
    }

    impl<'de> Deserialize<'de> for Key {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct KeyVisitor;
            impl Visitor<'_> for KeyVisitor {
                type Value = Key;
                fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    f.write_str("a field name")
                }
                fn visit_str<E: de::Error>(self, s: &str) -> Result<Key, E> {
                    Ok(match s {
                        "timestamp" => Key::Timestamp,
                        "frame_id" => Key::FrameId,
                        "pose" => Key::Pose,
                        "start_angle" => Key::StartAngle,
                        "end_angle" => Key::EndAngle,
                        "ranges" => Key::Ranges,
                        "intensities" => Key::Intensities,
                        "sec" => Key::Sec,
                        "nsec" => Key::Nsec,
                        "x" => Key::X,
                        "y" => Key::Y,
                        "z" => Key::Z,
                        "w" => Key::W,
                        "position" => Key::Position,
                        "orientation" => Key::Orientation,
                        "parent_frame_id" => Key::ParentFrameId,
                        "child_frame_id" => Key::ChildFrameId,
                        "translation" => Key::Translation,
                        "rotation" => Key::Rotation,
                        "transforms" => Key::Transforms,
                        "poses" => Key::Poses,
                        "frameId" | "startAngle" | "endAngle" | "parentFrameId"
                        | "childFrameId" | "hasTransform" | "residualRms" => {
                            return Err(E::custom("a camelCase field name"))
                        }
                        _ => Key::Other,
                    })
                }
            }
            d.deserialize_identifier(KeyVisitor)
        }
    }

    /// A JSON object read into `Self`, member by member.
    pub(super) trait Fields: Sized {
        /// The value of a `null` (`None`: not accepted).
        fn null() -> Option<Self>;
        /// The value of an object before its members (each field's default).
        fn empty() -> Self;
        /// Reads the value of the member `key` (skips it when it is not a field of `Self`).
        fn member<'de, A: MapAccess<'de>>(&mut self, key: Key, map: &mut A)
            -> Result<(), A::Error>;
    }

    /// A top-level message: an object, never `null`.
    struct Top<T>(T);

    impl<'de, T: Fields> Deserialize<'de> for Top<T> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            Ok(Top(
                d.deserialize_map(ObjectVisitor::<T>(PhantomData, false))?
            ))
        }
    }

    /// A field of object type, `null` its default.
    struct Field<T>(T);

    impl<'de, T: Fields> Deserialize<'de> for Field<T> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            Ok(Field(
                d.deserialize_any(ObjectVisitor::<T>(PhantomData, true))?,
            ))
        }
    }

    /// An element of a list of objects: an object, never `null`.
    struct Element<T>(T);

    impl<'de, T: Fields> Deserialize<'de> for Element<T> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            Ok(Element(
                d.deserialize_any(ObjectVisitor::<T>(PhantomData, false))?,
            ))
        }
    }

    struct ObjectVisitor<T>(PhantomData<T>, bool);

    impl<'de, T: Fields> Visitor<'de> for ObjectVisitor<T> {
        type Value = T;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("an object")
        }
        fn visit_unit<E: de::Error>(self) -> Result<T, E> {
            match (self.1, T::null()) {
                (true, Some(t)) => Ok(t),
                _ => Err(E::custom("null")),
            }
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<T, A::Error> {
            let mut t = T::empty();
            while let Some(key) = map.next_key::<Key>()? {
                t.member(key, &mut map)?;
            }
            Ok(t)
        }
    }

    /// A list of objects (`null`: none).
    struct Objects<T>(Vec<T>);

    impl<'de, T: Fields> Deserialize<'de> for Objects<T> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V<T>(PhantomData<T>);
            impl<'de, T: Fields> Visitor<'de> for V<T> {
                type Value = Objects<T>;
                fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    f.write_str("an array of objects")
                }
                fn visit_unit<E>(self) -> Result<Objects<T>, E> {
                    Ok(Objects(Vec::new()))
                }
                fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Objects<T>, A::Error> {
                    let mut out = Vec::new();
                    while let Some(Element(t)) = seq.next_element()? {
                        out.push(t);
                    }
                    Ok(Objects(out))
                }
            }
            d.deserialize_any(V(PhantomData))
        }
    }

    /// A value nobody reads: parsed as a `Value` would be (numbers in range, strings valid),
    /// kept nowhere.
    struct Ignored;

    impl<'de> Deserialize<'de> for Ignored {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = Ignored;
                fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    f.write_str("any value")
                }
                fn visit_bool<E>(self, _: bool) -> Result<Ignored, E> {
                    Ok(Ignored)
                }
                fn visit_i64<E>(self, _: i64) -> Result<Ignored, E> {
                    Ok(Ignored)
                }
                fn visit_u64<E>(self, _: u64) -> Result<Ignored, E> {
                    Ok(Ignored)
                }
                fn visit_f64<E>(self, _: f64) -> Result<Ignored, E> {
                    Ok(Ignored)
                }
                fn visit_str<E>(self, _: &str) -> Result<Ignored, E> {
                    Ok(Ignored)
                }
                fn visit_unit<E>(self) -> Result<Ignored, E> {
                    Ok(Ignored)
                }
                fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Ignored, A::Error> {
                    while seq.next_element::<Ignored>()?.is_some() {}
                    Ok(Ignored)
                }
                fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Ignored, A::Error> {
                    while map.next_key::<Ignored>()?.is_some() {
                        map.next_value::<Ignored>()?;
                    }
                    Ok(Ignored)
                }
            }
            d.deserialize_any(V)
        }
    }

    fn skip<'de, A: MapAccess<'de>>(map: &mut A) -> Result<(), A::Error> {
        map.next_value::<Ignored>().map(drop)
    }

    /// A double field (`null`: 0).
    struct F64(f64);

    impl<'de> Deserialize<'de> for F64 {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            Ok(F64(d.deserialize_any(DoubleVisitor(0.0))?))
        }
    }

    /// A double: a JSON number, a non-finite spelling or a number in a string; `null` is the
    /// visitor's value (0 for a field, NaN in a list).
    struct DoubleVisitor(f64);

    impl Visitor<'_> for DoubleVisitor {
        type Value = f64;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("a number")
        }
        fn visit_f64<E>(self, x: f64) -> Result<f64, E> {
            Ok(x)
        }
        fn visit_u64<E>(self, x: u64) -> Result<f64, E> {
            Ok(x as f64)
        }
        fn visit_i64<E>(self, x: i64) -> Result<f64, E> {
            Ok(x as f64)
        }
        fn visit_unit<E>(self) -> Result<f64, E> {
            Ok(self.0)
        }
        fn visit_str<E: de::Error>(self, s: &str) -> Result<f64, E> {
            match s {
                "NaN" => Ok(f64::NAN),
                "Infinity" => Ok(f64::INFINITY),
                "-Infinity" => Ok(f64::NEG_INFINITY),
                _ => serde_json::from_str::<f64>(s).map_err(|_| E::custom("not a number")),
            }
        }
    }

    /// A list of doubles (`null`: none), each read straight into the `Vec`.
    struct Numbers(Vec<f64>);

    impl<'de> Deserialize<'de> for Numbers {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = Numbers;
                fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    f.write_str("an array of numbers")
                }
                fn visit_unit<E>(self) -> Result<Numbers, E> {
                    Ok(Numbers(Vec::new()))
                }
                fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Numbers, A::Error> {
                    let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).max(512));
                    while let Some(Number(x)) = seq.next_element()? {
                        out.push(x);
                    }
                    Ok(Numbers(out))
                }
            }
            d.deserialize_any(V)
        }
    }

    /// An element of a number list (`null`: NaN).
    struct Number(f64);

    impl<'de> Deserialize<'de> for Number {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            Ok(Number(d.deserialize_any(DoubleVisitor(f64::NAN))?))
        }
    }

    /// A `uint32` field (`null`: 0): a JSON integer, an integral number or a decimal string.
    struct U32(u32);

    impl<'de> Deserialize<'de> for U32 {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl Visitor<'_> for V {
                type Value = U32;
                fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    f.write_str("an integer in 0..=4294967295")
                }
                fn visit_u64<E: de::Error>(self, x: u64) -> Result<U32, E> {
                    u32::try_from(x)
                        .map(U32)
                        .map_err(|_| E::custom("out of range"))
                }
                fn visit_f64<E: de::Error>(self, f: f64) -> Result<U32, E> {
                    if f.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&f) {
                        Ok(U32(f as u32))
                    } else {
                        Err(E::custom("not an integer in range"))
                    }
                }
                fn visit_unit<E>(self) -> Result<U32, E> {
                    Ok(U32(0))
                }
                fn visit_str<E: de::Error>(self, s: &str) -> Result<U32, E> {
                    s.parse::<u32>()
                        .map(U32)
                        .map_err(|_| E::custom("not an integer"))
                }
            }
            d.deserialize_any(V)
        }
    }

    /// A string field (`null`: empty).
    struct Str(String);

    impl<'de> Deserialize<'de> for Str {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl Visitor<'_> for V {
                type Value = Str;
                fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    f.write_str("a string")
                }
                fn visit_str<E>(self, s: &str) -> Result<Str, E> {
                    Ok(Str(s.to_owned()))
                }
                fn visit_unit<E>(self) -> Result<Str, E> {
                    Ok(Str(String::new()))
                }
            }
            d.deserialize_any(V)
        }
    }

    fn f64_of<'de, A: MapAccess<'de>>(map: &mut A) -> Result<f64, A::Error> {
        Ok(map.next_value::<F64>()?.0)
    }

    /// A JSON number token as serde_json (`float_roundtrip`) reads it: correctly rounded;
    /// `None` for anything else (`null`, a string, a number out
    /// of range: serde_json's to read, or reject). What the direct reader does with a token.
    #[cfg(test)]
    pub(super) fn number(token: &str) -> Option<f64> {
        match number_at(token, 0) {
            Some((x, end)) if end == token.len() => Some(x),
            _ => None,
        }
    }

    /// The JSON number token that starts at `text[start..]` and its value, correctly rounded
    /// as serde_json (`float_roundtrip`) reads it; `None` when no number token starts there or
    /// its value is out of range.
    ///
    /// The token is read once, its fraction eight bytes at a time. When its digits make an
    /// integer m of at most 19 digits, scaled by 10^t:
    /// - m ≤ 2^53 and |t| ≤ 22: m × 10^t or m / 10^-t in one operation; both factors are exact
    ///   doubles, so the one rounding is the correct one (Clinger's fast path);
    /// - 0 ≤ t ≤ 19: the product m × 10^t is exact in 128 bits, and the conversion of the
    ///   integer to a double is correctly rounded;
    /// - -19 ≤ t < 0: the quotient of m × 2^s by 10^-t, s chosen so that it has 63 or 64
    ///   bits, with its last bit set when there is a remainder, converted and scaled by 2^-s:
    ///   correctly rounded as well, since that bit lies ten bits below the one the conversion
    ///   rounds at.
    ///
    /// Of a scan's ranges (single precision widened: 16 or 17 digits after the point) about
    /// half fit the first, the rest the third. Any other number (more digits, a larger
    /// exponent) goes to fast-float2 (Eisel-Lemire, then big decimals).
    pub(super) fn number_at(text: &str, start: usize) -> Option<(f64, usize)> {
        const POW10: [f64; 23] = [
            1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
            1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
        ];
        const POW10_U64: [u64; 20] = {
            let mut p = [1u64; 20];
            let mut k = 1;
            while k < 20 {
                p[k] = p[k - 1] * 10;
                k += 1;
            }
            p
        };
        let s = text.as_bytes().get(start..)?;
        let negative = s.first() == Some(&b'-');
        let mut i = usize::from(negative);
        // the digits as an integer (wrapping: only used when there are at most 19)
        let mut m = 0u64;
        match s.get(i)? {
            b'0' => {
                i += 1;
                if s.get(i).is_some_and(u8::is_ascii_digit) {
                    return None;
                }
            }
            b'1'..=b'9' => {
                while let Some(&c) = s.get(i).filter(|c| c.is_ascii_digit()) {
                    m = m.wrapping_mul(10).wrapping_add(u64::from(c - b'0'));
                    i += 1;
                }
            }
            _ => return None,
        }
        let mut digits = i - usize::from(negative);
        let mut scale = 0i64;
        if s.get(i) == Some(&b'.') {
            i += 1;
            let first = i;
            // eight bytes at a time: the digits among them up to the first other byte
            while let Some(&b) = s.get(i..i + 8).and_then(|b| <&[u8; 8]>::try_from(b).ok()) {
                let (v, k) = digits8(b);
                m = m.wrapping_mul(POW10_U64[k]).wrapping_add(v);
                i += k;
                if k < 8 {
                    break;
                }
            }
            // the last few bytes of the text
            if s.len() < i + 8 {
                while let Some(&c) = s.get(i).filter(|c| c.is_ascii_digit()) {
                    m = m.wrapping_mul(10).wrapping_add(u64::from(c - b'0'));
                    i += 1;
                }
            }
            if i == first {
                return None;
            }
            digits += i - first;
            scale = -((i - first) as i64);
        }
        if matches!(s.get(i), Some(b'e' | b'E')) {
            i += 1;
            let minus = s.get(i) == Some(&b'-');
            if matches!(s.get(i), Some(b'+' | b'-')) {
                i += 1;
            }
            let first = i;
            let mut exponent = 0i64;
            while let Some(&c) = s.get(i).filter(|c| c.is_ascii_digit()) {
                if exponent < 1 << 20 {
                    exponent = exponent * 10 + i64::from(c - b'0');
                }
                i += 1;
            }
            if i == first {
                return None;
            }
            scale += if minus { -exponent } else { exponent };
        }
        let exact = if digits > 19 {
            None
        } else if m == 0 {
            Some(0.0)
        } else if m <= 1 << 53 && (-22..=22).contains(&scale) {
            let x = m as f64;
            Some(if scale < 0 {
                x / POW10[scale.unsigned_abs() as usize]
            } else {
                x * POW10[scale as usize]
            })
        } else if (0..=19).contains(&scale) {
            // m < 10^19 and 10^t ≤ 10^19: the product is below 2^127
            Some((u128::from(m) * u128::from(POW10_U64[scale as usize])) as f64)
        } else if (-19..0).contains(&scale) {
            let d = POW10_U64[scale.unsigned_abs() as usize];
            // m shifted to its top bit, then by d's bit length less one: the quotient q is in
            // [2^62, 2^64), so it has at least 63 significant bits
            let shift = m.leading_zeros() + 63 - d.leading_zeros();
            let n = u128::from(m) << shift;
            let q = (n / u128::from(d)) as u64;
            let q = q | u64::from(n != u128::from(q) * u128::from(d));
            Some((q as f64) * f64::from_bits(u64::from(1023 - shift) << 52))
        } else {
            None
        };
        let x = match exact {
            Some(x) if negative => -x,
            Some(x) => x,
            None => number_slow(s, i)?,
        };
        x.is_finite().then_some((x, start + i))
    }

    /// The digits at the start of `b` (up to the first byte that is not one): their value and
    /// their count, 0 to 8. Each byte's test is exact up to the first that fails, since no
    /// borrow or carry comes out of a digit's lane; the digits are then moved to the top, with
    /// zeros below them, and added up in pairs, fours and eight (Lemire's SWAR).
    fn digits8(b: [u8; 8]) -> (u64, usize) {
        let v = u64::from_le_bytes(b);
        let d = v.wrapping_sub(0x3030_3030_3030_3030);
        let other = (v.wrapping_add(0x4646_4646_4646_4646) | d) & 0x8080_8080_8080_8080;
        let k = (other.trailing_zeros() / 8) as usize;
        if k == 0 {
            return (0, 0);
        }
        let d = d << (64 - 8 * k);
        let d = d.wrapping_mul(10).wrapping_add(d >> 8);
        let low = (d & 0x0000_00ff_0000_00ff).wrapping_mul(0x000f_4240_0000_0064);
        let high = ((d >> 16) & 0x0000_00ff_0000_00ff).wrapping_mul(0x0000_2710_0000_0001);
        (u64::from((low.wrapping_add(high) >> 32) as u32), k)
    }

    /// A number [`number_at`]'s exact paths do not take (more than 19 digits, a scale beyond
    /// 10^±19): fast-float2 on the token, already checked against JSON's grammar.
    #[cold]
    #[inline(never)]
    fn number_slow(s: &[u8], end: usize) -> Option<f64> {
        let (x, len) = fast_float2::parse_partial::<f64, _>(s).ok()?;
        debug_assert_eq!(len, end);
        Some(x)
    }

    fn u32_of<'de, A: MapAccess<'de>>(map: &mut A) -> Result<u32, A::Error> {
        Ok(map.next_value::<U32>()?.0)
    }

    fn string_of<'de, A: MapAccess<'de>>(map: &mut A) -> Result<String, A::Error> {
        Ok(map.next_value::<Str>()?.0)
    }

    fn field_of<'de, T: Fields, A: MapAccess<'de>>(map: &mut A) -> Result<T, A::Error> {
        Ok(map.next_value::<Field<T>>()?.0)
    }

    fn numbers_of<'de, A: MapAccess<'de>>(map: &mut A) -> Result<Vec<f64>, A::Error> {
        Ok(map.next_value::<Numbers>()?.0)
    }

    fn objects_of<'de, T: Fields, A: MapAccess<'de>>(map: &mut A) -> Result<Vec<T>, A::Error> {
        Ok(map.next_value::<Objects<T>>()?.0)
    }

    /// `impl Fields` for each type: what a `null` is (`None`: an error), the value its members
    /// are read into, and which key is read into which field, by which of the `*_of`
    /// functions; other keys are skipped.
    macro_rules! fields {
        ($($ty:ident {
            null: $null:expr,
            empty: $empty:expr,
            $($key:ident => $field:ident: $read:ident),+ $(,)?
        })+) => {$(
            impl Fields for $ty {
                fn null() -> Option<Self> {
                    $null
                }
                fn empty() -> Self {
                    $empty
                }
                fn member<'de, A: MapAccess<'de>>(
                    &mut self,
                    key: Key,
                    map: &mut A,
                ) -> Result<(), A::Error> {
                    match key {
                        $(Key::$key => self.$field = $read(map)?,)+
                        _ => skip(map)?,
                    }
                    Ok(())
                }
            }
        )+};
    }

    fields! {
        Timestamp {
            null: Some(Self::default()),
            empty: Self::default(),
            Sec => sec: u32_of,
            Nsec => nsec: u32_of,
        }
        Vector3 {
            null: Some(Self::default()),
            empty: Self::default(),
            X => x: f64_of,
            Y => y: f64_of,
            Z => z: f64_of,
        }
        // a missing rotation is the identity; a present one keeps its fields' defaults
        Quaternion {
            null: Some(Self::IDENTITY),
            empty: Self { x: 0.0, y: 0.0, z: 0.0, w: 0.0 },
            X => x: f64_of,
            Y => y: f64_of,
            Z => z: f64_of,
            W => w: f64_of,
        }
        Pose {
            null: Some(Self::default()),
            empty: Self::default(),
            Position => position: field_of,
            Orientation => orientation: field_of,
        }
        LaserScan {
            null: None,
            empty: Self::default(),
            Timestamp => timestamp: field_of,
            FrameId => frame_id: string_of,
            Pose => pose: field_of,
            StartAngle => start_angle: f64_of,
            EndAngle => end_angle: f64_of,
            Ranges => ranges: numbers_of,
            Intensities => intensities: numbers_of,
        }
        PoseInFrame {
            null: None,
            empty: Self::default(),
            Timestamp => timestamp: field_of,
            FrameId => frame_id: string_of,
            Pose => pose: field_of,
        }
        PosesInFrame {
            null: None,
            empty: Self::default(),
            Timestamp => timestamp: field_of,
            FrameId => frame_id: string_of,
            Poses => poses: objects_of,
        }
        FrameTransform {
            null: None,
            empty: Self::default(),
            Timestamp => timestamp: field_of,
            ParentFrameId => parent_frame_id: string_of,
            ChildFrameId => child_frame_id: string_of,
            Translation => translation: field_of,
            Rotation => rotation: field_of,
        }
        FrameTransforms {
            null: None,
            empty: Self::default(),
            Transforms => transforms: objects_of,
        }
    }
}

/// Parses `bytes` as a JSON object and hands it to `f`; every error is prefixed with `name`.
fn top<T>(
    name: &str,
    bytes: &[u8],
    f: impl FnOnce(&Obj<'_>) -> Result<T, DecodeError>,
) -> Result<T, DecodeError> {
    let value = parse(bytes).map_err(|e| e.at(name))?;
    match &value {
        Value::Object(map) => f(&Obj(map)).map_err(|e| e.at(name)),
        other => Err(DecodeError::mismatch("a JSON object", describe(other)).at(name)),
    }
}

fn parse(bytes: &[u8]) -> Result<Value, DecodeError> {
    match serde_json::from_slice(bytes) {
        Ok(v) => Ok(v),
        Err(first) => {
            // Python's json.dumps writes NaN / Infinity / -Infinity bare; quote them and retry.
            if let Some(fixed) = quote_nonfinite_tokens(bytes) {
                if let Ok(v) = serde_json::from_slice(&fixed) {
                    return Ok(v);
                }
            }
            Err(DecodeError::new(DecodeErrorKind::Json {
                line: first.line(),
                column: first.column(),
                message: first.to_string(),
            }))
        }
    }
}

/// Rewrites the bare tokens `NaN`, `Infinity`, `-Infinity` outside strings to the quoted
/// strings; `None` when there were none. Everything else is copied, so invalid JSON stays
/// invalid.
fn quote_nonfinite_tokens(bytes: &[u8]) -> Option<Vec<u8>> {
    const TOKENS: [&[u8]; 3] = [b"-Infinity", b"Infinity", b"NaN"];
    let mut out = Vec::with_capacity(bytes.len() + 16);
    let (mut in_string, mut escaped, mut changed) = (false, false, false);
    let mut i = 0;
    'scan: while i < bytes.len() {
        let b = bytes[i];
        if in_string {
            if escaped {
                escaped = false;
            } else if b == b'\\' {
                escaped = true;
            } else if b == b'"' {
                in_string = false;
            }
        } else if b == b'"' {
            in_string = true;
        } else {
            for token in TOKENS {
                if bytes[i..].starts_with(token) {
                    out.push(b'"');
                    out.extend_from_slice(token);
                    out.push(b'"');
                    i += token.len();
                    changed = true;
                    continue 'scan;
                }
            }
        }
        out.push(b);
        i += 1;
    }
    changed.then_some(out)
}

/// Short description of a JSON value for error messages.
fn describe(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => format!("boolean {b}"),
        Value::Number(n) => format!("number {n}"),
        Value::String(s) => {
            let mut short: String = s.chars().take(40).collect();
            if short.len() < s.len() {
                short.push('…');
            }
            format!("string {short:?}")
        }
        Value::Array(a) => format!("an array of {} elements", a.len()),
        Value::Object(_) => "an object".into(),
    }
}

/// A double from a JSON value (`null` is left to the caller).
fn number(v: &Value) -> Result<f64, DecodeError> {
    match v {
        Value::Number(n) => n
            .as_f64()
            .ok_or_else(|| DecodeError::mismatch("a number", describe(v))),
        Value::String(s) => match s.as_str() {
            "NaN" => Ok(f64::NAN),
            "Infinity" => Ok(f64::INFINITY),
            "-Infinity" => Ok(f64::NEG_INFINITY),
            _ => serde_json::from_str::<f64>(s)
                .map_err(|_| DecodeError::mismatch("a number", describe(v))),
        },
        other => Err(DecodeError::mismatch("a number", describe(other))),
    }
}

/// A JSON object being decoded; field accessors name the field in their errors.
struct Obj<'a>(&'a Map<String, Value>);

impl<'a> Obj<'a> {
    /// The field's value by its snake_case name, or its lowerCamelCase one; `None` when it is
    /// missing or `null`.
    fn get(&self, name: &str) -> Option<&'a Value> {
        let v = match self.0.get(name) {
            Some(v) => Some(v),
            None if name.contains('_') => self.0.get(&camel_case(name)),
            None => None,
        };
        v.filter(|v| !v.is_null())
    }

    fn f64(&self, name: &str) -> Result<f64, DecodeError> {
        match self.get(name) {
            None => Ok(0.0),
            Some(v) => number(v).map_err(|e| e.at(name)),
        }
    }

    fn u32(&self, name: &str) -> Result<u32, DecodeError> {
        const EXPECTED: &str = "an integer in 0..=4294967295";
        let Some(v) = self.get(name) else {
            return Ok(0);
        };
        let found = || DecodeError::mismatch(EXPECTED, describe(v)).at(name);
        match v {
            Value::Number(n) => {
                if let Some(u) = n.as_u64() {
                    u32::try_from(u).map_err(|_| found())
                } else {
                    match n.as_f64() {
                        Some(f) if f.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&f) => {
                            Ok(f as u32)
                        }
                        _ => Err(found()),
                    }
                }
            }
            Value::String(s) => s.parse::<u32>().map_err(|_| found()),
            _ => Err(found()),
        }
    }

    fn bool(&self, name: &str) -> Result<bool, DecodeError> {
        match self.get(name) {
            None => Ok(false),
            Some(Value::Bool(b)) => Ok(*b),
            Some(other) => Err(DecodeError::mismatch("a boolean", describe(other)).at(name)),
        }
    }

    fn string(&self, name: &str) -> Result<String, DecodeError> {
        match self.get(name) {
            None => Ok(String::new()),
            Some(Value::String(s)) => Ok(s.clone()),
            Some(other) => Err(DecodeError::mismatch("a string", describe(other)).at(name)),
        }
    }

    fn object(&self, name: &str) -> Result<Option<Obj<'a>>, DecodeError> {
        match self.get(name) {
            None => Ok(None),
            Some(Value::Object(map)) => Ok(Some(Obj(map))),
            Some(other) => Err(DecodeError::mismatch("an object", describe(other)).at(name)),
        }
    }

    fn list(&self, name: &str) -> Result<&'a [Value], DecodeError> {
        match self.get(name) {
            None => Ok(&[]),
            Some(Value::Array(items)) => Ok(items),
            Some(other) => Err(DecodeError::mismatch("an array", describe(other)).at(name)),
        }
    }

    fn f64_list(&self, name: &str) -> Result<Vec<f64>, DecodeError> {
        self.list(name)?
            .iter()
            .enumerate()
            .map(|(i, v)| match v {
                Value::Null => Ok(f64::NAN),
                v => number(v).map_err(|e| e.at_index(i).at(name)),
            })
            .collect()
    }

    fn object_list<T>(
        &self,
        name: &str,
        f: impl Fn(&Obj<'a>) -> Result<T, DecodeError>,
    ) -> Result<Vec<T>, DecodeError> {
        self.list(name)?
            .iter()
            .enumerate()
            .map(|(i, v)| {
                match v {
                    Value::Object(map) => f(&Obj(map)),
                    other => Err(DecodeError::mismatch("an object", describe(other))),
                }
                .map_err(|e| e.at_index(i).at(name))
            })
            .collect()
    }

    fn timestamp(&self, name: &str) -> Result<Timestamp, DecodeError> {
        let Some(t) = self.object(name)? else {
            return Ok(Timestamp::default());
        };
        Ok(Timestamp {
            sec: t.u32("sec").map_err(|e| e.at(name))?,
            nsec: t.u32("nsec").map_err(|e| e.at(name))?,
        })
    }

    fn vector3(&self, name: &str) -> Result<Vector3, DecodeError> {
        let Some(v) = self.object(name)? else {
            return Ok(Vector3::default());
        };
        v.vector3_fields().map_err(|e| e.at(name))
    }

    fn vector3_fields(&self) -> Result<Vector3, DecodeError> {
        Ok(Vector3 {
            x: self.f64("x")?,
            y: self.f64("y")?,
            z: self.f64("z")?,
        })
    }

    fn quaternion(&self, name: &str) -> Result<Quaternion, DecodeError> {
        let Some(q) = self.object(name)? else {
            return Ok(Quaternion::IDENTITY);
        };
        (|| {
            Ok(Quaternion {
                x: q.f64("x")?,
                y: q.f64("y")?,
                z: q.f64("z")?,
                w: q.f64("w")?,
            })
        })()
        .map_err(|e: DecodeError| e.at(name))
    }

    fn pose(&self, name: &str) -> Result<Pose, DecodeError> {
        let Some(p) = self.object(name)? else {
            return Ok(Pose::default());
        };
        p.pose_fields().map_err(|e| e.at(name))
    }

    fn pose_fields(&self) -> Result<Pose, DecodeError> {
        Ok(Pose {
            position: self.vector3("position")?,
            orientation: self.quaternion("orientation")?,
        })
    }

    fn frame_transform_fields(&self) -> Result<FrameTransform, DecodeError> {
        Ok(FrameTransform {
            timestamp: self.timestamp("timestamp")?,
            parent_frame_id: self.string("parent_frame_id")?,
            child_frame_id: self.string("child_frame_id")?,
            translation: self.vector3("translation")?,
            rotation: self.quaternion("rotation")?,
        })
    }
}

/// `frame_id` → `frameId` (the protobuf JSON mapping's field names).
fn camel_case(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    let mut upper = false;
    for c in name.chars() {
        if c == '_' {
            upper = true;
        } else if upper {
            out.extend(c.to_uppercase());
            upper = false;
        } else {
            out.push(c);
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Encoding
// ---------------------------------------------------------------------------------------------

/// Encodes a [`Message`] of any schema.
pub fn encode(message: &Message) -> Vec<u8> {
    let mut out = Vec::with_capacity(256);
    encode_into(message, &mut out);
    out
}

/// Appends the encoding of a [`Message`] to `out` (the same bytes as [`encode`]).
pub fn encode_into(message: &Message, out: &mut Vec<u8>) {
    let w = &mut Writer(out);
    match message {
        Message::LaserScan(m) => w.laser_scan(m),
        Message::PoseInFrame(m) => w.pose_in_frame(m),
        Message::PosesInFrame(m) => w.poses_in_frame(m),
        Message::FrameTransform(m) => w.frame_transform(m),
        Message::FrameTransforms(m) => w.frame_transforms(m),
        Message::Alignment(m) => w.alignment(m),
    };
}

fn written(f: impl FnOnce(&mut Writer<'_>), capacity: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(capacity);
    f(&mut Writer(&mut out));
    out
}

pub fn encode_laser_scan(m: &LaserScan) -> Vec<u8> {
    let n = m.ranges.len() + m.intensities.len();
    written(
        |w| {
            w.laser_scan(m);
        },
        256 + m.frame_id.len() + 8 * n,
    )
}

pub fn encode_pose_in_frame(m: &PoseInFrame) -> Vec<u8> {
    written(
        |w| {
            w.pose_in_frame(m);
        },
        256,
    )
}

pub fn encode_poses_in_frame(m: &PosesInFrame) -> Vec<u8> {
    written(
        |w| {
            w.poses_in_frame(m);
        },
        128 + 160 * m.poses.len(),
    )
}

pub fn encode_frame_transform(m: &FrameTransform) -> Vec<u8> {
    written(
        |w| {
            w.frame_transform(m);
        },
        256,
    )
}

pub fn encode_frame_transforms(m: &FrameTransforms) -> Vec<u8> {
    written(
        |w| {
            w.frame_transforms(m);
        },
        256 * m.transforms.len().max(1),
    )
}

pub fn encode_alignment(m: &Alignment) -> Vec<u8> {
    written(
        |w| {
            w.alignment(m);
        },
        320,
    )
}

/// A compact JSON writer appending to a buffer: commas between members and elements are
/// placed by `key` / `list`. Numbers are written by serde_json's own formatter (the bytes
/// `serde_json::to_vec` writes for them).
pub(super) struct Writer<'a>(pub(super) &'a mut Vec<u8>);

impl Writer<'_> {
    pub(super) fn raw(&mut self, s: &str) -> &mut Self {
        self.0.extend_from_slice(s.as_bytes());
        self
    }

    pub(super) fn object(&mut self, f: impl FnOnce(&mut Self)) -> &mut Self {
        self.0.push(b'{');
        f(self);
        self.0.push(b'}');
        self
    }

    /// Starts a member: a comma unless it is the object's first, then `"name":` (`name` is
    /// one of the schemas' field names: nothing in it to escape).
    pub(super) fn key(&mut self, name: &str) -> &mut Self {
        debug_assert!(!needs_escape(name), "{name}");
        if self.0.last() != Some(&b'{') {
            self.0.push(b',');
        }
        self.0.push(b'"');
        self.0.extend_from_slice(name.as_bytes());
        self.0.extend_from_slice(b"\":");
        self
    }

    pub(super) fn list<T>(&mut self, items: &[T], mut f: impl FnMut(&mut Self, &T)) -> &mut Self {
        self.0.push(b'[');
        for (i, item) in items.iter().enumerate() {
            if i > 0 {
                self.0.push(b',');
            }
            f(self, item);
        }
        self.0.push(b']');
        self
    }

    fn string(&mut self, s: &str) -> &mut Self {
        if !needs_escape(s) {
            self.0.push(b'"');
            self.0.extend_from_slice(s.as_bytes());
            self.0.push(b'"');
            return self;
        }
        self.0.push(b'"');
        for c in s.chars() {
            match c {
                '"' => self.raw("\\\""),
                '\\' => self.raw("\\\\"),
                '\n' => self.raw("\\n"),
                '\r' => self.raw("\\r"),
                '\t' => self.raw("\\t"),
                c if (c as u32) < 0x20 => self.raw(&format!("\\u{:04x}", c as u32)),
                c => {
                    let mut buf = [0u8; 4];
                    self.raw(c.encode_utf8(&mut buf))
                }
            };
        }
        self.0.push(b'"');
        self
    }

    /// A string as serde_json writes it (its escapes: `\b` and `\f` too).
    pub(super) fn serde_string(&mut self, s: &str) -> &mut Self {
        if needs_escape(s) {
            serde_json::to_writer(&mut *self.0, s).expect("writing to a Vec");
        } else {
            self.0.push(b'"');
            self.0.extend_from_slice(s.as_bytes());
            self.0.push(b'"');
        }
        self
    }

    /// A finite double: the shortest text that reads back to the same value, as serde_json
    /// writes it.
    fn finite(&mut self, x: f64) -> &mut Self {
        use serde_json::ser::Formatter as _;
        serde_json::ser::CompactFormatter
            .write_f64(&mut *self.0, x)
            .expect("writing to a Vec");
        self
    }

    /// A double; non-finite values as the strings `"NaN"`, `"Infinity"`, `"-Infinity"`.
    fn number(&mut self, x: f64) -> &mut Self {
        if x.is_finite() {
            self.finite(x)
        } else if x.is_nan() {
            self.raw("\"NaN\"")
        } else if x > 0.0 {
            self.raw("\"Infinity\"")
        } else {
            self.raw("\"-Infinity\"")
        }
    }

    /// A double as serde_json writes it: non-finite values as `null`.
    pub(super) fn number_or_null(&mut self, x: f64) -> &mut Self {
        if x.is_finite() {
            self.finite(x)
        } else {
            self.raw("null")
        }
    }

    fn numbers(&mut self, xs: &[f64]) -> &mut Self {
        self.list(xs, |w, &x| {
            w.number(x);
        })
    }

    pub(super) fn integer(&mut self, n: u64) -> &mut Self {
        use serde_json::ser::Formatter as _;
        serde_json::ser::CompactFormatter
            .write_u64(&mut *self.0, n)
            .expect("writing to a Vec");
        self
    }

    pub(super) fn signed(&mut self, n: i64) -> &mut Self {
        use serde_json::ser::Formatter as _;
        serde_json::ser::CompactFormatter
            .write_i64(&mut *self.0, n)
            .expect("writing to a Vec");
        self
    }

    pub(super) fn boolean(&mut self, b: bool) -> &mut Self {
        self.raw(if b { "true" } else { "false" })
    }

    fn timestamp(&mut self, t: Timestamp) -> &mut Self {
        self.object(|w| {
            w.key("sec").integer(u64::from(t.sec));
            w.key("nsec").integer(u64::from(t.nsec));
        })
    }

    fn vector3(&mut self, v: &Vector3) -> &mut Self {
        self.object(|w| {
            w.key("x").number(v.x);
            w.key("y").number(v.y);
            w.key("z").number(v.z);
        })
    }

    fn quaternion(&mut self, q: &Quaternion) -> &mut Self {
        self.object(|w| {
            w.key("x").number(q.x);
            w.key("y").number(q.y);
            w.key("z").number(q.z);
            w.key("w").number(q.w);
        })
    }

    fn pose(&mut self, p: &Pose) -> &mut Self {
        self.object(|w| {
            w.key("position").vector3(&p.position);
            w.key("orientation").quaternion(&p.orientation);
        })
    }

    fn laser_scan(&mut self, m: &LaserScan) -> &mut Self {
        self.object(|w| {
            w.key("timestamp").timestamp(m.timestamp);
            w.key("frame_id").string(&m.frame_id);
            w.key("pose").pose(&m.pose);
            w.key("start_angle").number(m.start_angle);
            w.key("end_angle").number(m.end_angle);
            w.key("ranges").numbers(&m.ranges);
            w.key("intensities").numbers(&m.intensities);
        })
    }

    fn pose_in_frame(&mut self, m: &PoseInFrame) -> &mut Self {
        self.object(|w| {
            w.key("timestamp").timestamp(m.timestamp);
            w.key("frame_id").string(&m.frame_id);
            w.key("pose").pose(&m.pose);
        })
    }

    fn poses_in_frame(&mut self, m: &PosesInFrame) -> &mut Self {
        self.object(|w| {
            w.key("timestamp").timestamp(m.timestamp);
            w.key("frame_id").string(&m.frame_id);
            w.key("poses").list(&m.poses, |w, p| {
                w.pose(p);
            });
        })
    }

    fn frame_transform(&mut self, t: &FrameTransform) -> &mut Self {
        self.object(|w| {
            w.key("timestamp").timestamp(t.timestamp);
            w.key("parent_frame_id").string(&t.parent_frame_id);
            w.key("child_frame_id").string(&t.child_frame_id);
            w.key("translation").vector3(&t.translation);
            w.key("rotation").quaternion(&t.rotation);
        })
    }

    fn frame_transforms(&mut self, m: &FrameTransforms) -> &mut Self {
        self.object(|w| {
            w.key("transforms").list(&m.transforms, |w, t| {
                w.frame_transform(t);
            });
        })
    }

    fn alignment(&mut self, m: &Alignment) -> &mut Self {
        self.object(|w| {
            w.key("timestamp").timestamp(m.timestamp);
            w.key("frame_id").string(&m.frame_id);
            w.key("status").integer(u64::from(m.status));
            w.key("detections").integer(u64::from(m.detections));
            w.key("pairs").integer(u64::from(m.pairs));
            w.key("has_transform").boolean(m.has_transform);
            w.key("scale").number(m.scale);
            w.key("cos").number(m.cos);
            w.key("sin").number(m.sin);
            w.key("tx").number(m.tx);
            w.key("ty").number(m.ty);
            w.key("residual_rms").number(m.residual_rms);
            w.key("inliers").integer(u64::from(m.inliers));
            w.key("outliers").integer(u64::from(m.outliers));
            w.key("landmarks").list(&m.landmarks, |w, &l| {
                w.signed(i64::from(l));
            });
        })
    }
}

/// Whether a string has a character JSON escapes (a quote, a backslash, a control character).
fn needs_escape(s: &str) -> bool {
    s.bytes().any(|b| b < 0x20 || b == b'"' || b == b'\\')
}

#[cfg(test)]
mod tests {
    use super::super::samples;
    use super::*;

    fn bits(xs: &[f64]) -> Vec<u64> {
        xs.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn the_fast_path_reads_what_the_general_one_reads() {
        let same = |text: &[u8]| {
            let what = String::from_utf8_lossy(text).into_owned();
            if let Some(a) = direct::laser_scan(text) {
                let b = decode_laser_scan_general(text)
                    .unwrap_or_else(|e| panic!("{what}: direct {a:?}, general {e}"));
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}");
            }
            match (decode_laser_scan(text), decode_laser_scan_general(text)) {
                (Ok(a), Ok(b)) => {
                    assert_eq!(bits(&a.ranges), bits(&b.ranges), "{what}");
                    assert_eq!(bits(&a.intensities), bits(&b.intensities), "{what}");
                    let (mut a, mut b) = (a, b);
                    (a.ranges, a.intensities, b.ranges, b.intensities) =
                        (vec![], vec![], vec![], vec![]);
                    // NaN is not equal to itself: the fields as printed
                    assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}");
                }
                (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "{what}"),
                (a, b) => panic!("{what}: fast {a:?}, general {b:?}"),
            }
        };
        // what posefix and Foxglove write, with every kind of double
        let mut scan = LaserScan {
            timestamp: Timestamp {
                sec: 1_700_000_000,
                nsec: 13_000_000,
            },
            frame_id: "laser".into(),
            start_angle: -3.1,
            end_angle: 3.1,
            ..LaserScan::default()
        };
        scan.ranges = vec![
            1.0,
            2.5,
            f64::INFINITY,
            f64::NAN,
            -0.0,
            5e-324,
            1e308,
            0.1 + 0.2,
        ];
        scan.ranges
            .extend((0..400).map(|i| (i as f32 * 0.013_7) as f64));
        scan.intensities = vec![100.0, 0.0];
        let text = encode_laser_scan(&scan);
        same(&text);
        assert!(fast::read::<LaserScan>(&text).is_some());
        assert!(direct::laser_scan(&text).is_some());
        assert_eq!(
            bits(&decode_laser_scan(&text).unwrap().ranges),
            bits(&scan.ranges)
        );
        for text in [
            &br#"{"ranges": [1, 2.5, -3, 18446744073709551615, -9223372036854775809, 1e400]}"#[..],
            br#"{"ranges": null, "intensities": [null, "NaN", "-Infinity", "2.5", " 3"]}"#,
            br#"{"startAngle": "-1.5", "frameId": "x", "ranges": ["Infinity"], "ranges": [7]}"#,
            br#"{"ranges": [Infinity, NaN, -Infinity, 1.0], "end_angle": NaN}"#,
            br#"{"ranges": [1, "x", 3]}"#,
            br#"{"ranges": [[1]]}"#,
            br#"{"ranges": 5}"#,
            br#"{"ranges": [1, 2], "timestamp": 3}"#,
            br#"{"ranges": [1, 2], "pose": {"position": {"x": "a"}}}"#,
            br#"{"message_id": 4, "lineage": {"a": [1, 2]}, "ranges": [0.5]}"#,
            br#"{"message_id": 1e400, "ranges": [0.5]}"#,
            br#"{"lineage": {"a": "\ud800"}, "ranges": [0.5]}"#,
            br#"{"ranges": [0.5], "pose": null, "timestamp": null, "frame_id": null}"#,
            br#"{"pose": {"orientation": {}}, "frame_id": "a", "frame_id": "b"}"#,
            br#"{"frameId": "camel", "frame_id": "snake"}"#,
            br#"{"timestamp": {"sec": 3.0, "nsec": "7"}}"#,
            br#"{"timestamp": {"sec": -1}}"#,
            br#"{"timestamp": {"sec": 1.5}}"#,
            br#"{"timestamp": {"sec": 4294967296}}"#,
            br#"null"#,
            br#"{"ranges": [0.5]} x"#,
            br#"[1, 2]"#,
            br#"{"ranges": [1, 2"#,
            b"",
        ] {
            same(text);
        }
    }

    /// The fast path's number reader gives serde_json's (float_roundtrip) bits wherever it
    /// reads a number, and reads every number posefix and Foxglove write.
    #[test]
    fn numbers_read_as_serde_json_reads_them() {
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut tokens: Vec<String> = [
            "0",
            "-0",
            "0.0",
            "-0.0",
            "0e0",
            "1E+2",
            "1e-2",
            "-1.5e-7",
            "18446744073709551615",
            "18446744073709551616",
            "-9223372036854775808",
            "-9223372036854775809",
            "123456789012345678901234567890",
            "1e308",
            "1.7976931348623157e308",
            "1.7976931348623158e308",
            "1.7976931348623159e308",
            "1e309",
            "1e400",
            "-1e400",
            "4.9e-324",
            "2.4703282292062327e-324",
            "2.4703282292062328e-324",
            "1e-400",
            "2.2250738585072011e-308",
            "2.2250738585072012e-308",
            "9007199254740993",
            // the edges of the exact fast path: 2^53, 10^±22, 19 digits
            "9007199254740992",
            "-9007199254740992e-22",
            "9007199254740992e22",
            "1e22",
            "1e23",
            "1e-22",
            "1e-23",
            "0.0000000000000000000001234",
            "1234567890123456789",
            "12345678901234567890",
            "1.234567890123456789e3",
            "0.1",
            "0.30000000000000004",
            // 17-digit mantissas above 2^53 (single precision widened, as a scan's ranges are)
            "0.30000001192092896",
            "1.2345677614212036",
            "29.999998092651367",
            "9.999999747378752e-5",
            "-3.4028234663852886e38",
            "1.401298464324817e-45",
            "9007199254740993e-5",
            "90071992547409930e-30",
            "12345678901234567e22",
            "12345678901234567e23",
            "1234567890123456789e19",
            // halfway between two doubles, exactly and by one digit beyond 19
            "9007199254740995",
            "1.00000000000000011102230246251565404236316680908203125",
            "1.00000000000000011102230246251565404236316680908203124",
            "1.00000000000000011102230246251565404236316680908203126",
            "0.1000000000000000055511151231257827021181583404541015625",
            // 19 and more digits: the mantissa overflows u64
            "9999999999999999999",
            "99999999999999999999",
            "18446744073709551616e-10",
            "1844674407370955161600000000000000000000001e-30",
            "0.000000000000000000000000000000000000000000000000000000001",
            "100000000000000000000000",
            "1000000000000000000000000000000e-30",
            // exponents at the edges of the range and of an i32
            "4.9406564584124654e-324",
            "5e-324",
            "1e-324",
            "3e-324",
            "2.2250738585072014e-308",
            "2.2250738585072009e-308",
            "1e-307",
            "1e-323",
            "8.98846567431158e307",
            "1.7976931348623157e+308",
            "17976931348623157e292",
            "0e400",
            "0e-400",
            "0.0e2147483648",
            "1e2147483647",
            "1e2147483648",
            "1e-2147483648",
            "1e-2147483649",
            "1e99999999999999999999",
            "1e-99999999999999999999",
            // negative zero however it is written
            "-0e5",
            "-0.00000",
            "-0e-400",
            "-0.0e99999",
            "01",
            "1.",
            ".5",
            "+1",
            "1e",
            "--1",
            "1.e5",
            "inf",
            "NaN",
            "nan",
            "",
            "-",
            "1_0",
            "0x10",
            " 1",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for _ in 0..30_000 {
            let r = next();
            let f = f64::from_bits(r);
            if f.is_finite() {
                tokens.push(serde_json::to_string(&f).unwrap());
            }
            let g = f64::from(f32::from_bits(r as u32));
            if g.is_finite() {
                tokens.push(serde_json::to_string(&g).unwrap());
            }
            // digits with a point and an exponent anywhere: the hard cases of rounding
            let n = 1 + (r >> 40) as usize % 30;
            let mut t: String = (0..n)
                .map(|k| char::from(b'0' + ((r >> (k % 40)) % 10) as u8))
                .collect();
            if t.len() > 1 && t.starts_with('0') {
                t.replace_range(0..1, "5");
            }
            if r & 1 == 1 && n > 1 {
                t.insert((r >> 8) as usize % (n - 1) + 1, '.');
            }
            if r & 2 == 2 {
                t.push_str(&format!("e{}", (r >> 16) as i64 % 340 - 10 - n as i64));
            }
            if r & 4 == 4 {
                t.insert(0, '-');
            }
            tokens.push(t);
        }
        // 15 to 19 digits, scaled by 10^-25 to 10^25: each exact path and its edges
        for _ in 0..20_000 {
            let r = next();
            let n = 15 + (r >> 60) as usize % 5;
            let m = next() % 10u64.pow(n as u32);
            let mut t = format!("{m:0n$}");
            t.replace_range(0..1, &char::from(b'1' + (r % 9) as u8).to_string());
            let scale = (r >> 8) as i64 % 51 - 25;
            if r & 16 == 16 {
                t.insert((r >> 20) as usize % (n - 1) + 1, '.');
                let after = t.len() - t.find('.').unwrap() - 1;
                t.push_str(&format!("e{}", scale + after as i64));
            } else {
                t.push_str(&format!("e{scale}"));
            }
            if r & 32 == 32 {
                t.insert(0, '-');
            }
            tokens.push(t);
        }
        let mut read = 0;
        for t in &tokens {
            let theirs = serde_json::from_str::<f64>(t);
            if let Some(x) = fast::number(t) {
                let y = theirs.unwrap_or_else(|e| panic!("{t}: ours {x:e}, serde_json {e}"));
                assert_eq!(
                    x.to_bits(),
                    y.to_bits(),
                    "{t}: ours {x:e}, serde_json {y:e}"
                );
                // and the standard library's parser, the one this reader used before
                let z: f64 = t.parse().unwrap();
                assert_eq!(x.to_bits(), z.to_bits(), "{t}: ours {x:e}, std {z:e}");
                read += 1;
            } else if let Ok(y) = theirs {
                // every token serde_json reads is read (`" 1"` is not a token, its space is)
                assert!(t.starts_with(' '), "{t}: serde_json {y:e}, ours none");
            }
        }
        assert!(read > 100_000, "{read}");
        // every finite double as serde_json writes it is read
        for x in [0.0, -0.0, 5e-324, f64::MAX, 0.1 + 0.2, 1.2345677614212036] {
            assert_eq!(fast::number(&serde_json::to_string(&x).unwrap()), Some(x));
        }
        // lists
        for (text, expected) in [
            ("[]", Some(vec![])),
            (
                " [ 1 , 2.5,null ,-0.0] ",
                Some(vec![1.0, 2.5, f64::NAN, -0.0]),
            ),
            ("[1,]", None),
            ("[1 2]", None),
            ("[\"NaN\"]", Some(vec![f64::NAN])),
            ("[\"1\"]", None),
            ("[1e400]", None),
            ("[nul]", None),
            ("[nullx]", None),
            ("null", Some(vec![])),
            ("[[1]]", None),
        ] {
            let got =
                direct::laser_scan(format!("{{\"ranges\": {text}}}").as_bytes()).map(|s| s.ranges);
            let bits = |v: &Option<Vec<f64>>| {
                v.as_ref()
                    .map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            };
            assert_eq!(bits(&got), bits(&expected), "{text}");
        }
    }

    /// Wherever the fast path takes a message, it reads what the general one reads.
    #[test]
    fn the_fast_path_of_every_type_agrees_with_the_general_one() {
        fn agree<T: std::fmt::Debug + fast::Fields>(
            text: &[u8],
            general: fn(&[u8]) -> Result<T, DecodeError>,
        ) -> bool {
            let what = String::from_utf8_lossy(text).into_owned();
            match fast::read::<T>(text) {
                // NaN is not equal to itself: the values as printed
                Some(a) => {
                    let b =
                        general(text).unwrap_or_else(|e| panic!("{what}: fast {a:?}, general {e}"));
                    assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}");
                    true
                }
                None => false,
            }
        }
        let ours = [
            encode_pose_in_frame(&samples::pose_in_frame()),
            encode_poses_in_frame(&samples::poses_in_frame()),
            encode_frame_transform(&samples::frame_transform()),
            encode_frame_transforms(&samples::frame_transforms()),
        ];
        // posefix's own messages all take the fast path
        assert!(agree(&ours[0], decode_pose_in_frame_general));
        assert!(agree(&ours[1], decode_poses_in_frame_general));
        assert!(agree(&ours[2], decode_frame_transform_general));
        assert!(agree(&ours[3], decode_frame_transforms_general));
        let texts: &[&[u8]] = &[
            &ours[0],
            &ours[1],
            &ours[2],
            &ours[3],
            b"{}",
            b"null",
            b"[]",
            br#"{"pose": null, "frame_id": null, "timestamp": null}"#,
            br#"{"pose": {"position": null, "orientation": null}}"#,
            br#"{"pose": {"position": {}, "orientation": {}}}"#,
            br#"{"pose": {"orientation": {"w": "NaN", "x": "1e3", "y": 2, "z": null}}}"#,
            br#"{"pose": {"orientation": {"w": 1}}, "pose": {"position": {"x": 1}}}"#,
            br#"{"frame_id": "a\u0041\n", "frameId": "b"}"#,
            br#"{"frameId": "b"}"#,
            br#"{"timestamp": {"sec": "12", "nsec": 3.0, "extra": [1, {"a": null}]}}"#,
            br#"{"timestamp": {"sec": 1e400}}"#,
            br#"{"timestamp": {"sec": 1}, "x": 1e400}"#,
            br#"{"timestamp": {"sec": -0}}"#,
            br#"{"timestamp": {"sec": 1}, "timestamp": {"nsec": 2}}"#,
            br#"{"timestamp": []}"#,
            br#"{"frame_id": 5}"#,
            br#"{"pose": {"position": {"x": true}}}"#,
            br#"{"pose": {"position": {"x": NaN}}}"#,
            br#"{"poses": null}"#,
            br#"{"poses": [{}, {"position": {"y": -2.5}}]}"#,
            br#"{"poses": [null]}"#,
            br#"{"poses": [1]}"#,
            br#"{"poses": {}}"#,
            br#"{"transforms": null}"#,
            br#"{"transforms": [{}, {"rotation": null, "translation": {"z": 1}}]}"#,
            br#"{"transforms": [{"parentFrameId": "a"}]}"#,
            br#"{"transforms": [{"rotation": {"x": "a"}}]}"#,
            br#"{"parent_frame_id": "p", "child_frame_id": "c", "rotation": {"z": 1}}"#,
            br#"{"parent_frame_id": null, "child_frame_id": ["c"]}"#,
            br#"{"translation": {"x": 18446744073709551615, "y": -9223372036854775809}}"#,
            br#" { "timestamp" : { "sec" : 0 , "nsec" : 4294967295 } , "frame_id" : "x y" } "#,
            br#"{"timestamp": {"sec": 4294967296}}"#,
            br#"{"timestamp": {"sec": 01}}"#,
            br#"{"timestamp": {"sec": 1,}}"#,
            br#"{"timestamp": {"sec": 1}"#,
            br#"{"timestamp": {"sec": 1}}}"#,
            br#"{"timestamp": {"sec": 1}} {}"#,
            br#"{"frame_id": "a"b"}"#,
            b"{\"frame_id\": \"a\tb\"}",
            b"{\"frame_id\": \"\xff\"}",
            br#"{"pose": {"position": {"x": "Infinity", "y": "-Infinity", "z": "NaN"}}}"#,
            br#"{"pose": {"position": {"x": "1"}}}"#,
            br#"{"pose": {"position": {"x": 1e400}}}"#,
            br#"{"pose": {"position": {"x": -0}, "orientation": {"w": 1.0e0}}}"#,
            br#"{"pose": {"position": {"x": 1x}}}"#,
            br#"{"pose": {"position": {"x": nul}}}"#,
            br#"{"ranges": [1, null, "NaN", "Infinity", 2e-3, -0], "intensities": null}"#,
            br#"{"ranges": [1, "1"]}"#,
            br#"{"ranges": [1 2]}"#,
            br#"{"ranges": [1,]}"#,
            br#"{"ranges": [], "start_angle": -3.14, "end_angle": "NaN"}"#,
            br#"{,}"#,
            br#"{"a" 1}"#,
        ];
        let direct_agrees = |text: &[u8]| {
            let what = String::from_utf8_lossy(text).into_owned();
            let mut took = false;
            if let Some(a) = direct::pose_in_frame(text) {
                let b = decode_pose_in_frame_general(text)
                    .unwrap_or_else(|e| panic!("{what}: direct {a:?}, general {e}"));
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}");
                took = true;
            }
            if let Some(a) = direct::laser_scan(text) {
                let b = decode_laser_scan_general(text)
                    .unwrap_or_else(|e| panic!("{what}: direct {a:?}, general {e}"));
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}");
            }
            took
        };
        assert!(direct_agrees(&ours[0]));
        for text in texts {
            direct_agrees(text);
            agree(text, decode_pose_in_frame_general);
            agree(text, decode_poses_in_frame_general);
            agree(text, decode_frame_transform_general);
            agree(text, decode_frame_transforms_general);
            agree(text, decode_laser_scan_general);
        }
    }

    #[test]
    fn numbers_are_written_as_serde_json_writes_them() {
        // the bytes the writer wrote before it used serde_json's formatter itself
        let old = |x: f64| match serde_json::Number::from_f64(x) {
            Some(n) => n.to_string(),
            None if x.is_nan() => "\"NaN\"".into(),
            None if x > 0.0 => "\"Infinity\"".into(),
            None => "\"-Infinity\"".into(),
        };
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut xs = vec![
            0.0,
            -0.0,
            1.0,
            0.1 + 0.2,
            5e-324,
            f64::MAX,
            f64::MIN_POSITIVE,
            1e21,
            1e-7,
            123456789.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for _ in 0..20_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            xs.push(f64::from_bits(state));
            xs.push(f64::from(f32::from_bits(state as u32)));
            xs.push((state % 100_000) as f64 / 1000.0);
        }
        for x in xs {
            let mut out = Vec::new();
            Writer(&mut out).number(x);
            assert_eq!(String::from_utf8(out).unwrap(), old(x), "{x:e}");
        }
        for n in [0, 1, 9, 10, u64::from(u32::MAX), u64::MAX] {
            let mut out = Vec::new();
            Writer(&mut out).integer(n);
            assert_eq!(String::from_utf8(out).unwrap(), n.to_string());
        }
    }

    #[test]
    fn strings_are_escaped_as_before() {
        for s in [
            "",
            "map",
            "a \"b\" \\ c\n\r\t\u{1}\u{8}\u{c}\u{1f} é ✓ \u{7f}",
        ] {
            let mut out = Vec::new();
            Writer(&mut out).string(s);
            let mut expected = String::from("\"");
            for c in s.chars() {
                match c {
                    '"' => expected.push_str("\\\""),
                    '\\' => expected.push_str("\\\\"),
                    '\n' => expected.push_str("\\n"),
                    '\r' => expected.push_str("\\r"),
                    '\t' => expected.push_str("\\t"),
                    c if (c as u32) < 0x20 => expected.push_str(&format!("\\u{:04x}", c as u32)),
                    c => expected.push(c),
                }
            }
            expected.push('"');
            assert_eq!(String::from_utf8(out).unwrap(), expected);
            let mut out = Vec::new();
            Writer(&mut out).serde_string(s);
            assert_eq!(out, serde_json::to_vec(s).unwrap());
        }
    }

    #[test]
    fn round_trips_every_type() {
        let m = samples::laser_scan();
        assert_eq!(decode_laser_scan(&encode_laser_scan(&m)).unwrap(), m);
        let m = samples::pose_in_frame();
        assert_eq!(decode_pose_in_frame(&encode_pose_in_frame(&m)).unwrap(), m);
        let m = samples::poses_in_frame();
        assert_eq!(
            decode_poses_in_frame(&encode_poses_in_frame(&m)).unwrap(),
            m
        );
        let m = samples::frame_transform();
        assert_eq!(
            decode_frame_transform(&encode_frame_transform(&m)).unwrap(),
            m
        );
        let m = samples::frame_transforms();
        assert_eq!(
            decode_frame_transforms(&encode_frame_transforms(&m)).unwrap(),
            m
        );
        let m = samples::alignment();
        assert_eq!(decode_alignment(&encode_alignment(&m)).unwrap(), m);
        // and the defaults
        assert_eq!(
            decode_laser_scan(&encode_laser_scan(&LaserScan::default())).unwrap(),
            LaserScan::default()
        );
        assert_eq!(
            decode_alignment(&encode_alignment(&Alignment::default())).unwrap(),
            Alignment::default()
        );
    }

    #[test]
    fn generic_decode_and_encode() {
        let m = Message::FrameTransforms(samples::frame_transforms());
        let bytes = encode(&m);
        assert_eq!(decode(m.schema_name(), &bytes).unwrap(), m);
        let e = decode("foxglove.Nope", &bytes).unwrap_err();
        assert!(
            matches!(e.kind, DecodeErrorKind::UnknownSchema { .. }),
            "{e}"
        );
    }

    #[test]
    fn output_is_compact_json_in_schema_order() {
        let m = PoseInFrame {
            timestamp: Timestamp { sec: 5, nsec: 7 },
            frame_id: "map".into(),
            pose: Pose::default(),
        };
        assert_eq!(
            String::from_utf8(encode_pose_in_frame(&m)).unwrap(),
            r#"{"timestamp":{"sec":5,"nsec":7},"frame_id":"map","pose":{"position":{"x":0.0,"y":0.0,"z":0.0},"orientation":{"x":0.0,"y":0.0,"z":0.0,"w":1.0}}}"#
        );
        // every encoding parses as standard JSON
        for bytes in [
            encode_laser_scan(&samples::laser_scan()),
            encode_frame_transforms(&samples::frame_transforms()),
            encode_alignment(&samples::alignment()),
        ] {
            serde_json::from_slice::<Value>(&bytes).unwrap();
        }
    }

    #[test]
    fn non_finite_values_round_trip() {
        let mut m = samples::laser_scan();
        m.ranges = vec![f64::INFINITY, f64::NAN, f64::NEG_INFINITY, -0.0, 5e-324];
        m.start_angle = f64::NAN;
        let bytes = encode_laser_scan(&m);
        let back = decode_laser_scan(&bytes).unwrap();
        assert_eq!(
            bits(&back.ranges),
            bits(&[f64::INFINITY, f64::NAN, f64::NEG_INFINITY, -0.0, 5e-324])
        );
        assert!(back.start_angle.is_nan());
    }

    #[test]
    fn decodes_foxglove_style_json() {
        // As the Foxglove SDKs and hand-rolled Python writers produce it: pretty-printed,
        // integers for doubles, extra fields of newer schema versions.
        let text = r#"{
          "timestamp": {"sec": 1690000000, "nsec": 250000000},
          "frame_id": "/laser",
          "pose": {"position": {"x": 0.1, "y": 0, "z": 0},
                   "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
          "start_angle": -2.5,
          "end_angle": 2.5,
          "ranges": [1, 2.5, 3],
          "intensities": [],
          "message_id": "0190a4c2",
          "lineage": {"inputs": [], "processing_node": "x"}
        }"#;
        let m = decode_laser_scan(text.as_bytes()).unwrap();
        assert_eq!(m.timestamp.to_nanos(), 1_690_000_000_250_000_000);
        assert_eq!(m.frame_id, "/laser");
        assert_eq!(m.pose.position.x, 0.1);
        assert_eq!(m.pose.orientation, Quaternion::IDENTITY);
        assert_eq!(m.start_angle, -2.5);
        assert_eq!(m.ranges, vec![1.0, 2.5, 3.0]);
        assert!(m.intensities.is_empty());

        let text = r#"{"transforms": [
            {"timestamp": {"sec": 3, "nsec": 0}, "parent_frame_id": "odom",
             "child_frame_id": "base_link", "translation": {"x": 1, "y": 2, "z": 0},
             "rotation": {"x": 0, "y": 0, "z": 0.6, "w": 0.8}}]}"#;
        let m = decode_frame_transforms(text.as_bytes()).unwrap();
        assert_eq!(m.transforms.len(), 1);
        assert_eq!(m.transforms[0].child_frame_id, "base_link");
        assert_eq!(m.transforms[0].translation.y, 2.0);
        assert_eq!(m.transforms[0].rotation.z, 0.6);

        let text = r#"{"timestamp":{"sec":1,"nsec":2},"frame_id":"odom","poses":[
            {"position":{"x":1,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}},
            {"position":{"x":2,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":1,"w":0}}]}"#;
        let m = decode_poses_in_frame(text.as_bytes()).unwrap();
        assert_eq!(m.poses.len(), 2);
        assert_eq!(m.poses[1].orientation.z, 1.0);
        assert_eq!(m.poses[1].orientation.w, 0.0);
    }

    #[test]
    fn missing_fields_take_proto3_defaults() {
        let m = decode_laser_scan(b"{}").unwrap();
        assert_eq!(m, LaserScan::default());
        assert_eq!(m.pose.orientation, Quaternion::IDENTITY);
        let m =
            decode_pose_in_frame(br#"{"pose": {"position": {"x": 2}}, "frame_id": null}"#).unwrap();
        assert_eq!(
            m.pose.position,
            Vector3 {
                x: 2.0,
                y: 0.0,
                z: 0.0
            }
        );
        assert_eq!(m.pose.orientation, Quaternion::IDENTITY);
        // a present quaternion keeps proto3 defaults for what it leaves out
        let m = decode_frame_transform(br#"{"rotation": {"z": 1}}"#).unwrap();
        assert_eq!(
            m.rotation,
            Quaternion {
                x: 0.0,
                y: 0.0,
                z: 1.0,
                w: 0.0
            }
        );
        assert_eq!(m.translation, Vector3::default());
        assert_eq!(m.timestamp, Timestamp::default());
        assert_eq!(
            decode_frame_transforms(b"{}").unwrap(),
            FrameTransforms::default()
        );
        assert_eq!(decode_alignment(b"{}").unwrap(), Alignment::default());
    }

    #[test]
    fn accepts_protobuf_json_mapping_spellings() {
        let text = br#"{"timestamp": {"sec": "12", "nsec": 3.0}, "frameId": "laser",
            "startAngle": "-1.5", "endAngle": "Infinity", "ranges": ["NaN", "-Infinity", "2"]}"#;
        let m = decode_laser_scan(text).unwrap();
        assert_eq!(m.timestamp, Timestamp { sec: 12, nsec: 3 });
        assert_eq!(m.frame_id, "laser");
        assert_eq!(m.start_angle, -1.5);
        assert_eq!(m.end_angle, f64::INFINITY);
        assert!(m.ranges[0].is_nan());
        assert_eq!(&m.ranges[1..], &[f64::NEG_INFINITY, 2.0]);
    }

    #[test]
    fn accepts_python_bare_nonfinite_tokens_and_null_elements() {
        // json.dumps({"ranges": [float("inf"), float("nan"), -float("inf")], ...})
        let text = br#"{"frame_id": "a NaN \"Infinity\" name", "ranges": [Infinity, NaN, -Infinity, null, 1.0], "end_angle": NaN}"#;
        let m = decode_laser_scan(text).unwrap();
        assert_eq!(m.frame_id, "a NaN \"Infinity\" name");
        assert_eq!(m.ranges[0], f64::INFINITY);
        assert!(m.ranges[1].is_nan());
        assert_eq!(m.ranges[2], f64::NEG_INFINITY);
        assert!(m.ranges[3].is_nan());
        assert_eq!(m.ranges[4], 1.0);
        assert!(m.end_angle.is_nan());
        assert_eq!(quote_nonfinite_tokens(br#"{"a": "NaN"}"#), None);
    }

    #[test]
    fn wrong_types_name_the_field() {
        let cases: [(&[u8], &str, &str); 9] = [
            (
                br#"{"ranges": [1, "x", 3]}"#,
                "foxglove.LaserScan.ranges[1]",
                "string \"x\"",
            ),
            (br#"{"ranges": 5}"#, "foxglove.LaserScan.ranges", "number 5"),
            (
                br#"{"frame_id": 5}"#,
                "foxglove.LaserScan.frame_id",
                "number 5",
            ),
            (
                br#"{"pose": {"orientation": {"w": true}}}"#,
                "foxglove.LaserScan.pose.orientation.w",
                "boolean true",
            ),
            (
                br#"{"pose": []}"#,
                "foxglove.LaserScan.pose",
                "an array of 0 elements",
            ),
            (
                br#"{"timestamp": {"sec": -1}}"#,
                "foxglove.LaserScan.timestamp.sec",
                "number -1",
            ),
            (
                br#"{"timestamp": {"nsec": 1.5}}"#,
                "foxglove.LaserScan.timestamp.nsec",
                "number 1.5",
            ),
            (
                br#"{"timestamp": {"sec": 4294967296}}"#,
                "foxglove.LaserScan.timestamp.sec",
                "number 4294967296",
            ),
            (br#"[1, 2]"#, "foxglove.LaserScan", "an array of 2 elements"),
        ];
        for (text, path, found) in cases {
            let e = decode_laser_scan(text).unwrap_err();
            assert_eq!(e.path, path, "{e}");
            match &e.kind {
                DecodeErrorKind::Mismatch { found: f, .. } => assert_eq!(f, found, "{e}"),
                other => panic!("{other:?}"),
            }
        }
        let e = decode_frame_transforms(br#"{"transforms": [{}, {"rotation": {"x": "a"}}]}"#)
            .unwrap_err();
        assert_eq!(e.path, "foxglove.FrameTransforms.transforms[1].rotation.x");
        assert_eq!(
            e.to_string(),
            "foxglove.FrameTransforms.transforms[1].rotation.x: expected a number, found string \"a\""
        );
        let e = decode_poses_in_frame(br#"{"poses": [1]}"#).unwrap_err();
        assert_eq!(e.path, "foxglove.PosesInFrame.poses[0]");
        let e = decode_alignment(br#"{"status": 256}"#).unwrap_err();
        assert_eq!(e.path, "posefix.Alignment.status");
        let e = decode_alignment(br#"{"has_transform": 1}"#).unwrap_err();
        assert_eq!(e.path, "posefix.Alignment.has_transform");
    }

    #[test]
    fn garbage_and_truncated_input_error_without_panic() {
        let full = encode_laser_scan(&samples::laser_scan());
        for n in 0..full.len() {
            let e = decode_laser_scan(&full[..n]).unwrap_err();
            assert_eq!(e.path, "foxglove.LaserScan");
            assert!(matches!(e.kind, DecodeErrorKind::Json { .. }), "{e}");
        }
        for garbage in [
            &b"\xff\xfe\x00"[..],
            b"{\"frame_id\": \"\xff\"}",
            b"NaN",
            b"{\"a\": Infinit}",
            b"{\"ranges\": [1e999]}",
            &[b'['; 10_000],
        ] {
            let e = decode_laser_scan(garbage).unwrap_err();
            assert!(!e.to_string().is_empty());
        }
        let e = decode_laser_scan(b"{\n  \"ranges\": [1,,2]}").unwrap_err();
        match e.kind {
            DecodeErrorKind::Json { line, .. } => assert_eq!(line, 2),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn schemas_are_embedded_and_name_themselves() {
        for name in SCHEMA_NAMES {
            let text = schema(name).unwrap_or_else(|| panic!("no schema for {name}"));
            let v: Value = serde_json::from_str(text).unwrap();
            assert_eq!(v["title"], name);
            assert_eq!(v["type"], "object");
        }
        assert_eq!(schema("foxglove.Pose"), None);
        let scan: Value = serde_json::from_str(schema(LASER_SCAN).unwrap()).unwrap();
        let props = scan["properties"].as_object().unwrap();
        let keys: Vec<&str> = props.keys().map(String::as_str).collect();
        for k in [
            "timestamp",
            "frame_id",
            "pose",
            "start_angle",
            "end_angle",
            "ranges",
            "intensities",
        ] {
            assert!(keys.contains(&k), "{k}");
        }
        assert_eq!(
            props["timestamp"]["properties"]["nsec"]["maximum"],
            999_999_999
        );
    }

    /// Every field of every encoded sample is a property of its schema with the JSON type the
    /// schema says (a small structural validator: type, properties, items, required).
    #[test]
    fn encodings_match_their_schemas() {
        fn check(schema: &Value, value: &Value, path: &str) {
            let ty = schema["type"]
                .as_str()
                .unwrap_or_else(|| panic!("{path}: no type"));
            let ok = match ty {
                "object" => value.is_object(),
                "array" => value.is_array(),
                "number" => value.is_number(),
                "integer" => value.is_u64() || value.is_i64(),
                "string" => value.is_string(),
                "boolean" => value.is_boolean(),
                other => panic!("{path}: type {other}"),
            };
            assert!(ok, "{path}: {value} is not {ty}");
            if let Some(min) = schema["minimum"].as_f64() {
                assert!(value.as_f64().unwrap() >= min, "{path}");
            }
            if let Some(max) = schema["maximum"].as_f64() {
                assert!(value.as_f64().unwrap() <= max, "{path}");
            }
            if let (Some(props), Some(obj)) = (schema["properties"].as_object(), value.as_object())
            {
                for (k, v) in obj {
                    let sub = props
                        .get(k)
                        .unwrap_or_else(|| panic!("{path}.{k} not in schema"));
                    check(sub, v, &format!("{path}.{k}"));
                }
                for r in schema["required"].as_array().into_iter().flatten() {
                    assert!(obj.contains_key(r.as_str().unwrap()), "{path}: missing {r}");
                }
            }
            if let (Some(items), Some(arr)) = (schema.get("items"), value.as_array()) {
                for (i, v) in arr.iter().enumerate() {
                    check(items, v, &format!("{path}[{i}]"));
                }
            }
        }
        for m in [
            Message::LaserScan(samples::laser_scan()),
            Message::PoseInFrame(samples::pose_in_frame()),
            Message::PosesInFrame(samples::poses_in_frame()),
            Message::FrameTransform(samples::frame_transform()),
            Message::FrameTransforms(samples::frame_transforms()),
            Message::Alignment(samples::alignment()),
        ] {
            let name = m.schema_name();
            let schema: Value = serde_json::from_str(schema(name).unwrap()).unwrap();
            let value: Value = serde_json::from_slice(&encode(&m)).unwrap();
            check(&schema, &value, name);
        }
    }
}
