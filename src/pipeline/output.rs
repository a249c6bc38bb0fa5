//! posefix's own channels: created with the first aligned scan, in the output family; each
//! aligned scan becomes a [`ScanOutput`] value, and every batch of them is encoded into the
//! messages of one chunk of posefix's own by a worker ([`encode_batch`]).

use crate::codec::foxglove::scene::SceneUpdate;
use crate::config::RunConfig;
use crate::core::correct::Corrected;
use crate::family::foxglove as fox;
use crate::family::ros2 as fam;
use crate::family::Family;
use crate::io::mcap_writer::{BuiltChunk, ChunkBuilder, Compression};
use crate::io::sink::Sink;
use crate::landmarks::LandmarkMap;
use anyhow::Result;
use mcap::records::MessageHeader;
use std::collections::HashMap;
use std::io::Write;
use std::sync::Arc;

/// Scans whose new messages make one chunk of posefix's own, encoded and compressed by a
/// worker.
pub(super) const OUTPUT_BATCH: usize = 256;

/// One aligned scan's new messages, as values (encoded by [`encode_batch`]).
pub(super) struct ScanOutput {
    log_time: u64,
    stamp: u64,
    sequence: u32,
    corrected: Corrected,
    segment: Option<crate::viz::PathSegment>,
}

/// The new messages of a run of scans: one chunk of posefix's own.
pub(super) struct OutputBatch {
    /// The landmark map, once, in the first batch.
    landmarks: Option<(MessageHeader, Vec<u8>)>,
    scans: Vec<ScanOutput>,
}

impl OutputBatch {
    /// An empty batch with room for its [`OUTPUT_BATCH`] scans.
    fn new() -> Self {
        OutputBatch {
            landmarks: None,
            scans: Vec::with_capacity(OUTPUT_BATCH),
        }
    }

    fn is_empty(&self) -> bool {
        self.scans.is_empty() && self.landmarks.is_none()
    }
}

/// What encoding the new messages needs, shared read-only with the workers.
pub(super) struct EncodeContext {
    family: Family,
    map_frame: String,
    odom_frame: String,
    similarity: bool,
    compression: Compression,
    /// Channel ids: pose, tf, alignment, detections, path.
    pose: u16,
    tf: u16,
    alignment: u16,
    detections: u16,
    path: u16,
}

/// The channels posefix writes, and the batch of scans not encoded yet.
pub(super) struct Outputs {
    channels: Option<OutputChannels>,
    batch: OutputBatch,
}

/// The channels posefix writes, created with the first result.
struct OutputChannels {
    /// The landmark map's channel (written once, with the first result).
    landmarks: u16,
    /// Family, frames and the ids of the channels written per scan.
    encode: Arc<EncodeContext>,
    sequence: u32,
    /// The previous corrected position, where the next path segment starts.
    last_position: Option<[f64; 2]>,
}

/// A scan's place in the log, for its new messages.
pub(super) struct Stamps {
    pub log_time: u64,
    pub stamp: u64,
}

impl Outputs {
    pub(super) fn new() -> Outputs {
        Outputs {
            channels: None,
            batch: OutputBatch::new(),
        }
    }

    /// Adds an aligned scan's messages; creates the channels with the first, in `family`, on
    /// the input's `/tf` of that family when it has one (`tf_channel`). Returns a full batch.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn push<W: Write>(
        &mut self,
        at: Stamps,
        corrected: Corrected,
        landmark_map: Option<&LandmarkMap>,
        family: Family,
        tf_channel: Option<u16>,
        config: &RunConfig,
        sink: &mut Sink<W>,
    ) -> Result<Option<(OutputBatch, Arc<EncodeContext>)>> {
        if self.channels.is_none() {
            self.channels = Some(create_output_channels(sink, family, tf_channel, config)?);
        }
        let out = self.channels.as_mut().expect("created");
        let position = corrected.map_from_child.translation.vector;
        let position = [position.x, position.y];
        let segment = out
            .last_position
            .replace(position)
            .map(|from| crate::viz::PathSegment {
                id: out.sequence.saturating_sub(1),
                from,
                to: position,
            });
        out.sequence += 1;
        if out.sequence == 1 {
            if let Some(map) = landmark_map {
                let cx = &out.encode;
                let data = match cx.family {
                    Family::Ros2 => crate::viz::landmarks_ros2(map, &cx.map_frame, at.stamp),
                    family => scene_bytes(
                        family,
                        &crate::viz::landmarks_scene(map, &cx.map_frame, at.stamp),
                    ),
                };
                let header = MessageHeader {
                    channel_id: out.landmarks,
                    sequence: 1,
                    log_time: at.log_time,
                    publish_time: at.log_time,
                };
                self.batch.landmarks = Some((header, data));
            }
        }
        self.batch.scans.push(ScanOutput {
            log_time: at.log_time,
            stamp: at.stamp,
            sequence: out.sequence,
            corrected,
            segment,
        });
        Ok(if self.batch.scans.len() >= OUTPUT_BATCH {
            self.cut()
        } else {
            None
        })
    }

    /// The batch so far (none when empty), with what encoding it needs.
    pub(super) fn cut(&mut self) -> Option<(OutputBatch, Arc<EncodeContext>)> {
        let cx = Arc::clone(&self.channels.as_ref()?.encode);
        if self.batch.is_empty() {
            return None;
        }
        Some((std::mem::replace(&mut self.batch, OutputBatch::new()), cx))
    }
}

