//! The run: one pass over the input that copies every record to the output and gathers the
//! scans (reduced in parallel to their cylinders), the odometry, the initial pose and the ground
//! truth; then the correction (a sequential fold in track mode, parallel in estimate mode); then
//! the new channels. The only place with threads: workers fill private results, and the order
//! of the output is decided here, so the bytes do not depend on the thread count.

use crate::config::{Mode, RunConfig};
use crate::correct::{correct_scan, ScanInput, Tracker};
use crate::detect::detect;
use crate::family::ros2 as fam;
use crate::family::MessageKind;
use crate::geometry::{Point, Pose2};
use crate::io::sink::Sink;
use crate::io::source::Source;
use crate::landmarks::LandmarkMap;
use crate::model::{Observation, ScanOutcome, ScanResult, StampedPose, TruthSample};
use crate::odometry::{integrate_wheels, OdomMiss, OdomSample, OdomTrack, WheelSample};
use crate::summary::{Counter, Summary};
use anyhow::{bail, Context, Result};
use mcap::records::{MessageHeader, Record};
use rayon::prelude::*;
use std::collections::{HashMap, HashSet};
use std::path::Path;

/// Scans decoded and detected per parallel batch.
const BATCH: usize = 256;
/// Name of the attachment that carries the landmark map.
pub const LANDMARKS_ATTACHMENT: &str = "landmarks.json";

/// The role a channel plays in the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Scan,
    Odometry,
    Wheels,
    InitialPose,
    Truth(MessageKind),
}

/// A scan message waiting for the parallel stage.
struct PendingScan {
    ordinal: usize,
    header: MessageHeader,
    data: Vec<u8>,
}

/// What the pass over the input gathers.
#[derive(Default)]
struct Gathered {
    observations: Vec<Observation>,
    odometry: Vec<OdomSample>,
    wheels: Vec<WheelSample>,
    initial_pose: Option<StampedPose>,
    truth: Vec<TruthSample>,
    landmarks_attachment: Option<(String, Vec<u8>)>,
    profile: String,
    had_header: bool,
    /// Existing `/tf` channel to append map→odom to.
    tf_channel: Option<u16>,
    scan_topic: Option<String>,
    odom_topic: Option<String>,
    wheel_topic: Option<String>,
}

/// Runs posefix on one log: reads `source`, writes `output`, returns the summary.
pub fn run(
    config: &RunConfig,
    landmarks: Option<LandmarkMap>,
    source: &mut Source,
    output: &Path,
) -> Result<Summary> {
    let started = std::time::Instant::now();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.threads)
        .build()
        .context("cannot start worker threads")?;
    let mut summary = Summary::new(source.name(), &output.display().to_string());

    let mut sink: Option<Sink> = None;
    let mut g = Gathered::default();
    let mut schemas: HashMap<u16, (String, String, Vec<u8>)> = HashMap::new();
    let mut roles: HashMap<u16, Role> = HashMap::new();
    let mut seen_channels: HashSet<u16> = HashSet::new();
    let mut pending: Vec<PendingScan> = Vec::new();
    let mut scan_count = 0usize;
    let detect_params = config.detect_params();

    let flush = |pending: &mut Vec<PendingScan>, g: &mut Gathered, summary: &mut Summary| {
        let decoded: Vec<Result<Observation, String>> = pool.install(|| {
            pending
                .par_iter()
                .map(|p| {
                    let scan = fam::decode_scan(&p.data).map_err(|e| e.to_string())?;
                    let cylinders = detect(&scan.ranges, &scan.beams, &detect_params);
                    Ok(Observation {
                        ordinal: p.ordinal,
                        log_time: p.header.log_time,
                        publish_time: p.header.publish_time,
                        stamp: scan.stamp,
                        frame_id: scan.frame_id,
                        cylinders,
                    })
                })
                .collect()
        });
        for (p, d) in pending.iter().zip(decoded) {
            match d {
                Ok(o) => g.observations.push(o),
                Err(e) => summary.skip_record(
                    Counter::BadScan,
                    format!(
                        "scan {} at log time {}: {e}",
                        p.ordinal,
                        crate::summary::seconds(p.header.log_time)
                    ),
                ),
            }
        }
        pending.clear();
    };

    source.for_each_record(|record| {
        match &record {
            Record::Header(h) => {
                g.profile = h.profile.clone();
                g.had_header = true;
                sink = Some(Sink::create(output, &h.profile)?);
                return Ok(());
            }
            Record::Schema { header, data } => {
                schemas.insert(
                    header.id,
                    (header.name.clone(), header.encoding.clone(), data.to_vec()),
                );
            }
            // a channel may be repeated in the summary section: decide once
            Record::Channel(c) if seen_channels.insert(c.id) => {
                if let Some(role) = choose_role(config, &mut g, c, &schemas, &mut summary) {
                    roles.insert(c.id, role);
                }
            }
            Record::Message { header, data } => {
                if let Some(&role) = roles.get(&header.channel_id) {
                    if role == Role::Scan {
                        pending.push(PendingScan {
                            ordinal: scan_count,
                            header: *header,
                            data: data.to_vec(),
                        });
                        scan_count += 1;
                        if pending.len() == BATCH {
                            flush(&mut pending, &mut g, &mut summary);
                        }
                    } else {
                        gather(config, role, header, data, &mut g, &mut summary);
                    }
                }
            }
            Record::Attachment { header, data, .. } if header.name == LANDMARKS_ATTACHMENT => {
                g.landmarks_attachment = Some((header.name.clone(), data.to_vec()));
            }
            _ => {}
        }
        let sink = sink
            .as_mut()
            .context("the input has no MCAP header record")?;
        sink.copy(&record)
    })?;
    flush(&mut pending, &mut g, &mut summary);
    let mut sink = sink.context("the input has no MCAP header record")?;

    let results = correct_all(config, landmarks, &pool, &mut g, &mut summary)?;
    if let Some(results) = &results {
        write_outputs(config, &mut sink, g.tf_channel, results)?;
        summary.add_results(results, &g.truth, config.max_odom_gap_ns());
    }
    let written = sink.finish()?;
    summary.messages_written = written.messages;
    summary.written = Some(written);
    summary.profile = g.profile;
    summary.scans = scan_count;
    summary.scan_topic = g.scan_topic;
    summary.odometry_topic = g.odom_topic.or(g.wheel_topic);
    summary.elapsed_s = started.elapsed().as_secs_f64();
    Ok(summary)
}

