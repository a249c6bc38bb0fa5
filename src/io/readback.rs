//! Reading a posefix output back, for `posefix eval` and `posefix plot`: one pass over the file
//! that decodes the corrected poses, the ground truth, the map→odom transforms of `/tf` and the
//! `/posefix/alignment` diagnostics and the `/posefix/odometry` of any family through the family [`Codec`]s, and the
//! landmark map the run used (the attachment, or what `/posefix/landmarks` draws when the two
//! differ), into a [`RunLog`].

use crate::core::geometry::{pose, yaw, Point};
use crate::core::model::PoseInFrame;
use crate::error::ParseError;
use crate::eval::{RunLog, TimedPose, TruthPose};
use crate::family::{encode, Codec, DecodeError, Family, MessageKind};
use crate::io::source::{Source, SourceError};
use crate::landmarks::LandmarkMap;
use mcap::records::Record;
use std::collections::HashMap;
use std::path::Path;

/// Why a posefix output could not be read back, naming the file (and the channel, the
/// message).
#[derive(Debug, thiserror::Error)]
pub enum ReadbackError {
    #[error(transparent)]
    Source(#[from] SourceError),
    /// A channel read here whose schema posefix does not decode.
    #[error("{name}: channel {topic}: {reason}")]
    Schema {
        name: String,
        topic: String,
        reason: String,
    },
    /// The pose (or truth) channel has a type that carries no pose; `expected` lists those
    /// that do.
    #[error("{name}: channel {topic} is {found}, not a {what} ({expected})")]
    WrongType {
        name: String,
        topic: String,
        what: &'static str,
        found: String,
        expected: &'static str,
    },
    #[error("{name}: message on {topic} at log time {at}")]
    Message {
        name: String,
        topic: String,
        /// The log time in seconds.
        at: String,
        #[source]
        source: Box<MessageError>,
    },
    #[error("{name}: {attachment} is not UTF-8")]
    NotUtf8 {
        name: String,
        attachment: String,
        #[source]
        source: std::str::Utf8Error,
    },
    #[error(transparent)]
    Landmarks(#[from] ParseError),
    #[error("{name} has no {topic} channel (geometry_msgs/msg/PoseWithCovarianceStamped or foxglove.PoseInFrame, as `posefix run` writes): is it an output of posefix run? Name another pose topic with --pose TOPIC")]
    NoPoseChannel { name: String, topic: String },
    #[error("{name}: no messages on {topic}")]
    NoPoses { name: String, topic: String },
}

/// Why one message read back does not decode.
#[derive(Debug, thiserror::Error)]
pub enum MessageError {
    #[error(transparent)]
    Decode(#[from] DecodeError),
    #[error("not transforms")]
    NotTransforms,
}

type Result<T, E = ReadbackError> = std::result::Result<T, E>;

/// What a channel's messages are read for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The corrected poses (`--pose`).
    Pose,
    /// The ground truth (`--truth`).
    Truth,
    /// `/posefix/alignment`.
    Alignment,
    /// `/tf`, for its map→odom transforms.
    Tf,
    /// `/posefix/odometry`, the odometry alone.
    Odometry,
}

/// The types a pose channel may have, by family, for messages naming them.
fn pose_types(family: Family) -> &'static str {
    match family {
        Family::Ros2 => "PoseWithCovarianceStamped, PoseStamped or Odometry",
        _ => "foxglove.PoseInFrame or PosesInFrame",
    }
}

/// The types a ground-truth channel may have, by family.
fn truth_types(family: Family) -> &'static str {
    match family {
        Family::Ros2 => "PointStamped, PoseStamped, PoseWithCovarianceStamped or Odometry",
        _ => "foxglove.PoseInFrame or PosesInFrame",
    }
}

fn carries_pose(kind: MessageKind) -> bool {
    use MessageKind as K;
    matches!(
        kind,
        K::PoseWithCovarianceStamped
            | K::PoseStamped
            | K::Odometry
            | K::PoseInFrame
            | K::PosesInFrame
    )
}

/// The pass over the file: the [`RunLog`] so far and what each channel is read for.
struct Reader<'a> {
    pose_topic: &'a str,
    truth_topic: &'a str,
    log: RunLog,
    /// Name, encoding and data of every schema.
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    /// Per channel id: its roles, each with the codec that decodes it.
    roles: HashMap<u16, Vec<(Role, Codec)>>,
    pose_channel: bool,
    pose_frame: Option<String>,
    transforms: Vec<(u64, String, crate::core::geometry::Pose2)>,
    /// The `/posefix/landmarks` channels, by family, and the map the first message draws.
    landmark_channels: HashMap<u16, Family>,
    drawn: Option<LandmarkMap>,
}

