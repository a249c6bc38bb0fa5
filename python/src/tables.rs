//! A posefix output read back as columns for `posefix.read()`: one row per aligned scan (the
//! corrected pose, the odometry, the truth at its stamp, the alignment's status and counts), the
//! paired detections in long format, the ground truth as logged and the landmark map.
//!
//! The poses, the odometry, the truth, the alignments and the map are what
//! [`posefix::io::readback::read_run`] reads for `posefix eval` and `plot`. The pairs come from
//! `/posefix/detections`, which places every detection by the corrected pose and marks the
//! paired ones, and `/posefix/alignment`, whose `landmarks` say which landmark each detection
//! was paired with (its index in the map). In the output of a posefix before that field, each
//! paired detection is given the map's nearest landmark instead.

use posefix::codec::foxglove::scene;
use posefix::codec::ros2::{MarkerArray, Message};
use posefix::core::geometry::yaw;
use posefix::eval::{associate, odometry_of, EvalParams, RunLog};
use posefix::family::Family;
use posefix::io::readback::ReadbackError;
use posefix::io::source::Source;
use posefix::viz::{DETECTIONS_NS, DETECTIONS_TOPIC};
use std::collections::HashMap;
use std::path::Path;

/// The topic posefix writes its corrected poses on.
pub const POSE_TOPIC: &str = "/posefix/pose";