/// Decides what a channel is used for, by its schema and topic and the config.
fn choose_role(
    config: &RunConfig,
    g: &mut Gathered,
    c: &mcap::records::Channel,
    schemas: &HashMap<u16, (String, String, Vec<u8>)>,
    summary: &mut Summary,
) -> Option<Role> {
    let (name, encoding, data) = schemas.get(&c.schema_id)?;
    let kind = fam::kind_of(name, encoding, &c.message_encoding)?;
    let topic = c.topic.as_str();
    let wanted = |explicit: &Option<String>, taken: bool| match explicit {
        Some(t) => t == topic,
        None => !taken,
    };
    let role = match kind {
        MessageKind::LaserScan if wanted(&config.scan_topic, g.scan_topic.is_some()) => Role::Scan,
        MessageKind::LaserScan => {
            if config.scan_topic.is_none() {
                summary.warn(format!("LaserScan channel {topic} not used (scans come from {}); choose with --scan-topic", g.scan_topic.as_deref().unwrap_or("?")));
            }
            return None;
        }
        MessageKind::Odometry if wanted(&config.odom_topic, g.odom_topic.is_some()) => {
            Role::Odometry
        }
        MessageKind::JointState if wanted(&config.odom_topic, g.wheel_topic.is_some()) => {
            Role::Wheels
        }
        MessageKind::PoseWithCovarianceStamped if topic == "/initialpose" => Role::InitialPose,
        MessageKind::PointStamped | MessageKind::PoseStamped
            if config.truth_topic.as_deref().unwrap_or("/ground_truth") == topic =>
        {
            Role::Truth(kind)
        }
        MessageKind::TfMessage if topic == fam::TF_CHANNEL.topic => {
            g.tf_channel.get_or_insert(c.id);
            return None;
        }
        _ => return None,
    };
    if let Err(e) = fam::check_definition(kind, data) {
        summary.warn(format!("channel {topic}: {e}; its messages are not used"));
        return None;
    }
    match role {
        Role::Scan => g.scan_topic = Some(topic.into()),
        Role::Odometry => g.odom_topic = Some(topic.into()),
        Role::Wheels => g.wheel_topic = Some(topic.into()),
        _ => {}
    }
    Some(role)
}