/// A SceneUpdate in the encoding of a Foxglove family.
fn scene_bytes(family: Family, update: &SceneUpdate) -> Vec<u8> {
    match family {
        Family::FoxgloveJson => crate::viz::scene_json(update),
        _ => crate::viz::scene_proto(update),
    }
}

/// Encodes a batch's messages and compresses them into a chunk (on a worker). Per scan, in this
/// order: pose, map→odom, alignment, detections, path segment (from the second scan on).
pub(super) fn encode_batch(batch: OutputBatch, cx: &EncodeContext) -> Result<BuiltChunk> {
    let mut chunk = ChunkBuilder::with_capacity(batch.scans.len() * 1536 + 4096);
    if let Some((header, data)) = &batch.landmarks {
        chunk.push(header, data);
    }
    let frames = fam::Frames {
        map: &cx.map_frame,
        odom: &cx.odom_frame,
    };
    let family = cx.family;
    let scene = |update| scene_bytes(family, &update);
    let mut detections = Vec::new();
    // the ROS 2 markers, made once per batch and set per scan
    let mut detections_marker = crate::viz::DetectionsMarker::new(frames.map);
    let mut path_marker = crate::viz::PathMarker::new(frames.map);
    for s in &batch.scans {
        let (c, stamp) = (&s.corrected, s.stamp);
        let header = |channel_id, sequence| MessageHeader {
            channel_id,
            sequence,
            log_time: s.log_time,
            publish_time: s.log_time,
        };
        detections.clear();
        detections.extend(
            c.detections_map
                .iter()
                .zip(&c.alignment.paired)
                .map(|(p, &paired)| crate::viz::Detection {
                    x: p.x,
                    y: p.y,
                    paired,
                }),
        );
        let h = |channel_id| header(channel_id, s.sequence);
        match family {
            // CDR straight into the chunk
            Family::Ros2 => {
                use crate::codec::ros2::Message as _;
                let pose = fam::pose_message(stamp, c, cx.similarity, &frames);
                chunk.push_with(&h(cx.pose), |out| pose.encode_into(out));
                let tf = fam::tf_message(stamp, c, &frames);
                chunk.push_with(&h(cx.tf), |out| tf.encode_into(out));
                let alignment = fam::alignment_message(stamp, frames.map, c);
                chunk.push_with(&h(cx.alignment), |out| alignment.encode_into(out));
                detections_marker.set(stamp, &detections);
                chunk.push_with(&h(cx.detections), |out| {
                    detections_marker.0.encode_into(out)
                });
                if let Some(seg) = &s.segment {
                    path_marker.set(stamp, seg);
                    chunk.push_with(&header(cx.path, s.sequence - 1), |out| {
                        path_marker.0.encode_into(out)
                    });
                }
            }
            _ => {
                let messages = [
                    fox::encode_pose(family, stamp, c, frames.map),
                    fox::encode_tf(family, stamp, c, frames.map, frames.odom),
                    fox::encode_alignment(family, stamp, frames.map, c),
                    scene(crate::viz::detections_scene(frames.map, stamp, &detections)),
                ];
                for (channel_id, data) in [cx.pose, cx.tf, cx.alignment, cx.detections]
                    .into_iter()
                    .zip(&messages)
                {
                    chunk.push(&h(channel_id), data);
                }
                if let Some(seg) = &s.segment {
                    let data = scene(crate::viz::path_scene(frames.map, stamp, seg));
                    chunk.push(&header(cx.path, s.sequence - 1), &data);
                }
            }
        }
    }
    chunk.finish(cx.compression)
}