impl Reader<'_> {
    /// Decides once per channel id what its messages are used for.
    fn channel(&mut self, c: &mcap::records::Channel) -> Result<()> {
        let name = &self.log.name;
        let mut roles = Vec::new();
        let schema = self.schemas.get(&c.schema_id);
        let family =
            schema.and_then(|(_, encoding, _)| Family::of_encodings(encoding, &c.message_encoding));
        let (Some((schema, encoding, data)), Some(family)) = (schema, family) else {
            self.roles.insert(c.id, roles);
            return Ok(());
        };
        let topic = c.topic.as_str();
        if topic == crate::viz::LANDMARKS_TOPIC {
            self.landmark_channels.insert(c.id, family);
        }
        if topic == encode::ALIGNMENT_CHANNEL.topic {
            match Codec::of_alignment_schema(schema, encoding, data) {
                Some(Ok(codec)) => roles.push((Role::Alignment, codec)),
                Some(Err(r)) => {
                    return Err(ReadbackError::Schema {
                        name: name.clone(),
                        topic: topic.into(),
                        reason: r.reason,
                    })
                }
                None => {}
            }
        }
        let read = [self.pose_topic, self.truth_topic].contains(&topic) || is_tf_topic(topic);
        let codec = match Codec::of_schema(schema, encoding, data) {
            Some(Ok(codec)) => Some(codec),
            // a channel eval does not read may have a schema posefix cannot decode
            Some(Err(r)) if read => {
                return Err(ReadbackError::Schema {
                    name: name.clone(),
                    topic: topic.into(),
                    reason: r.reason,
                })
            }
            _ => None,
        };
        let kind = codec.as_ref().map(|c| c.kind);
        if topic == self.pose_topic {
            let Some(codec) = codec.as_ref().filter(|_| kind.is_some_and(carries_pose)) else {
                return Err(ReadbackError::WrongType {
                    name: name.clone(),
                    topic: topic.into(),
                    what: "pose",
                    found: schema.clone(),
                    expected: pose_types(family),
                });
            };
            self.pose_channel = true;
            roles.push((Role::Pose, codec.clone()));
        }
        if topic == self.truth_topic {
            let truth = kind.is_some_and(|k| carries_pose(k) || k == MessageKind::PointStamped);
            let Some(codec) = codec.as_ref().filter(|_| truth) else {
                return Err(ReadbackError::WrongType {
                    name: name.clone(),
                    topic: topic.into(),
                    what: "ground truth",
                    found: schema.clone(),
                    expected: truth_types(family),
                });
            };
            self.log.truth_type = Some(codec.type_name().to_owned());
            roles.push((Role::Truth, codec.clone()));
        }
        if let Some(codec) = codec
            .as_ref()
            .filter(|c| topic == encode::ODOMETRY_CHANNEL.topic && carries_pose(c.kind))
        {
            roles.push((Role::Odometry, codec.clone()));
        }
        if let Some(codec) = codec.filter(|c| is_tf_topic(topic) && c.kind.is_transforms()) {
            roles.push((Role::Tf, codec));
        }
        self.roles.insert(c.id, roles);
        Ok(())
    }

    /// Decodes one message of a channel of interest.
    fn message(&mut self, role: Role, codec: &Codec, data: &[u8]) -> Result<(), MessageError> {
        match role {
            Role::Pose => {
                let p = codec.decode_pose(data)?;
                self.log.poses.push(TimedPose {
                    stamp: p.stamp,
                    pose: read_back_pose(codec, &p),
                });
                self.pose_frame.get_or_insert(p.frame_id);
            }
            Role::Odometry => {
                let p = codec.decode_pose(data)?;
                self.log.odometry.push(TimedPose {
                    stamp: p.stamp,
                    pose: read_back_pose(codec, &p),
                });
            }
            Role::Truth => {
                let p = codec.decode_pose(data)?;
                self.log.truth.push(TruthPose {
                    stamp: p.stamp,
                    position: Point::from(p.pose.translation.vector),
                    yaw: (codec.kind != MessageKind::PointStamped).then(|| yaw(&p.pose)),
                });
            }
            Role::Tf => {
                let crate::family::Decoded::Transforms(ts) = codec.decode(data, ("", ""))? else {
                    return Err(MessageError::NotTransforms);
                };
                for t in ts {
                    self.transforms
                        .push((t.stamp, t.parent, t.parent_from_child));
                }
            }
            Role::Alignment => {
                let a = codec.decode_alignment(data)?;
                self.log.alignments.push(a);
            }
        }
        Ok(())
    }

    fn topic(&self, role: Role) -> &str {
        match role {
            Role::Pose => self.pose_topic,
            Role::Truth => self.truth_topic,
            Role::Alignment => encode::ALIGNMENT_CHANNEL.topic,
            Role::Tf => encode::TF_CHANNEL.topic,
            Role::Odometry => encode::ODOMETRY_CHANNEL.topic,
        }
    }
}

/// A corrected pose as eval and plot take it. A ROS 2 pose is taken as its position and heading
/// (the heading rounded through the rotation once more), as it always has been, so that the
/// figures stay what they were; a Foxglove pose as it is decoded.
fn read_back_pose(codec: &Codec, p: &PoseInFrame) -> crate::core::geometry::Pose2 {
    match codec.family {
        Family::Ros2 => pose(p.pose.translation.x, p.pose.translation.y, yaw(&p.pose)),
        _ => p.pose,
    }
}

