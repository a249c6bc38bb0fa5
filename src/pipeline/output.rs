//! posefix's own channels: created with the first aligned scan, in the output family; each
//! aligned scan becomes a [`ScanOutput`] value, and every batch of them is encoded into the
//! messages of one chunk of posefix's own by a worker ([`encode_batch`]).

use crate::config::RunConfig;
use crate::core::geometry::Pose2;
use crate::core::model::Record;
use crate::family::encode::{ChannelIds, Frames, ScanEncoder, ScanMessages};
use crate::family::{Encoder, Family, Output, OUTPUT_CHANNELS};
use crate::io::mcap_writer::{BuiltChunk, ChunkBuilder, Compression, WriteError};
use crate::io::sink::{Sink, SinkError};
use crate::landmarks::LandmarkMap;
use mcap::records::MessageHeader;
use std::collections::HashMap;
use std::io::Write;
use std::sync::Arc;

type Result<T, E = SinkError> = std::result::Result<T, E>;

/// Scans whose new messages make one chunk of posefix's own, encoded and compressed by a
/// worker.
pub(super) const OUTPUT_BATCH: usize = 256;

/// One aligned scan's new messages, as values (encoded by [`encode_batch`]).
pub(super) struct ScanOutput {
    log_time: u64,
    stamp: u64,
    sequence: u32,
    /// Made into the output's [`Corrected`](crate::core::correct::Corrected) by the worker that
    /// encodes it.
    record: Record,
    segment: Option<crate::viz::PathSegment>,
    /// The odometry alone in the map frame.
    odometry: Pose2,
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
    encoder: Encoder,
    map_frame: String,
    odom_frame: String,
    compression: Compression,
    ids: ChannelIds,
}

/// The channels posefix writes, and the batch of scans not encoded yet.
pub(super) struct Outputs {
    channels: Option<OutputChannels>,
    batch: OutputBatch,
}

/// The channels posefix writes, created with the first result.
struct OutputChannels {
    /// Family, frames and the ids of the channels.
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

/// An aligned scan's result: the corrected pose and the odometry alone it started from, in the
/// map frame.
pub(super) struct AlignedScan {
    pub record: Record,
    pub odometry: Pose2,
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
        result: AlignedScan,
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
        let AlignedScan { record, odometry } = result;
        let position = record.map_from_child().translation.vector;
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
                let data = cx.encoder.landmarks(map, &cx.map_frame, at.stamp);
                let header = MessageHeader {
                    channel_id: cx.ids.of(Output::Landmarks),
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
            record,
            segment,
            odometry,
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

/// About what one scan's new messages take in `encoder`'s family (pose, transform, odometry,
/// alignment, detections and path; measured on simulated logs with about ten detections a
/// scan: ROS 2 1.6 KiB, Foxglove protobuf 1.5 KiB, Foxglove JSON 3.7 KiB), rounded up so that a batch's chunk is not copied to a
/// buffer twice its size on the way.
fn bytes_per_scan(encoder: Encoder) -> usize {
    match encoder {
        Encoder::Ros2 | Encoder::FoxgloveProtobuf => 2048,
        Encoder::FoxgloveJson => 4608,
    }
}

/// Encodes a batch's messages and compresses them into a chunk (on a worker): the landmark
/// map first when the batch has it, then each scan's ([`ScanEncoder::push`]).
pub(super) fn encode_batch(
    mut batch: OutputBatch,
    cx: &EncodeContext,
) -> Result<BuiltChunk, WriteError> {
    let mut chunk =
        ChunkBuilder::with_capacity(batch.scans.len() * bytes_per_scan(cx.encoder) + 4096);
    if let Some((header, data)) = &batch.landmarks {
        chunk.push(header, data);
    }
    let frames = Frames {
        map: &cx.map_frame,
        odom: &cx.odom_frame,
    };
    let mut encoder = ScanEncoder::new(cx.encoder, frames, cx.ids);
    for s in &mut batch.scans {
        let corrected = s.record.corrected();
        let scan = ScanMessages {
            log_time: s.log_time,
            stamp: s.stamp,
            sequence: s.sequence,
            corrected: &corrected,
            segment: s.segment.as_ref(),
            odometry: &s.odometry,
        };
        encoder.push(&mut chunk, &scan);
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
    let encoder = family.encoder();
    let mut schema_ids: HashMap<&str, u16> = HashMap::new();
    let mut ids = ChannelIds::default();
    for (k, channel) in OUTPUT_CHANNELS.iter().enumerate() {
        if channel.output == Output::Tf {
            if let Some(id) = tf_channel {
                ids.0[k] = id;
                continue;
            }
        }
        let name = encoder.output_type(channel.output);
        let schema_id = match schema_ids.get(name) {
            Some(&id) => id,
            None => {
                let schema = encoder.schema(name);
                let id = sink.add_schema(schema.name, schema.encoding, &schema.data)?;
                schema_ids.insert(name, id);
                id
            }
        };
        let metadata = encoder.channel_metadata(channel.latched);
        // map→odom on /tf, or where --tf-topic says
        let topic = match channel.output {
            Output::Tf => config.tf_topic.as_str(),
            _ => channel.topic,
        };
        ids.0[k] = sink.add_channel(schema_id, topic, encoder.message_encoding(), &metadata)?;
    }
    Ok(OutputChannels {
        encode: Arc::new(EncodeContext {
            encoder,
            map_frame: config.map_frame().to_owned(),
            odom_frame: config.odom_frame().to_owned(),
            compression: config.compression,
            ids,
        }),
        sequence: 0,
        last_position: None,
    })
}