/// One table: named columns of equal length.
#[derive(Default)]
pub struct Table {
    pub columns: Vec<(&'static str, Column)>,
}

/// A column's values.
pub enum Column {
    Float(Vec<f64>),
    Int(Vec<i64>),
    Text(Vec<String>),
}

/// What `read()` returns: its tables by name.
pub struct Tables {
    pub poses: Table,
    pub pairs: Table,
    pub truth: Table,
    pub landmarks: Table,
}

/// Reads the output `path`, with the ground truth of `truth_topic` (none when the log has no
/// such channel).
pub fn read(path: &Path, truth_topic: &str) -> Result<Tables, posefix::Error> {
    let log = posefix::io::readback::read_run(path, POSE_TOPIC, truth_topic)?;
    let detections = read_detections(path)?;
    Ok(Tables {
        poses: poses(&log),
        pairs: pairs(&log, &detections),
        truth: truth(&log),
        landmarks: landmarks(&log),
    })
}

/// Each item's position by its stamp (the last of equal stamps).
fn index_by_stamp<T>(items: &[T], stamp: impl Fn(&T) -> u64) -> HashMap<u64, usize> {
    items
        .iter()
        .enumerate()
        .map(|(i, t)| (stamp(t), i))
        .collect()
}

fn ns(stamp: u64) -> i64 {
    i64::try_from(stamp).unwrap_or(i64::MAX)
}

fn seconds(stamp: u64) -> f64 {
    stamp as f64 * 1e-9
}

/// One row per corrected pose.
fn poses(log: &RunLog) -> Table {
    let n = log.poses.len();
    let stamps: Vec<u64> = log.poses.iter().map(|p| p.stamp).collect();
    let nan = || vec![f64::NAN; n];
    // the odometry of /posefix/odometry, else recovered from /tf and the first transform (an
    // output of a posefix before that channel), as `posefix export --which odometry` does
    let recovered;
    let odometry = if log.odometry.is_empty() {
        recovered = odometry_of(log).unwrap_or_default();
        &recovered
    } else {
        &log.odometry
    };
    let by_stamp = index_by_stamp(odometry, |p| p.stamp);
    let (mut ox, mut oy, mut oyaw) = (nan(), nan(), nan());
    for (i, s) in stamps.iter().enumerate() {
        if let Some(&j) = by_stamp.get(s) {
            let p = &odometry[j].pose;
            (ox[i], oy[i], oyaw[i]) = (p.translation.x, p.translation.y, yaw(p));
        }
    }
    // the truth sample nearest in stamp, within eval's default 10 ms
    let (mut tx, mut ty, mut tyaw) = (nan(), nan(), nan());
    let truth_stamps: Vec<u64> = log.truth.iter().map(|t| t.stamp).collect();
    if truth_stamps.windows(2).all(|w| w[0] <= w[1]) {
        for (i, j) in associate(&stamps, &truth_stamps, EvalParams::default().max_dt_ns) {
            let t = &log.truth[j];
            (tx[i], ty[i]) = (t.position.x, t.position.y);
            tyaw[i] = t.yaw.unwrap_or(f64::NAN);
        }
    }
    let alignment = index_by_stamp(&log.alignments, |a| a.stamp);
    let mut status = vec![-1i64; n];
    let mut status_name = vec![String::new(); n];
    let mut counts = [vec![0i64; n], vec![0i64; n], vec![0i64; n], vec![0i64; n]];
    let mut residual = nan();
    for (i, s) in stamps.iter().enumerate() {
        let Some(a) = alignment.get(s).map(|&j| &log.alignments[j]) else {
            continue;
        };
        if let Some(st) = a.status {
            status[i] = i64::from(st.code());
            status_name[i] = st.name().to_owned();
        }
        for (c, v) in counts
            .iter_mut()
            .zip([a.detections, a.pairs, a.inliers, a.outliers])
        {
            c[i] = i64::from(v);
        }
        residual[i] = a.residual_rms;
    }
    let [detections, pairs, inliers, outliers] = counts;
    let pose = |f: fn(&posefix::Pose2) -> f64| log.poses.iter().map(|p| f(&p.pose)).collect();
    Table {
        columns: vec![
            (
                "stamp_ns",
                Column::Int(stamps.iter().map(|&s| ns(s)).collect()),
            ),
            (
                "time",
                Column::Float(stamps.iter().map(|&s| seconds(s)).collect()),
            ),
            ("x", Column::Float(pose(|p| p.translation.x))),
            ("y", Column::Float(pose(|p| p.translation.y))),
            ("yaw", Column::Float(pose(yaw))),
            ("odom_x", Column::Float(ox)),
            ("odom_y", Column::Float(oy)),
            ("odom_yaw", Column::Float(oyaw)),
            ("truth_x", Column::Float(tx)),
            ("truth_y", Column::Float(ty)),
            ("truth_yaw", Column::Float(tyaw)),
            ("status", Column::Int(status)),
            ("status_name", Column::Text(status_name)),
            ("detections", Column::Int(detections)),
            ("pairs", Column::Int(pairs)),
            ("inliers", Column::Int(inliers)),
            ("outliers", Column::Int(outliers)),
            ("residual_rms", Column::Float(residual)),
        ],
    }
}

/// The ground truth as logged.
fn truth(log: &RunLog) -> Table {
    let t = &log.truth;
    Table {
        columns: vec![
            (
                "stamp_ns",
                Column::Int(t.iter().map(|t| ns(t.stamp)).collect()),
            ),
            (
                "time",
                Column::Float(t.iter().map(|t| seconds(t.stamp)).collect()),
            ),
            ("x", Column::Float(t.iter().map(|t| t.position.x).collect())),
            ("y", Column::Float(t.iter().map(|t| t.position.y).collect())),
            (
                "yaw",
                Column::Float(t.iter().map(|t| t.yaw.unwrap_or(f64::NAN)).collect()),
            ),
        ],
    }
}

/// The landmark map the run used ([`RunLog::landmarks`]).
fn landmarks(log: &RunLog) -> Table {
    let l = log
        .landmarks
        .as_ref()
        .map(|m| m.landmarks.as_slice())
        .unwrap_or_default();
    Table {
        columns: vec![
            (
                "id",
                Column::Int(l.iter().map(|l| i64::from(l.id)).collect()),
            ),
            ("x", Column::Float(l.iter().map(|l| l.x).collect())),
            ("y", Column::Float(l.iter().map(|l| l.y).collect())),
            (
                "diameter",
                Column::Float(l.iter().map(|l| l.diameter).collect()),
            ),
        ],
    }
}

/// One scan's detections as `/posefix/detections` carries them: stamp, and per detection its
/// map position and whether it was paired.
struct ScanDetections {
    stamp: u64,
    points: Vec<(f64, f64, bool)>,
}

/// Paired when the colour is the paired one's (green) rather than the unpaired one's (red).
fn is_paired(r: f64, g: f64) -> bool {
    g > r
}

/// Reads every `/posefix/detections` message of the output, in file order.
fn read_detections(path: &Path) -> Result<Vec<ScanDetections>, posefix::Error> {
    let mut source = Source::open(path)?;
    let name = source.name().to_owned();
    let mut schemas: HashMap<u16, (String, String)> = HashMap::new();
    let mut channels: HashMap<u16, Family> = HashMap::new();
    let mut out = Vec::new();
    let bad = |reason: String| {
        posefix::Error::from(ReadbackError::Schema {
            name: name.clone(),
            topic: DETECTIONS_TOPIC.into(),
            reason,
        })
    };
    source.for_each_record(|record| -> Result<(), posefix::Error> {
        use mcap::records::Record;
        match record {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, (header.name.clone(), header.encoding.clone()));
            }
            Record::Channel(c) if c.topic == DETECTIONS_TOPIC => {
                let family = schemas
                    .get(&c.schema_id)
                    .and_then(|(_, enc)| Family::of_encodings(enc, &c.message_encoding));
                if let Some(f) = family {
                    channels.insert(c.id, f);
                }
            }
            Record::Message { header, data } => {
                if let Some(&family) = channels.get(&header.channel_id) {
                    let scan = decode_detections(family, &data).map_err(bad)?;
                    out.extend(scan);
                }
            }
            _ => {}
        }
        Ok(())
    })?;
    Ok(out)
}