/// Decodes one non-scan message of interest into the gathered inputs.
fn gather(
    config: &RunConfig,
    role: Role,
    header: &MessageHeader,
    data: &[u8],
    g: &mut Gathered,
    summary: &mut Summary,
) {
    let at = crate::summary::seconds(header.log_time);
    match role {
        Role::Odometry => match fam::decode_odometry(data) {
            Ok(o) => g.odometry.push(o),
            Err(e) => summary.skip_record(
                Counter::BadOdometry,
                format!("odometry at log time {at}: {e}"),
            ),
        },
        Role::Wheels => match fam::decode_wheels(data, &config.left_joint, &config.right_joint) {
            Ok(w) => g.wheels.push(w),
            Err(e) => summary.skip_record(
                Counter::BadOdometry,
                format!("joint state at log time {at}: {e}"),
            ),
        },
        Role::InitialPose if g.initial_pose.is_none() => {
            match fam::decode_pose_with_covariance(data) {
                Ok(p) => g.initial_pose = Some(p),
                Err(e) => summary.skip_record(
                    Counter::BadOther,
                    format!("initial pose at log time {at}: {e}"),
                ),
            }
        }
        Role::Truth(kind) => match fam::decode_truth(kind, data) {
            Ok(t) => g.truth.push(t),
            Err(e) => summary.skip_record(
                Counter::BadOther,
                format!("ground truth at log time {at}: {e}"),
            ),
        },
        Role::InitialPose | Role::Scan => {}
    }
}

/// The odometry track and the initial map→odom, then the correction of every scan.
fn correct_all(
    config: &RunConfig,
    landmarks: Option<LandmarkMap>,
    pool: &rayon::ThreadPool,
    g: &mut Gathered,
    summary: &mut Summary,
) -> Result<Option<Vec<ScanResult>>> {
    for (flag, explicit, found) in [
        ("--scan-topic", &config.scan_topic, &g.scan_topic),
        (
            "--odom-topic",
            &config.odom_topic,
            &g.odom_topic.clone().or(g.wheel_topic.clone()),
        ),
    ] {
        if let (Some(t), None) = (explicit, found) {
            bail!("{flag} {t}: the input has no channel of that topic with a type posefix reads");
        }
    }
    if g.observations.is_empty() {
        summary.warn(format!(
            "no scans in the input (no {} channel{}): copied through unchanged",
            crate::codec::ros2::LASER_SCAN,
            config
                .scan_topic
                .as_ref()
                .map(|t| format!(" on {t}"))
                .unwrap_or_default()
        ));
        return Ok(None);
    }
    let landmarks = match landmarks {
        Some(l) => l,
        None => match &g.landmarks_attachment {
            Some((name, data)) => {
                let text = std::str::from_utf8(data).with_context(|| format!("attachment {name} is not UTF-8 text"))?;
                crate::landmarks::parse_json(text, &format!("<attachment {name}>"))?
            }
            None => bail!(
                "no landmark map: give one with --landmarks FILE (JSON, CSV or the lecture's text), or attach it to the log as {LANDMARKS_ATTACHMENT}"
            ),
        },
    };
    let landmarks_map: Vec<Point> = landmarks
        .landmarks
        .iter()
        .map(|l| Point::new(l.x, l.y))
        .collect();

    let track = if !g.odometry.is_empty() {
        OdomTrack::new(std::mem::take(&mut g.odometry))
    } else {
        let mut wheels = std::mem::take(&mut g.wheels);
        wheels.sort_by_key(|w| w.stamp);
        OdomTrack::new(integrate_wheels(&wheels, &config.robot()))
    };
    if track.is_empty() {
        summary.warn("no odometry in the input (nav_msgs/msg/Odometry or sensor_msgs/msg/JointState): every scan is skipped".into());
    }
    let map_from_odom = initial_map_from_odom(config, g.initial_pose, &track);

    g.observations.sort_by_key(|o| o.stamp);
    let gap = config.max_odom_gap_ns();
    let align = config.align_params();
    let odom: Vec<Result<Pose2, OdomMiss>> = g
        .observations
        .iter()
        .map(|o| track.at(o.stamp, gap))
        .collect();
    let cylinders: Vec<Vec<Point>> = g
        .observations
        .iter()
        .map(|o| o.cylinders.iter().map(|c| c.cyl_laser).collect())
        .collect();
    let input = |i: usize, odom_from_child: Pose2| ScanInput {
        odom_from_child,
        child_from_laser: Pose2::identity(),
        cyl_laser: &cylinders[i],
    };
    let outcome = |corrected, odom_from_child: Pose2| ScanOutcome::Aligned {
        corrected,
        odometry: map_from_odom * odom_from_child,
    };
    let outcomes: Vec<ScanOutcome> = match config.mode {
        Mode::Track => {
            let mut tracker = Tracker { map_from_odom };
            odom.iter()
                .enumerate()
                .map(|(i, o)| match o {
                    Ok(p) => outcome(tracker.step(&input(i, *p), &landmarks_map, &align), *p),
                    Err(_) => ScanOutcome::NoOdometry,
                })
                .collect()
        }
        Mode::Estimate => pool.install(|| {
            odom.par_iter()
                .enumerate()
                .map(|(i, o)| match o {
                    Ok(p) => outcome(
                        correct_scan(&map_from_odom, &input(i, *p), &landmarks_map, &align),
                        *p,
                    ),
                    Err(_) => ScanOutcome::NoOdometry,
                })
                .collect()
        }),
    };
    let observations = std::mem::take(&mut g.observations);
    for (o, miss) in observations.iter().zip(&odom) {
        if let Err(miss) = miss {
            let (counter, why) = match miss {
                OdomMiss::OutOfRange => (
                    Counter::NoOdometryAround,
                    "before the first or after the last odometry message",
                ),
                OdomMiss::Gap => (
                    Counter::OdometryGap,
                    "inside a gap of the odometry longer than max_odom_gap",
                ),
            };
            summary.skip_record(
                counter,
                format!(
                    "scan {} at stamp {}: skipped, {why}",
                    o.ordinal,
                    crate::summary::seconds(o.stamp)
                ),
            );
        }
    }
    Ok(Some(
        observations
            .into_iter()
            .zip(outcomes)
            .map(|(observation, outcome)| ScanResult {
                observation,
                outcome,
            })
            .collect(),
    ))
}

