//! Visualisation channels: the landmark map (`/posefix/landmarks`), each scan's detected
//! cylinders after correction (`/posefix/detections`) and the corrected path
//! (`/posefix/path`), as Foxglove's 3D panel and RViz draw them. Pure: values in, messages out
//! (the family's [`crate::family::Encoder`] encodes them).
//!
//! | family | type | landmarks | detections | path |
//! |---|---|---|---|---|
//! | ROS 2 | `visualization_msgs/msg/MarkerArray` | per landmark a grey CYLINDER and a TEXT_VIEW_FACING id, ns `landmarks`, lifetime 0 (forever), not frame-locked | one SPHERE_LIST, ns `detections`, id 0 (each scan's replaces the last; DELETE when the scan has none): a ball per detection, green when paired, red when not | per scan a LINE_STRIP from the previous corrected position to this one, ns `path`, id = the segment's number, lifetime 0: the segments add up to the path so far |
//! | Foxglove | `foxglove.SceneUpdate` | one entity `landmarks`: cylinders and texts, lifetime 0 | one entity `detections`, a sphere per detection, replaced by every message (same id) | per scan an entity `path/N` with one line, lifetime 0 |
//!
//! Everything is drawn in the frame the caller names (the map frame, `map` by default): the
//! landmark cylinders stand on z = 0, a detection's ball sits on top of where its cylinder
//! would stand, and the path runs on the ground.
//!
//! A detection marker is one list of points, not a marker per detection, because it is written
//! for every scan: with seven detections it is about 490 bytes of CDR against about 1,400 for a
//! DELETEALL and a CYLINDER marker per detection.

use crate::codec::foxglove::scene::{
    Color, CylinderPrimitive, Duration, KeyValuePair, LinePrimitive, LineType, SceneEntity,
    SceneUpdate, SpherePrimitive, TextPrimitive,
};
use crate::codec::foxglove::{self as fox, Timestamp};
use crate::codec::ros2::{
    self, ColorRgba, Header, Marker, MarkerArray, Point, Pose, Quaternion, Time,
};
use crate::landmarks::{Landmark, LandmarkMap};

/// Topic of the landmark map.
pub const LANDMARKS_TOPIC: &str = "/posefix/landmarks";
/// Topic of the detections.
pub const DETECTIONS_TOPIC: &str = "/posefix/detections";
/// Topic of the corrected path.
pub const PATH_TOPIC: &str = "/posefix/path";
/// Marker namespace of the path, and the prefix of its SceneEntity ids (`path/N`).
pub const PATH_NS: &str = "path";
/// Marker namespace and SceneEntity id of the landmark map.
pub const LANDMARKS_NS: &str = "landmarks";
/// Marker namespace and SceneEntity id of the detections.
pub const DETECTIONS_NS: &str = "detections";

/// Height of a landmark cylinder (m).
pub const LANDMARK_HEIGHT: f64 = 0.3;
/// Diameter of a detection's ball (m).
pub const DETECTION_SIZE: f64 = 0.12;
/// Width of the path's line (m).
pub const PATH_WIDTH: f64 = 0.03;
/// Diameter drawn when a landmark's diameter is unknown (0) or not finite (m).
pub const DEFAULT_DIAMETER: f64 = 0.1;
/// Height of the id labels' text (m).
pub const TEXT_SIZE: f64 = 0.15;

/// Landmark colour (grey).
pub const LANDMARK_COLOR: [f64; 4] = [0.6, 0.6, 0.6, 1.0];
/// Label colour (white).
pub const TEXT_COLOR: [f64; 4] = [1.0, 1.0, 1.0, 1.0];
/// Colour of a detection paired with a landmark (green).
pub const PAIRED_COLOR: [f64; 4] = [0.1, 0.85, 0.2, 0.75];
/// Colour of a detection without a landmark (red).
pub const UNPAIRED_COLOR: [f64; 4] = [0.95, 0.1, 0.1, 0.75];
/// Colour of the path (amber, as the pose arrow in `foxglove/posefix.json`).
pub const PATH_COLOR: [f64; 4] = [1.0, 0.70, 0.0, 1.0];

