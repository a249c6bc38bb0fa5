//! The ROS 2 visualisation messages posefix writes: `visualization_msgs/msg/Marker` (Humble
//! definition) and `MarkerArray`, with `std_msgs/msg/ColorRGBA` and
//! `builtin_interfaces/msg/Duration`. Field order and types follow the `.msg` files in
//! `schemas/ros2/`.

use super::cdr::{CdrReader, CdrWriter, Decode, DecodeError, Encode};
use super::msgs::{Header, Message, Point, Pose, Vector3};
use super::schema;

/// `builtin_interfaces/msg/Duration`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

impl Duration {
    /// The duration of `nanos` nanoseconds (saturating at `i32::MAX` seconds).
    pub fn from_nanos(nanos: u64) -> Self {
        let sec = i32::try_from(nanos / 1_000_000_000).unwrap_or(i32::MAX);
        Self {
            sec,
            nanosec: (nanos % 1_000_000_000) as u32,
        }
    }
}

/// `std_msgs/msg/ColorRGBA`: components from 0 to 1.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ColorRgba {
    pub r: f32,
    pub g: f32,
    pub b: f32,
    pub a: f32,
}

/// `visualization_msgs/msg/Marker`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Marker {
    pub header: Header,
    pub ns: String,
    pub id: i32,
    /// One of the shape constants (`Marker::CYLINDER`, ...).
    pub r#type: i32,
    /// One of the action constants (`Marker::ADD`, ...).
    pub action: i32,
    pub pose: Pose,
    pub scale: Vector3,
    pub color: ColorRgba,
    /// 0 = forever.
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub points: Vec<Point>,
    pub colors: Vec<ColorRgba>,
    pub text: String,
    pub mesh_resource: String,
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    pub const ARROW: i32 = 0;
    pub const CUBE: i32 = 1;
    pub const SPHERE: i32 = 2;
    pub const CYLINDER: i32 = 3;
    pub const LINE_STRIP: i32 = 4;
    pub const LINE_LIST: i32 = 5;
    pub const CUBE_LIST: i32 = 6;
    pub const SPHERE_LIST: i32 = 7;
    pub const POINTS: i32 = 8;
    pub const TEXT_VIEW_FACING: i32 = 9;
    pub const MESH_RESOURCE: i32 = 10;
    pub const TRIANGLE_LIST: i32 = 11;

    pub const ADD: i32 = 0;
    pub const MODIFY: i32 = 0;
    pub const DELETE: i32 = 2;
    pub const DELETEALL: i32 = 3;
}

/// `visualization_msgs/msg/MarkerArray`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MarkerArray {
    pub markers: Vec<Marker>,
}

/// Smallest CDR size of a Marker: header (8 + 4-byte empty string), ns, 3 int32, pose (56),
/// scale (24), colour (16), lifetime (8), bool, two counts, three strings and a bool.
const MIN_MARKER_BYTES: usize = 12 + 4 + 12 + 56 + 24 + 16 + 8 + 1 + 8 + 12 + 1;

impl Encode for Duration {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }
}
impl Decode for Duration {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            sec: r.field("sec", |r| r.i32())?,
            nanosec: r.field("nanosec", |r| r.u32())?,
        })
    }
}
impl Message for Duration {
    const TYPE_NAME: &'static str = schema::DURATION;
}

impl Encode for ColorRgba {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.f32(self.r);
        w.f32(self.g);
        w.f32(self.b);
        w.f32(self.a);
    }

    fn encode_seq(items: &[Self], w: &mut CdrWriter) {
        w.fixed_seq::<16, _>(items, 4, |c, out| {
            for (out, v) in out.chunks_exact_mut(4).zip([c.r, c.g, c.b, c.a]) {
                out.copy_from_slice(&v.to_le_bytes());
            }
        });
    }
}
impl Decode for ColorRgba {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            r: r.field("r", |r| r.f32())?,
            g: r.field("g", |r| r.f32())?,
            b: r.field("b", |r| r.f32())?,
            a: r.field("a", |r| r.f32())?,
        })
    }
}
impl Message for ColorRgba {
    const TYPE_NAME: &'static str = schema::COLOR_RGBA;
}

impl Encode for Marker {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.header);
        w.string(&self.ns);
        w.i32(self.id);
        w.i32(self.r#type);
        w.i32(self.action);
        w.value(&self.pose);
        w.value(&self.scale);
        w.value(&self.color);
        w.value(&self.lifetime);
        w.bool(self.frame_locked);
        w.seq(&self.points);
        w.seq(&self.colors);
        w.string(&self.text);
        w.string(&self.mesh_resource);
        w.bool(self.mesh_use_embedded_materials);
    }
}
impl Decode for Marker {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: r.value("header")?,
            ns: r.field("ns", |r| r.string())?,
            id: r.field("id", |r| r.i32())?,
            r#type: r.field("type", |r| r.i32())?,
            action: r.field("action", |r| r.i32())?,
            pose: r.value("pose")?,
            scale: r.value("scale")?,
            color: r.value("color")?,
            lifetime: r.value("lifetime")?,
            frame_locked: r.field("frame_locked", |r| r.bool())?,
            points: r.field("points", |r| r.seq::<Point>("Point", 24))?,
            colors: r.field("colors", |r| r.seq::<ColorRgba>("ColorRGBA", 16))?,
            text: r.field("text", |r| r.string())?,
            mesh_resource: r.field("mesh_resource", |r| r.string())?,
            mesh_use_embedded_materials: r.field("mesh_use_embedded_materials", |r| r.bool())?,
        })
    }
}
impl Message for Marker {
    const TYPE_NAME: &'static str = schema::MARKER;
}