/// map→odom at the start: the given initial pose of the odometry's child frame, placed at the
/// odometry pose of its stamp (the first odometry pose for `--initial-pose`).
fn initial_map_from_odom(
    config: &RunConfig,
    initial: Option<StampedPose>,
    track: &OdomTrack,
) -> Pose2 {
    let (map_from_child, stamp) = match (config.initial_pose, initial) {
        (Some([x, y, yaw]), _) => (crate::geometry::pose(x, y, yaw), None),
        (None, Some(p)) => (p.pose, Some(p.stamp)),
        (None, None) => return Pose2::identity(),
    };
    let odom_from_child = match stamp {
        Some(s) => track.at_clamped(s),
        None => track.first().map(|f| f.odom_from_child),
    };
    map_from_child * odom_from_child.unwrap_or_else(Pose2::identity).inverse()
}

/// Writes the new channels: pose, map→odom and diagnostics for every aligned scan.
fn write_outputs(
    config: &RunConfig,
    sink: &mut Sink,
    tf_channel: Option<u16>,
    results: &[ScanResult],
) -> Result<()> {
    let metadata = crate::codec::ros2::ros2_channel_metadata();
    let channel = |sink: &mut Sink, c: &fam::OutputChannel| -> Result<u16> {
        let definition = crate::codec::ros2::definition(c.schema_name)
            .expect("posefix's own schemas are embedded");
        let schema = sink.add_schema(
            c.schema_name,
            crate::codec::ros2::SCHEMA_ENCODING,
            definition.as_bytes(),
        )?;
        sink.add_channel(
            schema,
            c.topic,
            crate::codec::ros2::MESSAGE_ENCODING,
            &metadata,
        )
    };
    let pose_id = channel(sink, &fam::POSE_CHANNEL)?;
    let tf_id = match tf_channel {
        Some(id) => id,
        None => channel(sink, &fam::TF_CHANNEL)?,
    };
    let alignment_id = channel(sink, &fam::ALIGNMENT_CHANNEL)?;
    let frames = fam::Frames {
        map: &config.map_frame,
        odom: &config.odom_frame,
    };
    let mut sequence = 0u32;
    for r in results {
        let ScanOutcome::Aligned { corrected, .. } = &r.outcome else {
            continue;
        };
        sequence += 1;
        let o = &r.observation;
        let messages = [
            (
                pose_id,
                fam::encode_pose(o.stamp, corrected, config.similarity, &frames),
            ),
            (tf_id, fam::encode_tf(o.stamp, corrected, &frames)),
            (
                alignment_id,
                fam::encode_alignment(o.stamp, frames.map, corrected),
            ),
        ];
        for (channel_id, data) in messages {
            let header = MessageHeader {
                channel_id,
                sequence,
                log_time: o.log_time,
                publish_time: o.log_time,
            };
            sink.write(&header, &data)?;
        }
    }
    Ok(())
}
