//! `posefix eval`: read a posefix output back ([`read_run`], shared with `posefix plot`), then
//! [`posefix::eval::evaluate`], printed as text or JSON.

use super::Outcome;
use crate::cli::EvalArgs;
use posefix::codec::foxglove::{self as fx, json, proto::ProtoDecoder};
use posefix::codec::ros2::{
    self as msg, Alignment, Header, Message, Odometry, PointStamped, Pose, PoseStamped,
    PoseWithCovarianceStamped, TfMessage,
};
use posefix::core::estimate::Similarity;
use posefix::eval::{AlignmentRecord, EvalParams, RunLog, TimedPose, TruthPose};
use posefix::family::{Codec, Decoded, Family, MessageKind};
use posefix::core::geometry::{pose, yaw_from_quaternion, Point, Pose2};
use posefix::io::source::Source;
use anyhow::{bail, Context, Result};
use mcap::records::Record;
use std::collections::HashMap;
use std::path::Path;

/// Topic of posefix's per-scan diagnostics.
const ALIGNMENT_TOPIC: &str = "/posefix/alignment";

pub fn eval(args: EvalArgs) -> Result<Outcome> {
    let params = eval_params(args.max_dt, args.delta)?;
    let log = read_run(&args.input, &args.pose, &args.truth)?;
    if log.truth.is_empty() {
        bail!(
            "{}: no ground truth on {} (PointStamped, PoseStamped or Odometry); name the topic with --truth TOPIC",
            log.name,
            log.truth_topic
        );
    }
    let evaluation = posefix::eval::evaluate(&log, &params);
    if evaluation.corrected.matched == 0 {
        bail!(
            "{}: no pose of {} has a ground-truth stamp on {} within {} s; allow more with --max-dt SECONDS",
            log.name,
            log.pose_topic,
            log.truth_topic,
            args.max_dt
        );
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&evaluation)?);
    } else {
        print!("{}", evaluation.render());
    }
    Ok(Outcome::Ok)
}

/// Checks the flags and turns them into the evaluation's parameters.
pub(super) fn eval_params(max_dt: f64, delta: f64) -> Result<EvalParams> {
    if !(max_dt.is_finite() && max_dt >= 0.0) {
        bail!("--max-dt must be a number of seconds >= 0, found {max_dt}");
    }
    if !(delta.is_finite() && delta > 0.0) {
        bail!("--delta must be a distance in metres > 0, found {delta}");
    }
    Ok(EvalParams {
        max_dt_ns: (max_dt * 1e9).round() as u64,
        delta,
    })
}

/// The role of a channel in a read-back run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Pose(Kind),
    Truth(Kind),
    Alignment,
    Tf,
    /// Foxglove families: the channel's codec (in `Reader::codecs`) decodes them.
    FoxPose,
    FoxTruth,
    FoxTf,
    /// posefix.Alignment, by its protobuf decoder in `Reader::alignment` (none: JSON).
    FoxAlignment,
}

/// The pose-carrying types eval reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    PoseWithCovariance,
    Pose,
    Point,
    Odometry,
}

fn kind_of(schema_name: &str) -> Option<Kind> {
    match msg::normalize_type_name(schema_name).as_str() {
        msg::POSE_WITH_COVARIANCE_STAMPED => Some(Kind::PoseWithCovariance),
        msg::POSE_STAMPED => Some(Kind::Pose),
        msg::POINT_STAMPED => Some(Kind::Point),
        msg::ODOMETRY => Some(Kind::Odometry),
        _ => None,
    }
}

fn stamp(h: &Header) -> Result<u64> {
    h.stamp.to_nanos().with_context(|| {
        format!(
            "header stamp {}.{:09} s is before the epoch",
            h.stamp.sec, h.stamp.nanosec
        )
    })
}

fn pose2(p: &Pose) -> Pose2 {
    let q = &p.orientation;
    pose(
        p.position.x,
        p.position.y,
        yaw_from_quaternion(q.x, q.y, q.z, q.w),
    )
}

