//! `posefix eval`: read a posefix output back ([`read_run`], shared with `posefix plot`), then
//! [`crate::eval::evaluate`], printed as text or JSON.

use super::Outcome;
use crate::cli::EvalArgs;
use crate::codec::ros2::{
    self as msg, Alignment, Header, Message, Odometry, PointStamped, Pose, PoseStamped,
    PoseWithCovarianceStamped, TfMessage,
};
use crate::estimate::Similarity;
use crate::eval::{AlignmentRecord, EvalParams, RunLog, TimedPose, TruthPose};
use crate::geometry::{pose, yaw_from_quaternion, Point, Pose2};
use crate::io::source::Source;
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
    let evaluation = crate::eval::evaluate(&log, &params);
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

/// What the pass over the file keeps besides the [`RunLog`].
struct Reader<'a> {
    pose_topic: &'a str,
    truth_topic: &'a str,
    log: RunLog,
    schemas: HashMap<u16, (String, String)>,
    roles: HashMap<u16, Vec<Role>>,
    pose_channel: bool,
    pose_frame: Option<String>,
    transforms: Vec<(u64, String, Pose2)>,
}

impl Reader<'_> {
    /// Decides once per channel id what its messages are used for.
    fn channel(&mut self, c: &mcap::records::Channel) -> Result<()> {
        let name = &self.log.name;
        let Some((schema, encoding)) = self.schemas.get(&c.schema_id) else {
            return Ok(());
        };
        if encoding != msg::SCHEMA_ENCODING || c.message_encoding != msg::MESSAGE_ENCODING {
            return Ok(());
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

    /// Decodes one message of a channel of interest.
    fn message(&mut self, role: Role, data: &[u8]) -> Result<()> {
        match role {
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
                self.log.alignments.push(AlignmentRecord {
                    stamp: stamp(&a.header)?,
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
                });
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
            Role::Pose(_) => self.pose_topic,
            Role::Truth(_) => self.truth_topic,
            Role::Alignment => ALIGNMENT_TOPIC,
            Role::Tf => "/tf",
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
        pose_channel: false,
        pose_frame: None,
        transforms: Vec::new(),
    };
    source.for_each_record(|record| {
        match record {
            Record::Schema { header, .. } => {
                r.schemas
                    .insert(header.id, (header.name.clone(), header.encoding.clone()));
            }
            // a channel may be repeated in the summary section: decide once
            Record::Channel(c) if !r.roles.contains_key(&c.id) => r.channel(&c)?,
            Record::Message { header, data } => {
                let roles = r.roles.get(&header.channel_id).cloned().unwrap_or_default();
                for role in roles {
                    r.message(role, &data).with_context(|| {
                        format!(
                            "{}: message on {} at log time {}",
                            r.log.name,
                            r.topic(role),
                            crate::summary::seconds(header.log_time)
                        )
                    })?;
                }
            }
            Record::Attachment { header, data, .. }
                if header.name == crate::pipeline::LANDMARKS_ATTACHMENT =>
            {
                let source = format!("<attachment {}>", header.name);
                let text = std::str::from_utf8(&data)
                    .with_context(|| format!("{}: {source} is not UTF-8", r.log.name))?;
                r.log.landmarks = Some(crate::landmarks::parse_json(text, &source)?);
            }
            _ => {}
        }
        Ok(())
    })?;
    let mut log = r.log;
    if !r.pose_channel {
        bail!(
            "{} has no {pose_topic} channel (geometry_msgs/msg/PoseWithCovarianceStamped, as `posefix run` writes): is it an output of posefix run? Name another pose topic with --pose TOPIC",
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