/// One detections message; `None` for one that carries no scan's detections.
fn decode_detections(family: Family, data: &[u8]) -> Result<Option<ScanDetections>, String> {
    match family {
        Family::Ros2 => {
            let a = MarkerArray::decode(data).map_err(|e| e.to_string())?;
            let Some(m) = a.markers.iter().find(|m| m.ns == DETECTIONS_NS) else {
                return Ok(None);
            };
            let stamp = m.header.stamp.to_nanos().unwrap_or(0);
            let points = m
                .points
                .iter()
                .zip(&m.colors)
                .map(|(p, c)| (p.x, p.y, is_paired(f64::from(c.r), f64::from(c.g))))
                .collect();
            Ok(Some(ScanDetections { stamp, points }))
        }
        Family::FoxgloveJson | Family::FoxgloveProtobuf => {
            let u = if family == Family::FoxgloveJson {
                scene::decode_json(data)
            } else {
                scene::decode_proto(data)
            }
            .map_err(|e| e.to_string())?;
            let Some(e) = u.entities.iter().find(|e| e.id == DETECTIONS_NS) else {
                return Ok(None);
            };
            let points = e
                .spheres
                .iter()
                .map(|s| {
                    let p = &s.pose.position;
                    (p.x, p.y, is_paired(s.color.r, s.color.g))
                })
                .collect();
            Ok(Some(ScanDetections {
                stamp: e.timestamp.to_nanos(),
                points,
            }))
        }
    }
}

/// The paired detections, one row each, with the scan's index among the poses, the
/// detection's among the scan's, and the landmark `/posefix/alignment` says it was paired with
/// (the map's nearest landmark in the output of a posefix before that field).
fn pairs(log: &RunLog, detections: &[ScanDetections]) -> Table {
    let scan_of = index_by_stamp(&log.poses, |p| p.stamp);
    let alignment_of = index_by_stamp(&log.alignments, |a| a.stamp);
    let map = log
        .landmarks
        .as_ref()
        .map(|m| m.landmarks.as_slice())
        .unwrap_or_default();
    let mut scan = Vec::new();
    let mut stamp = Vec::new();
    let mut detection = Vec::new();
    let (mut dx, mut dy) = (Vec::new(), Vec::new());
    let (mut index, mut id) = (Vec::new(), Vec::new());
    let (mut lx, mut ly, mut dist) = (Vec::new(), Vec::new(), Vec::new());
    for d in detections {
        let Some(&s) = scan_of.get(&d.stamp) else {
            continue;
        };
        // the landmark of each detection, as the alignment records it (one per detection)
        let recorded = alignment_of
            .get(&d.stamp)
            .map(|&j| log.alignments[j].landmarks.as_slice())
            .filter(|l| l.len() == d.points.len() && !l.is_empty());
        for (k, &(x, y, paired)) in d.points.iter().enumerate() {
            let landmark = match recorded {
                Some(l) => match l[k] {
                    Some(i) => i as usize,
                    None => continue,
                },
                // an output of a posefix before the field: the map's nearest landmark
                None if paired => {
                    let nearest = map
                        .iter()
                        .enumerate()
                        .min_by(|a, b| {
                            let da = (a.1.x - x).hypot(a.1.y - y);
                            da.total_cmp(&(b.1.x - x).hypot(b.1.y - y))
                        })
                        .map(|(i, _)| i);
                    let Some(i) = nearest else { continue };
                    i
                }
                None => continue,
            };
            scan.push(s as i64);
            stamp.push(d.stamp);
            detection.push(k as i64);
            dx.push(x);
            dy.push(y);
            index.push(landmark as i64);
            // a landmark the map does not have: its id and position unknown
            match map.get(landmark) {
                Some(l) => {
                    id.push(i64::from(l.id));
                    lx.push(l.x);
                    ly.push(l.y);
                    dist.push((l.x - x).hypot(l.y - y));
                }
                None => {
                    id.push(-1);
                    lx.push(f64::NAN);
                    ly.push(f64::NAN);
                    dist.push(f64::NAN);
                }
            }
        }
    }
    Table {
        columns: vec![
            ("scan", Column::Int(scan)),
            (
                "stamp_ns",
                Column::Int(stamp.iter().map(|&s| ns(s)).collect()),
            ),
            (
                "time",
                Column::Float(stamp.iter().map(|&s| seconds(s)).collect()),
            ),
            ("detection", Column::Int(detection)),
            ("detection_x", Column::Float(dx)),
            ("detection_y", Column::Float(dy)),
            ("landmark", Column::Int(index)),
            ("landmark_id", Column::Int(id)),
            ("landmark_x", Column::Float(lx)),
            ("landmark_y", Column::Float(ly)),
            ("distance", Column::Float(dist)),
        ],
    }
}