/// A stamped pose of any of the kinds; `None` heading for a point.
fn decode_pose(kind: Kind, data: &[u8]) -> Result<(u64, String, Point, Option<f64>)> {
    let (header, p, heading) = match kind {
        Kind::PoseWithCovariance => {
            let m = PoseWithCovarianceStamped::decode(data)?;
            (m.header, m.pose.pose, true)
        }
        Kind::Pose => {
            let m = PoseStamped::decode(data)?;
            (m.header, m.pose, true)
        }
        Kind::Odometry => {
            let m = Odometry::decode(data)?;
            (m.header, m.pose.pose, true)
        }
        Kind::Point => {
            let m = PointStamped::decode(data)?;
            let p = Pose {
                position: m.point,
                ..Pose::default()
            };
            (m.header, p, false)
        }
    };
    let p2 = pose2(&p);
    Ok((
        stamp(&header)?,
        header.frame_id,
        Point::new(p.position.x, p.position.y),
        heading.then(|| p2.rotation.angle()),
    ))
}

/// The read-back record of an Alignment message of either family: posefix_msgs/msg/Alignment
/// and posefix.Alignment have the same fields.
macro_rules! alignment_record {
    ($a:expr, $stamp:expr) => {{
        let a = $a;
        AlignmentRecord {
            stamp: $stamp,
            detections: a.detections,
            pairs: a.pairs,
            transform: a.has_transform.then_some(Similarity {
                scale: a.scale,
                cos: a.cos,
                sin: a.sin,
                tx: a.tx,
                ty: a.ty,
            }),
            residual_rms: a.residual_rms,
        }
    }};
}

/// What the pass over the file keeps besides the [`RunLog`].
struct Reader<'a> {
    pose_topic: &'a str,
    truth_topic: &'a str,
    log: RunLog,
    /// Name, encoding and data of every schema.
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    roles: HashMap<u16, Vec<Role>>,
    /// The codecs of the Foxglove channels read, by channel id.
    codecs: HashMap<u16, Codec>,
    /// The decoders of Foxglove `/posefix/alignment` channels (none: JSON).
    alignment: HashMap<u16, Option<ProtoDecoder>>,
    pose_channel: bool,
    pose_frame: Option<String>,
    transforms: Vec<(u64, String, Pose2)>,
}