/// Height of a detection's ball centre: on top of a landmark cylinder.
const DETECTION_Z: f64 = LANDMARK_HEIGHT + DETECTION_SIZE / 2.0;

/// One detected cylinder of a scan, after the correction, in the map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    pub x: f64,
    pub y: f64,
    /// Whether it was paired with a landmark.
    pub paired: bool,
}

/// One segment of the corrected path: from the previous scan's corrected position to this
/// one's, in the map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSegment {
    /// Number of the segment, from 0; a marker id and part of a SceneEntity id.
    pub id: u32,
    pub from: [f64; 2],
    pub to: [f64; 2],
}

fn diameter(d: f64) -> f64 {
    if d.is_finite() && d > 0.0 {
        d
    } else {
        DEFAULT_DIAMETER
    }
}

fn finite(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

fn detection_color(d: &Detection) -> [f64; 4] {
    if d.paired {
        PAIRED_COLOR
    } else {
        UNPAIRED_COLOR
    }
}

// ---------------------------------------------------------------------------------------------
// ROS 2
// ---------------------------------------------------------------------------------------------

fn ros_time(stamp_ns: u64) -> Time {
    Time::from_nanos(stamp_ns).unwrap_or(Time {
        sec: i32::MAX,
        nanosec: 999_999_999,
    })
}

fn rgba(c: [f64; 4]) -> ColorRgba {
    ColorRgba {
        r: c[0] as f32,
        g: c[1] as f32,
        b: c[2] as f32,
        a: c[3] as f32,
    }
}

fn ros_pose(x: f64, y: f64, z: f64) -> Pose {
    Pose {
        position: Point {
            x: finite(x),
            y: finite(y),
            z,
        },
        orientation: Quaternion::default(),
    }
}

fn marker(header: &Header, ns: &str, id: i32, r#type: i32) -> Marker {
    Marker {
        header: header.clone(),
        ns: ns.to_owned(),
        id,
        r#type,
        action: Marker::ADD,
        ..Marker::default()
    }
}

fn cylinder_marker(header: &Header, ns: &str, id: i32, x: f64, y: f64, d: f64, h: f64) -> Marker {
    Marker {
        pose: ros_pose(x, y, h / 2.0),
        scale: ros2::Vector3 { x: d, y: d, z: h },
        ..marker(header, ns, id, Marker::CYLINDER)
    }
}

/// The landmark map as a MarkerArray: per landmark *i* (of *n*) a grey CYLINDER with id *i*
/// and a TEXT_VIEW_FACING label (its landmark id) with id *n* + *i*, above it.
pub fn landmarks_marker_array(map: &LandmarkMap, frame_id: &str, stamp_ns: u64) -> MarkerArray {
    let header = Header {
        stamp: ros_time(stamp_ns),
        frame_id: frame_id.to_owned(),
    };
    let n = map.landmarks.len();
    let mut markers = Vec::with_capacity(2 * n);
    for (i, l) in map.landmarks.iter().enumerate() {
        let mut m = cylinder_marker(
            &header,
            LANDMARKS_NS,
            i as i32,
            l.x,
            l.y,
            diameter(l.diameter),
            LANDMARK_HEIGHT,
        );
        m.color = rgba(LANDMARK_COLOR);
        markers.push(m);
    }
    for (i, l) in map.landmarks.iter().enumerate() {
        let mut m = marker(
            &header,
            LANDMARKS_NS,
            (n + i) as i32,
            Marker::TEXT_VIEW_FACING,
        );
        m.pose = ros_pose(l.x, l.y, LANDMARK_HEIGHT + TEXT_SIZE);
        m.scale = ros2::Vector3 {
            x: 0.0,
            y: 0.0,
            z: TEXT_SIZE,
        };
        m.color = rgba(TEXT_COLOR);
        m.text = l.id.to_string();
        markers.push(m);
    }
    MarkerArray { markers }
}

/// One scan's detections as a MarkerArray of one SPHERE_LIST (ns `detections`, id 0, which
/// replaces the previous scan's): a ball per detection, green when paired, red when not. A
/// scan without detections deletes the marker.
pub fn detections_marker_array(
    frame_id: &str,
    stamp_ns: u64,
    detections: &[Detection],
) -> MarkerArray {
    let mut a = DetectionsMarker::new(frame_id);
    a.set(stamp_ns, detections);
    a.0
}

/// A MarkerArray of one marker (id 0, stamp 0) for the reusable markers below to set.
fn one_marker(frame_id: &str, ns: &str, r#type: i32) -> MarkerArray {
    let header = Header {
        stamp: ros_time(0),
        frame_id: frame_id.to_owned(),
    };
    MarkerArray {
        markers: vec![marker(&header, ns, 0, r#type)],
    }
}

/// [`detections_marker_array`] made once and set per scan: the encoder reuses its strings and
/// lists from scan to scan instead of allocating them again.
pub struct DetectionsMarker(pub MarkerArray);

impl DetectionsMarker {
    pub fn new(frame_id: &str) -> Self {
        DetectionsMarker(one_marker(frame_id, DETECTIONS_NS, Marker::SPHERE_LIST))
    }

    /// Sets every field that depends on the scan.
    pub fn set(&mut self, stamp_ns: u64, detections: &[Detection]) {
        let m = &mut self.0.markers[0];
        m.header.stamp = ros_time(stamp_ns);
        m.points.clear();
        m.colors.clear();
        if detections.is_empty() {
            m.action = Marker::DELETE;
            m.scale = ros2::Vector3::default();
            m.color = ros2::ColorRgba::default();
        } else {
            m.action = Marker::ADD;
            m.scale = ros2::Vector3 {
                x: DETECTION_SIZE,
                y: DETECTION_SIZE,
                z: DETECTION_SIZE,
            };
            m.color = rgba(PAIRED_COLOR);
            m.points.extend(
                detections
                    .iter()
                    .map(|d| ros_pose(d.x, d.y, DETECTION_Z).position),
            );
            m.colors
                .extend(detections.iter().map(|d| rgba(detection_color(d))));
        }
    }
}

/// One segment of the path as a MarkerArray of one LINE_STRIP (ns `path`, id the segment's
/// number, lifetime 0), so that the segments stay and add up to the path so far.
pub fn path_marker_array(frame_id: &str, stamp_ns: u64, segment: &PathSegment) -> MarkerArray {
    let mut a = PathMarker::new(frame_id);
    a.set(stamp_ns, segment);
    a.0
}

/// [`path_marker_array`] made once and set per segment, as [`DetectionsMarker`].
pub struct PathMarker(pub MarkerArray);

impl PathMarker {
    pub fn new(frame_id: &str) -> Self {
        let mut a = one_marker(frame_id, PATH_NS, Marker::LINE_STRIP);
        let m = &mut a.markers[0];
        m.scale = ros2::Vector3 {
            x: PATH_WIDTH,
            y: 0.0,
            z: 0.0,
        };
        m.color = rgba(PATH_COLOR);
        m.points = vec![ros_pose(0.0, 0.0, 0.0).position; 2];
        PathMarker(a)
    }

    /// Sets every field that depends on the segment.
    pub fn set(&mut self, stamp_ns: u64, segment: &PathSegment) {
        let m = &mut self.0.markers[0];
        m.header.stamp = ros_time(stamp_ns);
        // ids are int32: past 2^31 segments they wrap around and replace the oldest
        m.id = segment.id as i32;
        for (p, &[x, y]) in m.points.iter_mut().zip(&[segment.from, segment.to]) {
            *p = ros_pose(x, y, 0.0).position;
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Foxglove
// ---------------------------------------------------------------------------------------------

fn color(c: [f64; 4]) -> Color {
    Color::rgba(c[0], c[1], c[2], c[3])
}

fn fox_pose(x: f64, y: f64, z: f64) -> fox::Pose {
    fox::Pose {
        position: fox::Vector3 {
            x: finite(x),
            y: finite(y),
            z,
        },
        orientation: fox::Quaternion::IDENTITY,
    }
}

fn cylinder(x: f64, y: f64, d: f64, h: f64, c: [f64; 4]) -> CylinderPrimitive {
    CylinderPrimitive {
        pose: fox_pose(x, y, h / 2.0),
        size: fox::Vector3 { x: d, y: d, z: h },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: color(c),
    }
}

fn entity(id: &str, frame_id: &str, stamp_ns: u64) -> SceneEntity {
    SceneEntity {
        timestamp: Timestamp::from_nanos(stamp_ns),
        frame_id: frame_id.to_owned(),
        id: id.to_owned(),
        lifetime: Duration::default(),
        frame_locked: false,
        ..SceneEntity::default()
    }
}

/// The map a `/posefix/landmarks` MarkerArray draws ([`landmarks_marker_array`] read back):
/// landmark *i* at its CYLINDER *i*, its id from label *n* + *i*, its diameter the cylinder's
/// ([`DEFAULT_DIAMETER`] where the map gave none). `None` when the array draws no landmarks.
pub fn landmarks_of_markers(a: &MarkerArray) -> Option<LandmarkMap> {
    let mine = |t: i32| {
        a.markers
            .iter()
            .filter(move |m| m.ns == LANDMARKS_NS && m.r#type == t)
    };
    let mut cylinders: Vec<&Marker> = mine(Marker::CYLINDER).collect();
    cylinders.sort_by_key(|m| m.id);
    let n = cylinders.len() as i64;
    // by id, once: a map of 10,000 landmarks has as many labels
    let labels: std::collections::HashMap<i64, &str> = mine(Marker::TEXT_VIEW_FACING)
        .map(|m| (i64::from(m.id), m.text.as_str()))
        .collect();
    let label = |i: i64| labels.get(&(n + i)).copied();
    let frame = cylinders.first()?.header.frame_id.clone();
    let drawn = cylinders.iter().map(|m| {
        (
            m.pose.position.x,
            m.pose.position.y,
            m.scale.x,
            label(i64::from(m.id)),
        )
    });
    drawn_map(frame, drawn)
}

/// The map a `/posefix/landmarks` SceneUpdate draws ([`landmarks_scene`] read back): landmark
/// *i* at cylinder *i* of the entity `landmarks`, its id from text *i*. `None` when no entity
/// draws landmarks.
pub fn landmarks_of_scene(u: &SceneUpdate) -> Option<LandmarkMap> {
    let e = u.entities.iter().find(|e| e.id == LANDMARKS_NS)?;
    let drawn = e.cylinders.iter().enumerate().map(|(i, c)| {
        let label = e.texts.get(i).map(|t| t.text.as_str());
        (c.pose.position.x, c.pose.position.y, c.size.x, label)
    });
    drawn_map(e.frame_id.clone(), drawn)
}

/// A map of drawn landmarks (x, y, diameter, label); a label that is not an id gives the
/// landmark its index.
fn drawn_map<'a>(
    frame_id: String,
    drawn: impl Iterator<Item = (f64, f64, f64, Option<&'a str>)>,
) -> Option<LandmarkMap> {
    let landmarks: Vec<Landmark> = drawn
        .enumerate()
        .map(|(i, (x, y, diameter, label))| Landmark {
            id: label.and_then(|t| t.parse().ok()).unwrap_or(i as u32),
            x,
            y,
            diameter,
        })
        .collect();
    (!landmarks.is_empty()).then_some(LandmarkMap {
        frame_id,
        landmarks,
    })
}

/// The landmark map as a SceneUpdate: one entity `landmarks` (lifetime 0) with a grey cylinder
/// and a billboard text label per landmark.
pub fn landmarks_scene(map: &LandmarkMap, frame_id: &str, stamp_ns: u64) -> SceneUpdate {
    let mut e = entity(LANDMARKS_NS, frame_id, stamp_ns);
    e.metadata.push(KeyValuePair {
        key: "landmarks".into(),
        value: map.landmarks.len().to_string(),
    });
    for l in &map.landmarks {
        e.cylinders.push(cylinder(
            l.x,
            l.y,
            diameter(l.diameter),
            LANDMARK_HEIGHT,
            LANDMARK_COLOR,
        ));
        e.texts.push(TextPrimitive {
            pose: fox_pose(l.x, l.y, LANDMARK_HEIGHT + TEXT_SIZE),
            billboard: true,
            font_size: TEXT_SIZE,
            scale_invariant: false,
            color: color(TEXT_COLOR),
            text: l.id.to_string(),
        });
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// One scan's detections as a SceneUpdate: one entity `detections` (lifetime 0, replaced by
/// the next scan's, which has the same id), a sphere per detection, green when paired, red
/// when not. Metadata: the counts.
pub fn detections_scene(frame_id: &str, stamp_ns: u64, detections: &[Detection]) -> SceneUpdate {
    let mut e = entity(DETECTIONS_NS, frame_id, stamp_ns);
    let paired = detections.iter().filter(|d| d.paired).count();
    e.metadata.push(KeyValuePair {
        key: "detections".into(),
        value: detections.len().to_string(),
    });
    e.metadata.push(KeyValuePair {
        key: "paired".into(),
        value: paired.to_string(),
    });
    for d in detections {
        e.spheres.push(SpherePrimitive {
            pose: fox_pose(d.x, d.y, DETECTION_Z),
            size: fox::Vector3 {
                x: DETECTION_SIZE,
                y: DETECTION_SIZE,
                z: DETECTION_SIZE,
            },
            color: color(detection_color(d)),
        });
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// One segment of the path as a SceneUpdate: an entity `path/N` (lifetime 0, so the segments
/// add up) with one line.
pub fn path_scene(frame_id: &str, stamp_ns: u64, segment: &PathSegment) -> SceneUpdate {
    let mut e = entity(&format!("{PATH_NS}/{}", segment.id), frame_id, stamp_ns);
    e.lines.push(LinePrimitive {
        r#type: LineType::LineStrip,
        pose: fox_pose(0.0, 0.0, 0.0),
        thickness: PATH_WIDTH,
        scale_invariant: false,
        points: [segment.from, segment.to]
            .iter()
            .map(|&[x, y]| fox_pose(x, y, 0.0).position)
            .collect(),
        color: color(PATH_COLOR),
    });
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::foxglove::scene;
    use crate::codec::ros2::Message as _;
    use crate::landmarks::Landmark;

    fn map() -> LandmarkMap {
        LandmarkMap {
            frame_id: "map".into(),
            landmarks: vec![
                Landmark {
                    id: 3,
                    x: 1.0,
                    y: 2.0,
                    diameter: 0.09,
                },
                Landmark {
                    id: 11,
                    x: -0.5,
                    y: 0.25,
                    diameter: 0.0,
                },
            ],
        }
    }

    fn detections() -> Vec<Detection> {
        vec![
            Detection {
                x: 1.01,
                y: 1.98,
                paired: true,
            },
            Detection {
                x: 4.0,
                y: 4.0,
                paired: false,
            },
            Detection {
                x: -0.49,
                y: f64::NAN,
                paired: true,
            },
        ]
    }

    const STAMP: u64 = 1_700_000_000_250_000_000;

    #[test]
    fn landmarks_markers() {
        let bytes = landmarks_marker_array(&map(), "map", STAMP).encode();
        let a = MarkerArray::decode(&bytes).unwrap();
        assert_eq!(a, landmarks_marker_array(&map(), "map", STAMP));
        assert_eq!(a.markers.len(), 4);
        let (cyl, txt) = a.markers.split_at(2);
        for m in &a.markers {
            assert_eq!(m.header.frame_id, "map");
            assert_eq!(m.header.stamp.sec, 1_700_000_000);
            assert_eq!(m.header.stamp.nanosec, 250_000_000);
            assert_eq!(m.ns, "landmarks");
            assert_eq!(m.action, Marker::ADD);
            assert_eq!(m.lifetime, ros2::Duration::default());
            assert!(!m.frame_locked);
        }
        assert!(cyl.iter().all(|m| m.r#type == Marker::CYLINDER));
        assert!(txt.iter().all(|m| m.r#type == Marker::TEXT_VIEW_FACING));
        assert_eq!(cyl[0].pose.position.x, 1.0);
        assert_eq!(cyl[0].pose.position.z, LANDMARK_HEIGHT / 2.0);
        assert_eq!(cyl[0].scale.x, 0.09);
        assert_eq!(cyl[1].scale.x, DEFAULT_DIAMETER);
        assert_eq!(cyl[0].color, rgba(LANDMARK_COLOR));
        assert_eq!(txt[0].text, "3");
        assert_eq!(txt[1].text, "11");
        let ids: Vec<i32> = a.markers.iter().map(|m| m.id).collect();
        assert_eq!(ids, [0, 1, 2, 3]);
    }

    #[test]
    fn detection_markers_one_list_coloured_by_pairing() {
        let a = MarkerArray::decode(&detections_marker_array("map", STAMP, &detections()).encode())
            .unwrap();
        assert_eq!(a, detections_marker_array("map", STAMP, &detections()));
        assert_eq!(a.markers.len(), 1);
        let m = &a.markers[0];
        assert_eq!((m.ns.as_str(), m.id), ("detections", 0));
        assert_eq!((m.r#type, m.action), (Marker::SPHERE_LIST, Marker::ADD));
        assert_eq!(m.header.frame_id, "map");
        assert_eq!(m.scale.x, DETECTION_SIZE);
        assert_eq!(m.points.len(), 3);
        assert_eq!(m.colors.len(), 3);
        assert_eq!(
            m.colors,
            [rgba(PAIRED_COLOR), rgba(UNPAIRED_COLOR), rgba(PAIRED_COLOR)]
        );
        assert_ne!(rgba(PAIRED_COLOR), rgba(UNPAIRED_COLOR));
        assert_eq!((m.points[0].x, m.points[0].y), (1.01, 1.98));
        // a ball on top of the landmark cylinder; a non-finite coordinate is drawn at 0
        assert_eq!(m.points[0].z, LANDMARK_HEIGHT + DETECTION_SIZE / 2.0);
        assert_eq!(m.points[2].y, 0.0);
        // no detections: the marker is deleted, so the previous scan's disappear
        let empty =
            MarkerArray::decode(&detections_marker_array("map", STAMP, &[]).encode()).unwrap();
        assert_eq!(empty.markers.len(), 1);
        assert_eq!(empty.markers[0].action, Marker::DELETE);
        assert_eq!(
            (empty.markers[0].ns.as_str(), empty.markers[0].id),
            ("detections", 0)
        );
    }

    #[test]
    fn markers_set_again_are_the_markers_made_afresh() {
        // more detections, none, fewer: nothing of an earlier scan may stay behind
        let all = detections();
        let mut reused = DetectionsMarker::new("map");
        for (k, d) in [&all[..], &[], &all[..1], &all[1..], &[]]
            .into_iter()
            .enumerate()
        {
            let stamp = STAMP + k as u64;
            reused.set(stamp, d);
            assert_eq!(
                reused.0,
                detections_marker_array("map", stamp, d),
                "scan {k}"
            );
        }
        let mut reused = PathMarker::new("map");
        for (k, (from, to)) in [([0.0, 1.0], [0.5, 1.25]), ([0.5, 1.25], [f64::NAN, 2.0])]
            .into_iter()
            .enumerate()
        {
            let seg = PathSegment {
                id: 9 + k as u32,
                from,
                to,
            };
            reused.set(STAMP + k as u64, &seg);
            let fresh = path_marker_array("map", STAMP + k as u64, &seg);
            assert_eq!(reused.0.encode(), fresh.encode(), "segment {k}");
        }
    }

    #[test]
    fn path_segments_stay_and_join_up() {
        let seg = |id, from, to| PathSegment { id, from, to };
        let a = MarkerArray::decode(
            &path_marker_array("map", STAMP, &seg(7, [0.0, 1.0], [0.5, 1.25])).encode(),
        )
        .unwrap();
        assert_eq!(a.markers.len(), 1);
        let m = &a.markers[0];
        assert_eq!((m.ns.as_str(), m.id), ("path", 7));
        assert_eq!((m.r#type, m.action), (Marker::LINE_STRIP, Marker::ADD));
        assert_eq!(m.lifetime, ros2::Duration::default());
        assert_eq!(m.scale.x, PATH_WIDTH);
        let xy: Vec<(f64, f64)> = m.points.iter().map(|p| (p.x, p.y)).collect();
        assert_eq!(xy, [(0.0, 1.0), (0.5, 1.25)]);
        assert_eq!(m.color, rgba(PATH_COLOR));

        let s = path_scene("map", STAMP, &seg(7, [0.0, 1.0], [0.5, 1.25]));
        let e = &s.entities[0];
        assert_eq!(e.id, "path/7");
        assert_eq!(e.lifetime, Duration::default());
        assert_eq!(e.lines.len(), 1);
        assert_eq!(e.lines[0].r#type, LineType::LineStrip);
        assert_eq!(e.lines[0].points[1].x, 0.5);
        assert_eq!(scene::decode_json(&scene::encode_json(&s)).unwrap(), s);
        assert_eq!(scene::decode_proto(&scene::encode_proto(&s)).unwrap(), s);
        // every segment its own entity, so that none replaces another
        assert_ne!(
            path_scene("map", STAMP, &seg(8, [0.5, 1.25], [1.0, 1.0])).entities[0].id,
            e.id
        );
    }

    #[test]
    fn landmarks_scene_round_trips() {
        let s = landmarks_scene(&map(), "map", STAMP);
        assert_eq!(s.entities.len(), 1);
        let e = &s.entities[0];
        assert_eq!((e.id.as_str(), e.frame_id.as_str()), ("landmarks", "map"));
        assert_eq!(e.lifetime, Duration::default());
        assert_eq!(e.cylinders.len(), 2);
        assert_eq!(e.texts.len(), 2);
        assert_eq!(e.texts[1].text, "11");
        assert_eq!(e.cylinders[0].color, color(LANDMARK_COLOR));
        assert_eq!(e.timestamp, Timestamp::from_nanos(STAMP));
        assert_eq!(scene::decode_json(&scene::encode_json(&s)).unwrap(), s);
        assert_eq!(scene::decode_proto(&scene::encode_proto(&s)).unwrap(), s);
    }

    /// The map drawn on `/posefix/landmarks` reads back as it was given, in both kinds of
    /// message, but for the diameter it did not give.
    #[test]
    fn the_drawn_map_reads_back() {
        let mut want = map();
        want.landmarks[1].diameter = DEFAULT_DIAMETER;
        let a = MarkerArray::decode(&landmarks_marker_array(&map(), "map", STAMP).encode());
        assert_eq!(landmarks_of_markers(&a.unwrap()), Some(want.clone()));
        let s = landmarks_scene(&map(), "map", STAMP);
        assert_eq!(
            landmarks_of_scene(&scene::decode_proto(&scene::encode_proto(&s)).unwrap()),
            Some(want)
        );
        // detections are not landmarks
        let d = detections_scene("map", STAMP, &detections());
        assert_eq!(landmarks_of_scene(&d), None);
        assert_eq!(landmarks_of_markers(&MarkerArray { markers: vec![] }), None);
    }

    #[test]
    fn detections_scene_round_trips_and_colours() {
        let s = detections_scene("map", STAMP, &detections());
        let e = &s.entities[0];
        assert_eq!(e.id, "detections");
        assert_eq!(e.spheres.len(), 3);
        let colours: Vec<Color> = e.spheres.iter().map(|c| c.color).collect();
        assert_eq!(
            colours,
            [
                color(PAIRED_COLOR),
                color(UNPAIRED_COLOR),
                color(PAIRED_COLOR)
            ]
        );
        assert!(e.spheres.iter().all(|c| c.pose.position.y.is_finite()));
        assert_eq!(e.metadata[1].value, "2");
        assert_eq!(scene::decode_json(&scene::encode_json(&s)).unwrap(), s);
        assert_eq!(scene::decode_proto(&scene::encode_proto(&s)).unwrap(), s);
    }
}