/// Adds posefix's channels in `family`: pose, map→odom (on the input's `/tf` of that family
/// when it has one), diagnostics, and the landmarks, detections and path to draw.
fn create_output_channels<W: Write>(
    sink: &mut Sink<W>,
    family: Family,
    tf_channel: Option<u16>,
    config: &RunConfig,
) -> Result<OutputChannels> {
    use crate::codec::ros2 as r;
    // (topic, schema name, schema encoding, schema data, channel metadata)
    let ros2 = |topic: &str, schema: &'static str, latched: bool| {
        let data = r::definition(schema)
            .expect("posefix's own schemas are embedded")
            .into_bytes();
        (
            topic.to_owned(),
            schema,
            r::SCHEMA_ENCODING,
            std::borrow::Cow::Owned(data),
            r::ros2_channel_metadata_with(latched),
        )
    };
    let fox = |topic: &str, schema: &'static str| {
        let (encoding, data) = if schema == crate::codec::foxglove::scene::SCENE_UPDATE {
            match family {
                Family::FoxgloveProtobuf => (
                    crate::codec::foxglove::PROTO_SCHEMA_ENCODING,
                    crate::codec::foxglove::proto::schema_data(schema).expect("embedded"),
                ),
                _ => (
                    crate::codec::foxglove::JSON_SCHEMA_ENCODING,
                    crate::codec::foxglove::scene::json_schema().as_bytes(),
                ),
            }
        } else {
            fox::schema(family, schema)
        };
        (
            topic.to_owned(),
            schema,
            encoding,
            std::borrow::Cow::Borrowed(data),
            std::collections::BTreeMap::new(),
        )
    };
    let scene = crate::codec::foxglove::scene::SCENE_UPDATE;
    let specs = if family == Family::Ros2 {
        [
            ros2(
                fam::POSE_CHANNEL.topic,
                fam::POSE_CHANNEL.schema_name,
                false,
            ),
            ros2(fam::TF_CHANNEL.topic, fam::TF_CHANNEL.schema_name, false),
            ros2(
                fam::ALIGNMENT_CHANNEL.topic,
                fam::ALIGNMENT_CHANNEL.schema_name,
                false,
            ),
            ros2(crate::viz::LANDMARKS_TOPIC, r::MARKER_ARRAY, true),
            ros2(crate::viz::DETECTIONS_TOPIC, r::MARKER_ARRAY, false),
            ros2(crate::viz::PATH_TOPIC, r::MARKER_ARRAY, false),
        ]
    } else {
        [
            fox(fox::POSE_CHANNEL.topic, fox::POSE_CHANNEL.schema_name),
            fox(fox::TF_CHANNEL.topic, fox::TF_CHANNEL.schema_name),
            fox(
                fox::ALIGNMENT_CHANNEL.topic,
                fox::ALIGNMENT_CHANNEL.schema_name,
            ),
            fox(crate::viz::LANDMARKS_TOPIC, scene),
            fox(crate::viz::DETECTIONS_TOPIC, scene),
            fox(crate::viz::PATH_TOPIC, scene),
        ]
    };
    let message_encoding = if family == Family::Ros2 {
        r::MESSAGE_ENCODING
    } else {
        family.message_encoding()
    };
    let mut schema_ids: HashMap<&str, u16> = HashMap::new();
    let mut ids = [0u16; 6];
    for (k, (topic, schema, encoding, data, metadata)) in specs.iter().enumerate() {
        if k == 1 {
            if let Some(id) = tf_channel {
                ids[k] = id;
                continue;
            }
        }
        let schema_id = match schema_ids.get(schema) {
            Some(&id) => id,
            None => {
                let id = sink.add_schema(schema, encoding, data)?;
                schema_ids.insert(schema, id);
                id
            }
        };
        ids[k] = sink.add_channel(schema_id, topic, message_encoding, metadata)?;
    }
    let [pose, tf, alignment, landmarks, detections, path] = ids;
    Ok(OutputChannels {
        landmarks,
        encode: Arc::new(EncodeContext {
            family,
            map_frame: config.map_frame().to_owned(),
            odom_frame: config.odom_frame().to_owned(),
            similarity: config.similarity,
            compression: config.compression,
            pose,
            tf,
            alignment,
            detections,
            path,
        }),
        sequence: 0,
        last_position: None,
    })
}