impl Reader<'_> {
    /// Decides once per channel id what its messages are used for.
    fn channel(&mut self, c: &mcap::records::Channel) -> Result<()> {
        let name = &self.log.name;
        let Some((schema, encoding, _)) = self.schemas.get(&c.schema_id) else {
            return Ok(());
        };
        if encoding != msg::SCHEMA_ENCODING || c.message_encoding != msg::MESSAGE_ENCODING {
            return self.foxglove_channel(c);
        }
        let kind = kind_of(schema);
        let ty = msg::normalize_type_name(schema);
        let mut roles = Vec::new();
        if c.topic == self.pose_topic {
            match kind {
                Some(k) if k != Kind::Point => roles.push(Role::Pose(k)),
                _ => bail!(
                    "{name}: channel {} is {schema}, not a pose (PoseWithCovarianceStamped, PoseStamped or Odometry)",
                    self.pose_topic
                ),
            }
            self.pose_channel = true;
        }
        if c.topic == self.truth_topic {
            match kind {
                Some(k) => roles.push(Role::Truth(k)),
                None => bail!(
                    "{name}: channel {} is {schema}, not a ground truth (PointStamped, PoseStamped, PoseWithCovarianceStamped or Odometry)",
                    self.truth_topic
                ),
            }
            self.log.truth_type = Some(ty.clone());
        }
        if c.topic == ALIGNMENT_TOPIC && ty == msg::ALIGNMENT {
            roles.push(Role::Alignment);
        }
        if c.topic == "/tf" && ty == msg::TF_MESSAGE {
            roles.push(Role::Tf);
        }
        self.roles.insert(c.id, roles);
        Ok(())
    }

    /// A channel of a Foxglove family: poses, truth and transforms by posefix's codec of the
    /// family, the alignment diagnostics by their own decoder.
    fn foxglove_channel(&mut self, c: &mcap::records::Channel) -> Result<()> {
        let name = &self.log.name;
        let (schema, encoding, data) = &self.schemas[&c.schema_id];
        let family = match encoding.as_str() {
            fx::JSON_SCHEMA_ENCODING => Family::FoxgloveJson,
            fx::PROTO_SCHEMA_ENCODING => Family::FoxgloveProtobuf,
            _ => return Ok(()),
        };
        if c.message_encoding != family.message_encoding() {
            return Ok(());
        }
        let bare = schema.strip_prefix('.').unwrap_or(schema);
        let mut roles = Vec::new();
        if c.topic == ALIGNMENT_TOPIC && bare == fx::ALIGNMENT {
            let decoder = match family {
                Family::FoxgloveProtobuf => Some(ProtoDecoder::new(bare, data)?),
                _ => None,
            };
            self.alignment.insert(c.id, decoder);
            roles.push(Role::FoxAlignment);
        }
        let read = [self.pose_topic, self.truth_topic, "/tf"].contains(&c.topic.as_str());
        let codec = match Codec::of_schema(schema, encoding, data) {
            Some(Ok(codec)) => Some(codec),
            // a channel eval does not read may have a schema posefix cannot decode
            Some(Err(r)) if read => bail!("{name}: channel {}: {}", c.topic, r.reason),
            _ => None,
        };
        let pose_kind = codec.as_ref().is_some_and(|k| {
            matches!(k.kind, MessageKind::PoseInFrame | MessageKind::PosesInFrame)
        });
        if c.topic == self.pose_topic {
            if !pose_kind {
                bail!(
                    "{name}: channel {} is {schema}, not a pose (foxglove.PoseInFrame or PosesInFrame)",
                    self.pose_topic
                );
            }
            self.pose_channel = true;
            roles.push(Role::FoxPose);
        }
        if c.topic == self.truth_topic {
            if !pose_kind {
                bail!(
                    "{name}: channel {} is {schema}, not a ground truth (foxglove.PoseInFrame or PosesInFrame)",
                    self.truth_topic
                );
            }
            self.log.truth_type = Some(bare.to_owned());
            roles.push(Role::FoxTruth);
        }
        if c.topic == "/tf" && codec.as_ref().is_some_and(|k| k.kind.is_transforms()) {
            roles.push(Role::FoxTf);
        }
        if let Some(codec) = codec {
            self.codecs.insert(c.id, codec);
        }
        self.roles.insert(c.id, roles);
        Ok(())
    }

    /// A message of a Foxglove channel, decoded by its codec.
    fn foxglove(&self, channel: u16, data: &[u8]) -> Result<Decoded> {
        let codec = &self.codecs[&channel];
        codec.decode(data, ("", "")).map_err(anyhow::Error::msg)
    }

    /// Decodes one message of a channel of interest.
    fn message(&mut self, role: Role, channel: u16, data: &[u8]) -> Result<()> {
        match role {
            Role::FoxPose | Role::FoxTruth => {
                let Decoded::Pose(p) = self.foxglove(channel, data)? else {
                    bail!("not a pose");
                };
                if role == Role::FoxPose {
                    self.pose_frame.get_or_insert(p.frame_id);
                    self.log.poses.push(TimedPose {
                        stamp: p.stamp,
                        pose: p.pose,
                    });
                } else {
                    self.log.truth.push(TruthPose {
                        stamp: p.stamp,
                        position: Point::from(p.pose.translation.vector),
                        yaw: Some(p.pose.rotation.angle()),
                    });
                }
            }
            Role::FoxTf => {
                let Decoded::Transforms(ts) = self.foxglove(channel, data)? else {
                    bail!("not transforms");
                };
                for t in ts {
                    self.transforms
                        .push((t.stamp, t.parent, t.parent_from_child));
                }
            }
            Role::FoxAlignment => {
                let a = match &self.alignment[&channel] {
                    Some(d) => d.decode_alignment(data),
                    None => json::decode_alignment(data),
                }
                .map_err(|e| anyhow::anyhow!("{e}"))?;
                let stamp = a.timestamp.to_nanos();
                self.log.alignments.push(alignment_record!(a, stamp));
            }
            Role::Pose(kind) => {
                let (s, frame, p, h) = decode_pose(kind, data)?;
                self.pose_frame.get_or_insert(frame);
                self.log.poses.push(TimedPose {
                    stamp: s,
                    pose: pose(p.x, p.y, h.unwrap_or(0.0)),
                });
            }
            Role::Truth(kind) => {
                let (s, _, position, heading) = decode_pose(kind, data)?;
                self.log.truth.push(TruthPose {
                    stamp: s,
                    position,
                    yaw: heading,
                });
            }
            Role::Alignment => {
                let a = Alignment::decode(data)?;
                let stamp = stamp(&a.header)?;
                self.log.alignments.push(alignment_record!(a, stamp));
            }
            Role::Tf => {
                for t in TfMessage::decode(data)?.transforms {
                    let r = &t.transform.rotation;
                    let p = pose(
                        t.transform.translation.x,
                        t.transform.translation.y,
                        yaw_from_quaternion(r.x, r.y, r.z, r.w),
                    );
                    self.transforms
                        .push((stamp(&t.header)?, t.header.frame_id, p));
                }
            }
        }
        Ok(())
    }

    fn topic(&self, role: Role) -> &str {
        match role {
            Role::Pose(_) | Role::FoxPose => self.pose_topic,
            Role::Truth(_) | Role::FoxTruth => self.truth_topic,
            Role::Alignment | Role::FoxAlignment => ALIGNMENT_TOPIC,
            Role::Tf | Role::FoxTf => "/tf",
        }
    }
}