impl Encode for MarkerArray {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.seq(&self.markers);
    }
}
impl Decode for MarkerArray {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            markers: r.field("markers", |r| r.seq::<Marker>("Marker", MIN_MARKER_BYTES))?,
        })
    }
}
impl Message for MarkerArray {
    const TYPE_NAME: &'static str = schema::MARKER_ARRAY;
}

#[cfg(test)]
mod tests {
    use super::super::msgs::{Quaternion, Time};
    use super::super::schema::{check_standard, definition};
    use super::*;

    /// A marker's points and colours and an alignment's landmarks are written a sequence at
    /// once ([`CdrWriter::fixed_seq`]): the bytes of their elements one after another, each
    /// aligned, whatever came before (the points' count ends 4 bytes into the payload: the
    /// first point needs padding).
    #[test]
    fn sequences_written_at_once_are_their_elements_one_by_one() {
        let points: Vec<Point> = (0..5)
            .map(|k| Point {
                x: k as f64 * 1.25,
                y: -(k as f64) / 3.0,
                z: f64::from(k).sqrt(),
            })
            .collect();
        let colors: Vec<ColorRgba> = (0..3)
            .map(|k| ColorRgba {
                r: k as f32 / 7.0,
                g: 0.5,
                b: -1.0,
                a: k as f32,
            })
            .collect();
        let landmarks = [-1, 7, 123_456, i32::MIN];
        let mut at_once = CdrWriter::new();
        at_once.seq(&points);
        at_once.u8(2);
        at_once.seq(&colors);
        at_once.u8(3);
        at_once.seq_i32(&landmarks);
        at_once.seq::<Point>(&[]);
        let mut one_by_one = CdrWriter::new();
        one_by_one.count(points.len());
        points.iter().for_each(|p| p.encode_cdr(&mut one_by_one));
        one_by_one.u8(2);
        one_by_one.count(colors.len());
        colors.iter().for_each(|c| c.encode_cdr(&mut one_by_one));
        one_by_one.u8(3);
        one_by_one.count(landmarks.len());
        landmarks.iter().for_each(|&l| one_by_one.i32(l));
        one_by_one.count(0);
        assert_eq!(at_once.finish(), one_by_one.finish());
    }

    fn sample() -> MarkerArray {
        let m = Marker {
            header: Header {
                stamp: Time {
                    sec: 12,
                    nanosec: 345,
                },
                frame_id: "map".into(),
            },
            ns: "landmarks".into(),
            id: 7,
            r#type: Marker::CYLINDER,
            action: Marker::ADD,
            pose: Pose {
                position: Point {
                    x: 1.0,
                    y: -2.0,
                    z: 0.15,
                },
                orientation: Quaternion::default(),
            },
            scale: Vector3 {
                x: 0.1,
                y: 0.1,
                z: 0.3,
            },
            color: ColorRgba {
                r: 0.5,
                g: 0.5,
                b: 0.5,
                a: 1.0,
            },
            lifetime: Duration::from_nanos(200_000_000),
            frame_locked: true,
            points: vec![Point {
                x: 1.0,
                y: 2.0,
                z: 3.0,
            }],
            colors: vec![ColorRgba::default()],
            text: "7".into(),
            mesh_resource: String::new(),
            mesh_use_embedded_materials: true,
        };
        let deleteall = Marker {
            action: Marker::DELETEALL,
            ..Marker::default()
        };
        MarkerArray {
            markers: vec![deleteall, m],
        }
    }

    #[test]
    fn marker_array_round_trips() {
        let a = sample();
        let bytes = a.encode();
        assert_eq!(MarkerArray::decode(&bytes).unwrap(), a);
        // every truncation is an error, never a panic
        for n in 0..bytes.len() - 1 {
            assert!(MarkerArray::decode(&bytes[..n]).is_err(), "prefix {n}");
        }
    }

    #[test]
    fn definitions_resolve_and_are_standard() {
        let full = definition(schema::MARKER_ARRAY).unwrap();
        for dep in [
            "MSG: visualization_msgs/Marker",
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time",
            "MSG: geometry_msgs/Pose",
            "MSG: geometry_msgs/Point",
            "MSG: geometry_msgs/Quaternion",
            "MSG: geometry_msgs/Vector3",
            "MSG: std_msgs/ColorRGBA",
            "MSG: builtin_interfaces/Duration",
        ] {
            assert_eq!(full.matches(dep).count(), 1, "{dep} in\n{full}");
        }
        check_standard(schema::MARKER, &definition(schema::MARKER).unwrap()).unwrap();
        check_standard(schema::MARKER_ARRAY, &full).unwrap();
    }

    #[test]
    fn duration_from_nanos() {
        assert_eq!(
            Duration::from_nanos(1_200_000_000),
            Duration {
                sec: 1,
                nanosec: 200_000_000
            }
        );
        assert_eq!(Duration::from_nanos(u64::MAX).sec, i32::MAX);
    }
}