/// Reads what eval and plot need from a posefix output, in one pass: the poses of
/// `pose_topic`, the truth of `truth_topic`, `/posefix/alignment`, the map→odom transforms of
/// `/tf` (those whose parent is the poses' frame) and the `landmarks.json` attachment. Fails
/// when the log has no pose channel or no poses.
pub fn read_run(path: &Path, pose_topic: &str, truth_topic: &str) -> Result<RunLog> {
    let mut source = Source::open(path)?;
    let mut r = Reader {
        pose_topic,
        truth_topic,
        log: RunLog {
            name: source.name().to_string(),
            pose_topic: pose_topic.into(),
            truth_topic: truth_topic.into(),
            ..RunLog::default()
        },
        schemas: HashMap::new(),
        roles: HashMap::new(),
        pose_channel: false,
        pose_frame: None,
        transforms: Vec::new(),
        landmark_channels: HashMap::new(),
        drawn: None,
    };
    source.for_each_record(|record| -> Result<()> {
        match record {
            Record::Schema { header, data } => {
                let schema = (
                    header.name.clone(),
                    header.encoding.clone(),
                    data.into_owned(),
                );
                r.schemas.insert(header.id, schema);
            }
            // a channel may be repeated in the summary section: decide once
            Record::Channel(c) if !r.roles.contains_key(&c.id) => r.channel(&c)?,
            Record::Message { header, data } => {
                if let (None, Some(&family)) =
                    (&r.drawn, r.landmark_channels.get(&header.channel_id))
                {
                    r.drawn = drawn_landmarks(family, &data);
                }
                let roles = r.roles.get(&header.channel_id).cloned().unwrap_or_default();
                for (role, codec) in roles {
                    r.message(role, &codec, &data)
                        .map_err(|source| ReadbackError::Message {
                            name: r.log.name.clone(),
                            topic: r.topic(role).to_owned(),
                            at: crate::summary::seconds(header.log_time),
                            source: Box::new(source),
                        })?;
                }
            }
            Record::Attachment { header, data, .. }
                if header.name == crate::pipeline::LANDMARKS_ATTACHMENT =>
            {
                let source = format!("<attachment {}>", header.name);
                let text = std::str::from_utf8(&data).map_err(|e| ReadbackError::NotUtf8 {
                    name: r.log.name.clone(),
                    attachment: source.clone(),
                    source: e,
                })?;
                r.log.landmarks = Some(crate::landmarks::parse_json(text, &source)?);
            }
            _ => {}
        }
        Ok(())
    })?;
    let mut log = r.log;
    log.landmarks = map_used(log.landmarks, r.drawn);
    if !r.pose_channel {
        return Err(ReadbackError::NoPoseChannel {
            name: log.name,
            topic: pose_topic.into(),
        });
    }
    if log.poses.is_empty() {
        return Err(ReadbackError::NoPoses {
            name: log.name,
            topic: pose_topic.into(),
        });
    }
    let map = r.pose_frame.unwrap_or_else(|| "map".into());
    log.map_from_odom = r
        .transforms
        .into_iter()
        .filter(|(_, parent, _)| *parent == map)
        .map(|(stamp, _, pose)| TimedPose { stamp, pose })
        .collect();
    Ok(log)
}

/// The map a `/posefix/landmarks` message draws; `None` for one that does not decode or draws
/// none (the channel is only drawn, so it does not fail the read).
fn drawn_landmarks(family: Family, data: &[u8]) -> Option<LandmarkMap> {
    use crate::codec::foxglove::scene;
    use crate::codec::ros2::{MarkerArray, Message};
    match family {
        Family::Ros2 => crate::viz::landmarks_of_markers(&MarkerArray::decode(data).ok()?),
        Family::FoxgloveJson => crate::viz::landmarks_of_scene(&scene::decode_json(data).ok()?),
        Family::FoxgloveProtobuf => {
            crate::viz::landmarks_of_scene(&scene::decode_proto(data).ok()?)
        }
    }
}

/// The map the run used: the `landmarks.json` attachment when `/posefix/landmarks` draws the
/// same landmarks (the attachment has the diameters the drawing may have filled in), the drawn
/// one when they differ (a run given `--landmarks FILE` keeps its input's attachment, and the
/// alignments' landmark indices are into the map it used).
fn map_used(attached: Option<LandmarkMap>, drawn: Option<LandmarkMap>) -> Option<LandmarkMap> {
    let same = |a: &LandmarkMap, d: &LandmarkMap| {
        a.landmarks.len() == d.landmarks.len()
            && a.landmarks
                .iter()
                .zip(&d.landmarks)
                .all(|(a, d)| (a.id, a.x, a.y) == (d.id, d.x, d.y))
    };
    match (attached, drawn) {
        (Some(a), Some(d)) if !same(&a, &d) => Some(d),
        (a, d) => a.or(d),
    }
}

/// Whether posefix may have written its map→odom on `topic`: `/tf`, or a topic of its own
/// under `/posefix/` (`--tf-topic`, when the log's `/tf` carries another localizer's; posefix
/// writes its own after the input's, so the last of equal stamps is posefix's either way).
fn is_tf_topic(topic: &str) -> bool {
    topic == encode::TF_CHANNEL.topic || topic.starts_with("/posefix/")
}