/// Reads what eval and plot need from a posefix output, in one pass: the poses of
/// `pose_topic`, the truth of `truth_topic`, `/posefix/alignment`, the map→odom transforms of
/// `/tf` (those whose parent is the poses' frame) and the `landmarks.json` attachment. Fails
/// when the log has no pose channel or no poses.
pub(super) fn read_run(path: &Path, pose_topic: &str, truth_topic: &str) -> Result<RunLog> {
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
        codecs: HashMap::new(),
        alignment: HashMap::new(),
        pose_channel: false,
        pose_frame: None,
        transforms: Vec::new(),
    };
    source.for_each_record(|record| {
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
                let roles = r.roles.get(&header.channel_id).cloned().unwrap_or_default();
                for role in roles {
                    r.message(role, header.channel_id, &data).with_context(|| {
                        format!(
                            "{}: message on {} at log time {}",
                            r.log.name,
                            r.topic(role),
                            posefix::summary::seconds(header.log_time)
                        )
                    })?;
                }
            }
            Record::Attachment { header, data, .. }
                if header.name == posefix::pipeline::LANDMARKS_ATTACHMENT =>
            {
                let source = format!("<attachment {}>", header.name);
                let text = std::str::from_utf8(&data)
                    .with_context(|| format!("{}: {source} is not UTF-8", r.log.name))?;
                r.log.landmarks = Some(posefix::landmarks::parse_json(text, &source)?);
            }
            _ => {}
        }
        Ok(())
    })?;
    let mut log = r.log;
    if !r.pose_channel {
        bail!(
            "{} has no {pose_topic} channel (geometry_msgs/msg/PoseWithCovarianceStamped or foxglove.PoseInFrame, as `posefix run` writes): is it an output of posefix run? Name another pose topic with --pose TOPIC",
            log.name
        );
    }
    if log.poses.is_empty() {
        bail!("{}: no messages on {pose_topic}", log.name);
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
