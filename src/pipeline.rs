//! The run: one streaming pass over the input. The only place with threads.
//!
//! ```text
//! reader ──chunk──▶ workers (rayon): decompress, parse, decode scans, detect cylinders
//!    │                                   │ results, in file order
//!    └──loose records──────────────────▶ main: copy the chunk through as it is, gather
//!                                         odometry, line scans up with it (stream), align
//!                                         (fold in track mode, parallel in estimate mode)
//!                                          │ every 256 aligned scans
//!                                          ▼
//!                                        workers: encode the new messages, compress them
//!                                         into a chunk of posefix's own
//!                                          │ written by main at a fixed place
//! ```
//!
//! Workers fill private results; the main thread consumes them in file order and writes own
//! chunks at places fixed by counts (never by which worker finished first), so the output
//! bytes do not depend on the thread count. At most a few chunks are in flight, so memory does
//! not grow with the log.

use crate::config::{Mode, RunConfig};
use crate::core::correct::{correct_scan, Corrected, ScanInput, Tracker};
use crate::core::detect::{detect, Cylinder, DetectParams};
use crate::family::foxglove as fox;
use crate::family::ros2 as fam;
use crate::family::{Codec, Decoded, Family, MessageKind, Rejected};
use crate::core::geometry::{Point, Pose2};
use crate::io::chunk;
use crate::io::mcap_writer::{
    BuiltChunk, ChunkBuilder, ChunkMessageIndex, Compression, SchemaRecord,
};
use crate::io::sink::Sink;
use crate::io::source::{Source, SummaryPeek};
use crate::landmarks::LandmarkMap;
use crate::core::model::{Observation, ScanOutcome, ScanResult};
use crate::core::odometry::OdomMiss;
use crate::core::stream::{OdomSource, Ready, Stream, StreamParams};
use crate::summary::{seconds, Counter, Summary, TrackedPosition, TruthErrors};
use crate::core::tf::{normalize_frame, TfTree};
use anyhow::{bail, Context, Result};
use mcap::records::{op, Channel, ChunkHeader, MessageHeader, Record};
use rayon::prelude::*;
use std::collections::{HashMap, HashSet, VecDeque};
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::Arc;

/// Name of the attachment that carries the landmark map.
pub const LANDMARKS_ATTACHMENT: &str = "landmarks.json";
/// Out-of-order window: a message may arrive up to this long (in log time) after messages with
/// later stamps, as in multi-writer logs.
pub const REORDER_WINDOW_NS: u64 = 1_000_000_000;
/// Scans aligned per parallel batch in estimate mode.
const ESTIMATE_BATCH: usize = 256;
/// Scans whose new messages make one chunk of posefix's own, encoded and compressed by a
/// worker.
const OUTPUT_BATCH: usize = 256;
/// An own chunk is written before the input chunk this many input chunks after the one whose
/// handling cut it, or earlier when more than [`OWN_PENDING`] wait. Long enough that the
/// chunk jobs queued before its encoding are done by then, so the main thread rarely waits
/// for it (with 2, it waited while the queue drained, and the workers then sat idle). Both are
/// counts, not timings, so where it lands does not depend on the threads.
const OWN_DELAY: u64 = 16;
/// Own chunks that may wait to be written (each holds up to 256 scans' messages).
const OWN_PENDING: usize = 16;

/// The role a channel plays in the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Scan,
    /// nav_msgs/Odometry.
    Odometry,
    /// foxglove.PoseInFrame / PosesInFrame: odometry when in the odom frame.
    PoseOdometry,
    /// tf2_msgs/TFMessage, foxglove.FrameTransform(s): the laser mount (static edges) and, when
    /// `odometry`, the odom→base odometry.
    Transforms {
        static_topic: bool,
        odometry: bool,
    },
    Wheels,
    InitialPose,
    Truth,
}

/// What a schema record means to posefix: `None` a type it does not read.
type SchemaCodec = Option<Result<Codec, Rejected>>;

/// What workers know of the channels: how to decode each one posefix reads (protobuf decoders
/// built once per schema). Shared read-only; replaced when a channel is added.
#[derive(Debug, Default, Clone)]
struct Catalog {
    schemas: HashMap<u16, SchemaCodec>,
    channels: HashMap<u16, Option<Codec>>,
    /// The channels posefix reads as the summary section declares them: for the first chunks,
    /// read before the main thread has handled the records that declare their channels, so
    /// that workers decode their messages too. The main thread uses such a message's decoding
    /// only once the data section has declared its channel and schema exactly so.
    from_summary: HashMap<u16, Codec>,
}

impl Catalog {
    fn schema_codec(schema: &SchemaRecord) -> SchemaCodec {
        Codec::of_schema(&schema.name, &schema.encoding, &schema.data)
    }

    fn channel_codec(&self, local: &HashMap<u16, SchemaCodec>, c: &Channel) -> Option<Codec> {
        let codec = local
            .get(&c.schema_id)
            .or_else(|| self.schemas.get(&c.schema_id))?
            .as_ref()?
            .as_ref()
            .ok()?;
        codec.accepts(&c.message_encoding).then(|| codec.clone())
    }
}

/// A scan reduced to what the rest of the run needs.
struct Detected {
    stamp: u64,
    frame_id: String,
    frame_from_laser: Pose2,
    cylinders: Vec<Cylinder>,
}

fn detect_scan(codec: &Codec, data: &[u8], params: &DetectParams) -> Result<Detected, String> {
    let scan = codec.decode_scan(data)?;
    let cylinders = detect(&scan.ranges, &scan.beams, params);
    Ok(Detected {
        stamp: scan.stamp,
        frame_id: scan.frame_id,
        frame_from_laser: scan.frame_from_laser,
        cylinders,
    })
}

/// A message of a channel posefix reads, decoded by a worker.
enum Decoding {
    /// A LaserScan, decoded and its cylinders detected.
    Scan(Result<Detected, String>),
    /// A message of another kind posefix reads.
    Other(Result<Decoded, String>),
}

fn decode_message(codec: &Codec, data: &[u8], params: &WorkerParams) -> Decoding {
    if codec.kind == MessageKind::LaserScan {
        Decoding::Scan(detect_scan(codec, data, &params.detect))
    } else {
        Decoding::Other(codec.decode(data, (&params.left_joint, &params.right_joint)))
    }
}

/// One record of a chunk, as the main thread needs it.
enum Item {
    Schema(SchemaRecord),
    Channel(Channel),
    /// A message of a channel posefix reads, decoded.
    Message(MessageHeader, Decoding),
    /// A message on a channel the worker did not know yet: the main thread decodes it, unless
    /// the data section confirms the summary's word for the channel, by which it was decoded.
    Raw(MessageHeader, Vec<u8>, Option<Box<Decoding>>),
}

/// What workers need to decode: the detector's parameters and the wheel joint names.
struct WorkerParams {
    detect: DetectParams,
    left_joint: String,
    right_joint: String,
}

/// A chunk as a worker returns it.
struct ChunkDone {
    /// The chunk record, to be copied through as it is.
    body: Vec<u8>,
    offset: u64,
    result: Result<(ChunkHeader, ChunkMessageIndex, Vec<Item>)>,
}

/// Worker: decompress, parse, decode and detect.
fn process_chunk(
    body: &[u8],
    catalog: &Catalog,
    params: &WorkerParams,
) -> Result<(ChunkHeader, ChunkMessageIndex, Vec<Item>)> {
    let Record::Chunk { header, data } = crate::io::source::parse_record(op::CHUNK, body)? else {
        unreachable!("a chunk opcode parses as a chunk");
    };
    // each worker keeps its decompression buffer and zstd context from chunk to chunk
    thread_local! {
        static BUFFERS: std::cell::RefCell<(Vec<u8>, Option<zstd::bulk::Decompressor<'static>>)> =
            const { std::cell::RefCell::new((Vec::new(), None)) };
    }
    BUFFERS.with_borrow_mut(|(content, zstd_context)| {
        if zstd_context.is_none() {
            *zstd_context = zstd::bulk::Decompressor::new().ok();
        }
        chunk::decompress_into(&header, &data, content, zstd_context.as_mut())?;
        let result = chunk_items(content, catalog, params);
        if content.capacity() > KEPT_BUFFER {
            *content = Vec::new(); // a huge chunk's buffer is not kept
        }
        let (index, items) = result?;
        Ok((header, index, items))
    })
}

/// Largest decompression buffer a worker keeps for the next chunk.
const KEPT_BUFFER: usize = 64 << 20;

/// Worker: the records of a decompressed chunk, decoded, with its message index.
fn chunk_items(
    content: &[u8],
    catalog: &Catalog,
    params: &WorkerParams,
) -> Result<(ChunkMessageIndex, Vec<Item>)> {
    let parsed = chunk::parse(content)?;
    let mut local_schemas = HashMap::new();
    let mut local_channels = HashMap::new();
    let mut items = Vec::with_capacity(parsed.records.len());
    for record in parsed.records {
        match record {
            Record::Schema { header, data } => {
                let s = SchemaRecord {
                    id: header.id,
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                };
                local_schemas.insert(s.id, Catalog::schema_codec(&s));
                items.push(Item::Schema(s));
            }
            Record::Channel(c) => {
                local_channels.insert(c.id, catalog.channel_codec(&local_schemas, &c));
                items.push(Item::Channel(c));
            }
            Record::Message { header: h, data } => {
                match local_channels
                    .get(&h.channel_id)
                    .or_else(|| catalog.channels.get(&h.channel_id))
                {
                    Some(Some(codec)) => {
                        items.push(Item::Message(h, decode_message(codec, &data, params)))
                    }
                    None => {
                        let early = catalog
                            .from_summary
                            .get(&h.channel_id)
                            .map(|codec| Box::new(decode_message(codec, &data, params)));
                        items.push(Item::Raw(h, data.into_owned(), early))
                    }
                    Some(None) => {}
                }
            }
            _ => {}
        }
    }
    Ok((parsed.index, items))
}

/// A record in the order the main thread handles them.
enum Pending {
    Loose {
        opcode: u8,
        body: Vec<u8>,
        offset: u64,
    },
    Chunk(Receiver<ChunkDone>),
    /// A chunk processed on the main thread (`--threads 1`: no worker at all).
    Done(ChunkDone),
    /// The number of entries of a message index record (which follows its chunk).
    Indexed(u64),
}

/// The main thread's state.
struct Run<'a> {
    config: &'a RunConfig,
    pool: &'a rayon::ThreadPool,
    output: &'a Path,
    peek: Option<SummaryPeek>,
    sink: Option<Sink>,
    summary: Summary,
    /// The map as given (ids, diameters), for the landmark markers.
    landmark_map: Option<LandmarkMap>,
    /// The warning of the last damaged chunk and the messages its index counted so far.
    bad_chunk: Option<(usize, u64)>,
    catalog: Arc<Catalog>,
    /// The summary section's channels, each with its schema record.
    summary_channels: HashMap<u16, (Channel, Option<SchemaRecord>)>,
    /// The channels the data section declared as the summary does.
    confirmed_from_summary: HashSet<u16>,
    schemas: HashMap<u16, SchemaRecord>,
    seen_channels: HashSet<u16>,
    roles: HashMap<u16, Role>,
    scan_topic: Option<String>,
    odom_topic: Option<String>,
    wheel_topic: Option<String>,
    /// The Foxglove pose channel used as odometry (the first with a pose in the odom frame).
    pose_channel: Option<(u16, String)>,
    /// The first topic with an odom→base transform.
    tf_odom_topic: Option<String>,
    /// Whether `--odom-topic` named a channel posefix reads.
    explicit_odom_found: bool,
    /// Family of the scans' channel.
    scan_family: Option<Family>,
    /// Topics of the channels, by id.
    topics: HashMap<u16, String>,
    /// The input's `/tf` channel per family, to append map→odom to.
    tf_channels: HashMap<Family, u16>,
    /// The static frame tree (laser mount).
    tree: TfTree,
    mount_warned: bool,
    /// The Foxglove truth and initial-pose channels warned of a pose outside the map frame.
    off_map_warned: HashSet<u16>,
    landmarks: Option<Vec<Point>>,
    stream: Stream,
    tracker: Option<Tracker>,
    initial_map_from_odom: Pose2,
    outputs: Option<OutputChannels>,
    /// Aligned scans whose messages are not encoded yet, and the landmark map's message.
    batch: OutputBatch,
    /// Own chunks cut but not written yet, in order, with the input chunk they go before.
    own_chunks: VecDeque<(u64, OwnChunk)>,
    /// Input chunks handled so far.
    input_chunks: u64,
    truth_errors: TruthErrors,
    profile: String,
}

/// One aligned scan's new messages, as values (encoded by [`encode_batch`]).
struct ScanOutput {
    log_time: u64,
    stamp: u64,
    sequence: u32,
    corrected: Corrected,
    segment: Option<crate::viz::PathSegment>,
}

/// The new messages of a run of scans: one chunk of posefix's own.
struct OutputBatch {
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
}

/// A chunk of posefix's own: built where it was cut (one thread) or coming from a worker.
enum OwnChunk {
    Ready(Result<BuiltChunk>),
    Pending(Receiver<Result<BuiltChunk>>),
}

/// What encoding the new messages needs, shared read-only with the workers.
struct EncodeContext {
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

/// A SceneUpdate in the encoding of a Foxglove family.
fn scene_bytes(family: Family, update: &crate::codec::foxglove::scene::SceneUpdate) -> Vec<u8> {
    match family {
        Family::FoxgloveJson => crate::viz::scene_json(update),
        _ => crate::viz::scene_proto(update),
    }
}

/// Worker: encodes a batch's messages and compresses them into a chunk. Per scan, in this
/// order: pose, map→odom, alignment, detections, path segment (from the second scan on).
fn encode_batch(batch: OutputBatch, cx: &EncodeContext) -> Result<BuiltChunk> {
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

/// Runs posefix on one log: reads `source`, writes `output`, returns the summary.
pub fn run(
    config: &RunConfig,
    landmarks: Option<LandmarkMap>,
    source: &mut Source,
    output: &Path,
) -> Result<Summary> {
    run_with(config, landmarks, None, source, output)
}

/// [`run`], with what the input's summary says up front (ids in use, the landmark attachment).
pub fn run_with(
    config: &RunConfig,
    landmarks: Option<LandmarkMap>,
    peek: Option<SummaryPeek>,
    source: &mut Source,
    output: &Path,
) -> Result<Summary> {
    let started = std::time::Instant::now();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.threads)
        .build()
        .context("cannot start worker threads")?;
    let max_in_flight = 2 * pool.current_num_threads() + 2;
    // one thread: chunks are processed where they are read, in order
    let inline = pool.current_num_threads() == 1;
    let mut run = Run::new(config, &pool, output, peek, source.name());
    if let Some(l) = landmarks {
        run.set_landmarks(l);
    }
    if run.landmarks.is_none() {
        if let Some(bytes) = run.peek.as_mut().and_then(|p| p.attachment.take()) {
            run.set_landmarks(parse_landmarks_attachment(&bytes)?);
        }
    }

    let params = Arc::new(WorkerParams {
        detect: config.detect_params(),
        left_joint: config.left_joint.clone(),
        right_joint: config.right_joint.clone(),
    });
    let mut queue: VecDeque<Pending> = VecDeque::new();
    let mut chunks_queued = 0usize;
    let mut progress = config
        .progress
        .then(|| crate::progress::Progress::new(source.len));
    let stopped = source.for_each_raw(|opcode, body, offset| {
        if let Some(p) = progress.as_mut() {
            p.update(offset, run.summary.scans);
        }
        match opcode {
            op::CHUNK if inline => {
                let result = process_chunk(body, &run.catalog, &params);
                queue.push_back(Pending::Done(ChunkDone {
                    body: std::mem::take(body),
                    offset,
                    result,
                }));
            }
            op::CHUNK => {
                let (tx, rx) = sync_channel(1);
                let body = std::mem::take(body);
                let catalog = Arc::clone(&run.catalog);
                let params = Arc::clone(&params);
                pool.spawn(move || {
                    let result = process_chunk(&body, &catalog, &params);
                    let _ = tx.send(ChunkDone {
                        body,
                        offset,
                        result,
                    });
                });
                queue.push_back(Pending::Chunk(rx));
            }
            // indexes, statistics and framing are rebuilt for the new file
            // its entries say how many messages a damaged chunk held
            op::MESSAGE_INDEX => {
                queue.push_back(Pending::Indexed(body.len().saturating_sub(6) as u64 / 16))
            }
            op::CHUNK_INDEX
            | op::ATTACHMENT_INDEX
            | op::METADATA_INDEX
            | op::STATISTICS
            | op::SUMMARY_OFFSET
            | op::DATA_END
            | op::FOOTER => {}
            _ => queue.push_back(Pending::Loose {
                opcode,
                body: std::mem::take(body),
                offset,
            }),
        }
        // only chunks count: the message indexes after each chunk must not crowd them out of
        // the queue, or the workers would run dry
        if opcode == op::CHUNK {
            chunks_queued += 1;
        }
        while chunks_queued > max_in_flight || queue.len() > 64 * max_in_flight {
            let next = queue.pop_front().expect("a queued record");
            if matches!(next, Pending::Chunk(_) | Pending::Done(_)) {
                chunks_queued -= 1;
            }
            run.handle(next)?;
        }
        Ok(())
    })?;
    while let Some(next) = queue.pop_front() {
        run.handle(next)?;
    }
    if let Some(p) = &progress {
        p.finish();
    }
    if let Some(why) = stopped {
        if run.sink.is_none() {
            // cut before the header record was complete: an empty but valid output
            run.sink = Some(Sink::create(output, "")?);
        }
        run.summary
            .warn(format!("{why}; the output holds everything before it"));
    }
    let mut summary = run.finish()?;
    summary.elapsed_s = started.elapsed().as_secs_f64();
    Ok(summary)
}

fn points_of(map: &LandmarkMap) -> Vec<Point> {
    map.landmarks.iter().map(|l| Point::new(l.x, l.y)).collect()
}

fn parse_landmarks_attachment(data: &[u8]) -> Result<LandmarkMap> {
    let source = format!("<attachment {LANDMARKS_ATTACHMENT}>");
    let text = std::str::from_utf8(data).with_context(|| format!("{source} is not UTF-8 text"))?;
    Ok(crate::landmarks::parse_json(text, &source)?)
}

impl<'a> Run<'a> {
    fn new(
        config: &'a RunConfig,
        pool: &'a rayon::ThreadPool,
        output: &'a Path,
        peek: Option<SummaryPeek>,
        input: &str,
    ) -> Self {
        let (mut catalog, mut summary_channels) = (Catalog::default(), HashMap::new());
        if let Some(p) = &peek {
            let mut schemas: HashMap<u16, &SchemaRecord> = HashMap::new();
            for s in &p.schemas {
                schemas.entry(s.id).or_insert(s);
            }
            let codecs = schemas
                .iter()
                .map(|(&id, s)| (id, Catalog::schema_codec(s)))
                .collect();
            for c in &p.channels {
                if summary_channels.contains_key(&c.id) {
                    continue; // the first record of an id counts, as in the data section
                }
                if let Some(codec) = catalog.channel_codec(&codecs, c) {
                    catalog.from_summary.insert(c.id, codec);
                }
                let schema = schemas.get(&c.schema_id).map(|s| (*s).clone());
                summary_channels.insert(c.id, (c.clone(), schema));
            }
        }
        let stream = Stream::new(StreamParams {
            window: REORDER_WINDOW_NS,
            max_gap: config.max_odom_gap_ns(),
            robot: config.robot(),
        });
        Run {
            config,
            pool,
            output,
            peek,
            sink: None,
            landmark_map: None,
            bad_chunk: None,
            summary: Summary::new(input, &output.display().to_string()),
            catalog: Arc::new(catalog),
            summary_channels,
            confirmed_from_summary: HashSet::new(),
            schemas: HashMap::new(),
            seen_channels: HashSet::new(),
            roles: HashMap::new(),
            scan_topic: None,
            odom_topic: None,
            wheel_topic: None,
            pose_channel: None,
            tf_odom_topic: None,
            explicit_odom_found: false,
            scan_family: None,
            topics: HashMap::new(),
            tf_channels: HashMap::new(),
            tree: TfTree::new(),
            mount_warned: false,
            off_map_warned: HashSet::new(),
            landmarks: None,
            stream,
            tracker: None,
            initial_map_from_odom: Pose2::identity(),
            outputs: None,
            batch: OutputBatch::new(),
            own_chunks: VecDeque::new(),
            input_chunks: 0,
            truth_errors: TruthErrors::new(config.max_odom_gap_ns()),
            profile: String::new(),
        }
    }

    /// Completes the warning of a damaged chunk with the messages its index listed.
    fn report_bad_chunk(&mut self) {
        if let Some((warning, count)) = self.bad_chunk.take() {
            if count > 0 {
                self.summary.warnings[warning] +=
                    &format!(" ({count} messages lost, by its message index)");
            }
        }
    }

    fn set_landmarks(&mut self, map: LandmarkMap) {
        self.landmarks = Some(points_of(&map));
        self.landmark_map = Some(map);
    }

    fn sink(&mut self) -> Result<&mut Sink> {
        self.sink
            .as_mut()
            .context("the input has no MCAP header record before its other records")
    }

    fn handle(&mut self, pending: Pending) -> Result<()> {
        if let Pending::Indexed(n) = pending {
            if let Some((_, count)) = self.bad_chunk.as_mut() {
                *count += n;
            }
            return Ok(());
        }
        self.report_bad_chunk();
        match pending {
            Pending::Loose {
                opcode,
                body,
                offset,
            } => self.handle_loose(opcode, &body, offset)?,
            Pending::Chunk(rx) => {
                let done = rx.recv().context("a worker thread died")?;
                self.handle_chunk(done)?;
            }
            Pending::Done(done) => self.handle_chunk(done)?,
            Pending::Indexed(_) => unreachable!("handled above"),
        }
        self.pump(false)
    }

    fn handle_loose(&mut self, opcode: u8, body: &[u8], offset: u64) -> Result<()> {
        let record = match crate::io::source::parse_record(opcode, body) {
            Ok(r) => r,
            Err(e) => {
                self.summary.skip_record(
                    Counter::BadOther,
                    format!("record with opcode 0x{opcode:02x} before byte {offset}: {e}; skipped"),
                );
                return Ok(());
            }
        };
        match &record {
            Record::Header(h) => {
                self.profile = h.profile.clone();
                let mut sink = Sink::create(self.output, &h.profile)?;
                if let Some(p) = &self.peek {
                    let (schema, channel) = p.max_ids();
                    sink.reserve_ids(schema, channel);
                }
                self.sink = Some(sink);
                return Ok(());
            }
            Record::Schema { header, data } => {
                self.add_schema(SchemaRecord {
                    id: header.id,
                    name: header.name.clone(),
                    encoding: header.encoding.clone(),
                    data: data.to_vec(),
                });
            }
            Record::Channel(c) => self.add_channel(c),
            Record::Message { header, data } => {
                if !self.config.only_new {
                    self.sink()?.copy_record(opcode, body, &record)?;
                }
                self.handle_message(header, data, None);
                return Ok(());
            }
            Record::Attachment { header, data, .. }
                if header.name == LANDMARKS_ATTACHMENT && self.landmarks.is_none() =>
            {
                self.set_landmarks(parse_landmarks_attachment(data)?);
            }
            _ => {}
        }
        if self.config.only_new {
            return Ok(());
        }
        self.sink()?.copy_record(opcode, body, &record)
    }

    fn handle_chunk(&mut self, done: ChunkDone) -> Result<()> {
        self.write_due_own_chunks()?;
        self.input_chunks += 1;
        let (header, index, items) = match done.result {
            Ok(r) => r,
            Err(e) => {
                let why = format!("chunk at byte {}: {e:#}; skipped", done.offset);
                if self.config.strict {
                    bail!("{why}");
                }
                let before = self.summary.warnings.len();
                self.summary.skip_record(Counter::BadChunk, why);
                self.bad_chunk = (self.summary.warnings.len() > before).then_some((before, 0));
                return Ok(());
            }
        };
        for item in items {
            match item {
                Item::Schema(s) => {
                    if !self.config.only_new {
                        self.sink()?.note_schema(s.clone())?;
                    }
                    self.add_schema(s);
                }
                Item::Channel(c) => {
                    if !self.config.only_new {
                        self.sink()?.note_channel(c.clone())?;
                    }
                    self.add_channel(&c);
                }
                Item::Message(h, Decoding::Scan(detected)) => {
                    if self.roles.get(&h.channel_id) == Some(&Role::Scan) {
                        self.push_scan(&h, detected);
                    }
                }
                Item::Message(h, Decoding::Other(decoded)) => self.apply_decoded(&h, decoded),
                Item::Raw(h, data, early) => self.handle_message(&h, &data, early),
            }
        }
        self.stream.advance(header.message_end_time);
        if self.config.only_new {
            return Ok(());
        }
        self.sink()?.copy_chunk(&header, &done.body, &index)
    }

    fn add_schema(&mut self, s: SchemaRecord) {
        if !self.catalog.schemas.contains_key(&s.id) {
            let codec = Catalog::schema_codec(&s);
            Arc::make_mut(&mut self.catalog).schemas.insert(s.id, codec);
        }
        self.schemas.entry(s.id).or_insert(s);
    }

    /// Decides what a channel is used for (once per id: channels are repeated in summaries).
    fn add_channel(&mut self, c: &Channel) {
        if !self.seen_channels.insert(c.id) {
            return;
        }
        if let Some((channel, schema)) = self.summary_channels.get(&c.id) {
            if channel == c && schema.as_ref() == self.schemas.get(&c.schema_id) {
                self.confirmed_from_summary.insert(c.id);
            }
        }
        let codec = self.catalog.channel_codec(&HashMap::new(), c);
        Arc::make_mut(&mut self.catalog)
            .channels
            .insert(c.id, codec);
        self.topics.insert(c.id, c.topic.clone());
        if let Some(role) = self.choose_role(c) {
            self.roles.insert(c.id, role);
        }
    }

    fn choose_role(&mut self, c: &Channel) -> Option<Role> {
        let (family, kind, rejected) = match self.catalog.schemas.get(&c.schema_id)? {
            None => return None,
            Some(Ok(codec)) => (codec.family, codec.kind, None),
            Some(Err(r)) => (r.family, r.kind, Some(r.reason.clone())),
        };
        if c.message_encoding != family.message_encoding() {
            if kind == MessageKind::LaserScan {
                self.summary.warn(format!(
                    "channel {}: message encoding `{}` is not `{}` (the encoding of its {} schema); its scans are not used",
                    c.topic,
                    c.message_encoding,
                    family.message_encoding(),
                    self.schemas.get(&c.schema_id).map_or("", |s| s.encoding.as_str())
                ));
            }
            return None;
        }
        let topic = c.topic.as_str();
        let config = self.config;
        let wanted = |explicit: &Option<String>, taken: bool| match explicit {
            Some(t) => t == topic,
            None => !taken,
        };
        let odom_explicit = config.odom_topic.as_deref();
        let role = match kind {
            MessageKind::LaserScan if wanted(&config.scan_topic, self.scan_topic.is_some()) => {
                Role::Scan
            }
            MessageKind::LaserScan => {
                if config.scan_topic.is_none() {
                    let used = self.scan_topic.as_deref().unwrap_or("?");
                    self.summary.warn(format!("LaserScan channel {topic} not used (scans come from {used}); choose with --scan-topic"));
                }
                return None;
            }
            MessageKind::Odometry if wanted(&config.odom_topic, self.odom_topic.is_some()) => {
                Role::Odometry
            }
            // Foxglove has no types of their own for these: a pose in the map frame on their
            // topics (the odometry's topic, when named, is odometry)
            MessageKind::PoseInFrame if odom_explicit != Some(topic) && topic == "/initialpose" => {
                Role::InitialPose
            }
            MessageKind::PoseInFrame
                if odom_explicit != Some(topic)
                    && config.truth_topic.as_deref().unwrap_or("/ground_truth") == topic =>
            {
                Role::Truth
            }
            MessageKind::PoseInFrame | MessageKind::PosesInFrame
                if odom_explicit.is_none_or(|t| t == topic) =>
            {
                Role::PoseOdometry
            }
            MessageKind::JointState if wanted(&config.odom_topic, self.wheel_topic.is_some()) => {
                Role::Wheels
            }
            MessageKind::PoseWithCovarianceStamped if topic == "/initialpose" => Role::InitialPose,
            MessageKind::PointStamped | MessageKind::PoseStamped
                if config.truth_topic.as_deref().unwrap_or("/ground_truth") == topic =>
            {
                Role::Truth
            }
            k if k.is_transforms() => {
                let static_topic = normalize_frame(topic) == "tf_static";
                if rejected.is_none()
                    && topic == fam::TF_CHANNEL.topic
                    && matches!(k, MessageKind::TfMessage | MessageKind::FrameTransform)
                {
                    self.tf_channels.entry(family).or_insert(c.id);
                }
                Role::Transforms {
                    static_topic,
                    odometry: !static_topic && odom_explicit.is_none_or(|t| t == topic),
                }
            }
            _ => return None,
        };
        if let Some(reason) = rejected {
            self.summary.warn(format!(
                "channel {topic}: {reason}; its messages are not used"
            ));
            return None;
        }
        if odom_explicit == Some(topic)
            && matches!(
                role,
                Role::Odometry | Role::PoseOdometry | Role::Wheels | Role::Transforms { .. }
            )
        {
            self.explicit_odom_found = true;
        }
        match role {
            Role::Scan => {
                self.scan_topic = Some(topic.into());
                self.scan_family = Some(family);
            }
            Role::Odometry => self.odom_topic = Some(topic.into()),
            Role::Wheels => self.wheel_topic = Some(topic.into()),
            _ => {}
        }
        Some(role)
    }

    fn push_scan(&mut self, h: &MessageHeader, detected: Result<Detected, String>) {
        let ordinal = self.summary.scans;
        self.summary.scans += 1;
        match detected {
            Ok(d) => self.stream.push_scan(Observation {
                ordinal,
                log_time: h.log_time,
                publish_time: h.publish_time,
                stamp: d.stamp,
                frame_id: d.frame_id,
                frame_from_laser: d.frame_from_laser,
                cylinders: d.cylinders,
            }),
            Err(e) => self.summary.skip_record(
                Counter::BadScan,
                format!("scan {ordinal} at log time {}: {e}", seconds(h.log_time)),
            ),
        }
    }

    /// Decodes one message of a channel posefix reads, unless a worker has (`early`, by the
    /// summary's word for the channel): that decoding is used once the data section has declared
    /// the channel and its schema as the summary does, so the codec is the one used here.
    fn handle_message(&mut self, h: &MessageHeader, data: &[u8], early: Option<Box<Decoding>>) {
        self.stream.advance(h.log_time);
        let Some(&role) = self.roles.get(&h.channel_id) else {
            return;
        };
        let Some(Some(codec)) = self.catalog.channels.get(&h.channel_id).cloned() else {
            return;
        };
        let early = early.filter(|_| self.confirmed_from_summary.contains(&h.channel_id));
        let config = self.config;
        match (role, early.map(|e| *e)) {
            (Role::Scan, Some(Decoding::Scan(detected))) => self.push_scan(h, detected),
            (Role::Scan, _) => {
                let detected = detect_scan(&codec, data, &config.detect_params());
                self.push_scan(h, detected);
            }
            (_, Some(Decoding::Other(decoded))) => self.apply_decoded(h, decoded),
            _ => {
                let decoded = codec.decode(data, (&config.left_joint, &config.right_joint));
                self.apply_decoded(h, decoded);
            }
        }
    }

    /// Feeds one decoded message of a channel posefix reads into the run, by the channel's role.
    fn apply_decoded(&mut self, h: &MessageHeader, decoded: Result<Decoded, String>) {
        self.stream.advance(h.log_time);
        let Some(&role) = self.roles.get(&h.channel_id) else {
            return;
        };
        let at = || seconds(h.log_time);
        let config = self.config;
        let decoded = match decoded {
            Ok(d) => d,
            Err(e) => {
                let (counter, what) = match role {
                    Role::Odometry | Role::PoseOdometry => (Counter::BadOdometry, "odometry"),
                    Role::Wheels => (Counter::BadOdometry, "joint state"),
                    Role::Transforms { .. } => (Counter::BadOther, "transforms"),
                    Role::InitialPose => (Counter::BadOther, "initial pose"),
                    _ => (Counter::BadOther, "ground truth"),
                };
                self.summary
                    .skip_record(counter, format!("{what} at log time {}: {e}", at()));
                return;
            }
        };
        match (role, decoded) {
            (Role::Odometry, Decoded::Odometry(o)) => self.stream.push_odometry(o),
            (Role::PoseOdometry, Decoded::Pose(p)) => {
                if p.frame_id != config.odom_frame() {
                    return; // a pose in another frame is not odometry
                }
                let id = h.channel_id;
                let (used, _) = self
                    .pose_channel
                    .get_or_insert_with(|| (id, self.topics.get(&id).cloned().unwrap_or_default()));
                if *used == id {
                    self.stream.push_odometry(crate::core::odometry::OdomSample {
                        stamp: p.stamp,
                        odom_from_child: p.pose,
                    });
                }
            }
            (Role::Wheels, Decoded::Wheels(w)) => self.stream.push_wheels(w),
            (
                Role::Transforms {
                    static_topic,
                    odometry,
                },
                Decoded::Transforms(ts),
            ) => {
                let (map, odom, base) =
                    (config.map_frame(), config.odom_frame(), config.base_frame());
                for t in ts {
                    if !static_topic && t.parent == odom && t.child == base {
                        if odometry {
                            if self.tf_odom_topic.is_none() {
                                self.tf_odom_topic = self.topics.get(&h.channel_id).cloned();
                            }
                            self.stream.push_tf_odometry(crate::core::odometry::OdomSample {
                                stamp: t.stamp,
                                odom_from_child: t.parent_from_child,
                            });
                        }
                    } else if static_topic
                        || ![map, odom].iter().any(|f| *f == t.parent || *f == t.child)
                    {
                        self.tree.insert(&t.parent, &t.child, t.parent_from_child);
                    }
                }
            }
            (Role::InitialPose, Decoded::InitialPose(p)) => self.initial_pose(p, h.log_time),
            (Role::Truth, Decoded::Truth(t)) => self.stream.push_truth(t),
            (Role::InitialPose | Role::Truth, Decoded::Pose(p)) => {
                if p.frame_id != config.map_frame() {
                    if self.off_map_warned.insert(h.channel_id) {
                        let topic = self.topics.get(&h.channel_id).cloned().unwrap_or_default();
                        self.summary.warn(format!(
                            "{topic}: a pose in frame `{}`, not in the map frame `{}`, at log time {}: its poses in other frames are not used",
                            p.frame_id,
                            config.map_frame(),
                            at()
                        ));
                    }
                } else if role == Role::Truth {
                    self.stream.push_truth(crate::core::model::TruthSample {
                        stamp: p.stamp,
                        position: p.pose.translation.vector.into(),
                    });
                } else {
                    let p = crate::core::model::StampedPose {
                        stamp: p.stamp,
                        pose: p.pose,
                    };
                    self.initial_pose(p, h.log_time);
                }
            }
            _ => {}
        }
    }

    fn initial_pose(&mut self, p: crate::core::model::StampedPose, log_time: u64) {
        if self.tracker.is_some() && self.stream.initial_pose().is_none() {
            self.summary.warn(format!(
                "initial pose at log time {} came after the first scans were aligned: not used",
                seconds(log_time)
            ));
        }
        self.stream.push_initial_pose(p);
    }

    /// Pose of the scan's origin in the odometry's child frame: the static mount from the frame
    /// tree (base frame → the scan's frame), then the scan's own origin in its frame. With wheel
    /// odometry the tracked frame is the scanner itself, as in the lecture.
    fn mount(&mut self, o: &Observation) -> Pose2 {
        if matches!(self.stream.odom_source(), Some(OdomSource::Wheels) | None)
            || o.frame_id.is_empty()
        {
            return o.frame_from_laser;
        }
        match self.tree.lookup(self.config.base_frame(), &o.frame_id) {
            Ok(base_from_frame) => base_from_frame * o.frame_from_laser,
            Err(e) => {
                if !self.tree.is_empty() && !self.mount_warned {
                    self.mount_warned = true;
                    self.summary.warn(format!(
                        "laser frame `{}`: {e} (base frame `{}`); the laser is taken to sit at the base frame",
                        o.frame_id,
                        self.config.base_frame()
                    ));
                }
                o.frame_from_laser
            }
        }
    }

    /// map→odom at the start: the given initial pose of the odometry's child frame, placed at
    /// the odometry pose of its stamp (the first odometry pose for `--initial-pose`).
    fn start_tracker(&mut self) {
        let initial = self.stream.initial_pose();
        let (map_from_child, odom_from_child) = match (self.config.initial_pose, initial) {
            (Some([x, y, yaw]), _) => (crate::core::geometry::pose(x, y, yaw), self.stream.first_odom()),
            (None, Some(p)) => (p.pose, self.stream.odom_at_initial_pose()),
            (None, None) => (Pose2::identity(), None),
        };
        let map_from_odom = match (
            self.config.initial_pose.is_some() || initial.is_some(),
            odom_from_child,
        ) {
            (false, _) => Pose2::identity(),
            (true, o) => map_from_child * o.unwrap_or_else(Pose2::identity).inverse(),
        };
        self.initial_map_from_odom = map_from_odom;
        self.tracker = Some(Tracker { map_from_odom });
    }

    /// Aligns the scans the stream releases and writes their results.
    fn pump(&mut self, end: bool) -> Result<()> {
        if self.landmarks.is_none() && !end {
            return Ok(()); // the map may still come as an attachment
        }
        let ready = self.stream.release(end);
        for t in self.stream.drain_truth() {
            self.truth_errors.push_truth(t);
        }
        if ready.is_empty() {
            return Ok(());
        }
        let Some(landmarks) = self.landmarks.take() else {
            bail!(
                "no landmark map: give one with --landmarks FILE (JSON, CSV or the lecture's text), or attach it to the log as {LANDMARKS_ATTACHMENT}"
            );
        };
        if self.tracker.is_none() {
            self.start_tracker();
        }
        let results = self.align(ready, &landmarks);
        self.landmarks = Some(landmarks);
        for r in results {
            self.write_result(r)?;
        }
        Ok(())
    }

    fn align(&mut self, ready: Vec<Ready>, landmarks: &[Point]) -> Vec<ScanResult> {
        let align = self.config.align_params();
        let start = self.initial_map_from_odom;
        let mounts: Vec<Pose2> = ready.iter().map(|r| self.mount(&r.observation)).collect();
        let ready: Vec<(Ready, Pose2)> = ready.into_iter().zip(mounts).collect();
        let cylinders = |r: &Ready| -> crate::core::correct::Points {
            r.observation
                .cylinders
                .iter()
                .map(|c| c.cyl_laser)
                .collect()
        };
        let one = |map_from_odom: &Pose2,
                   (r, child_from_laser): &(Ready, Pose2)|
         -> Option<(Corrected, Pose2)> {
            let odom_from_child = r.odom_from_child.ok()?;
            let cyl = cylinders(r);
            let input = ScanInput {
                odom_from_child,
                child_from_laser: *child_from_laser,
                cyl_laser: &cyl,
            };
            Some((
                correct_scan(map_from_odom, &input, landmarks, &align),
                start * odom_from_child,
            ))
        };
        let outcomes: Vec<Option<(Corrected, Pose2)>> = match self.config.mode {
            Mode::Track => {
                let tracker = self.tracker.as_mut().expect("started");
                ready
                    .iter()
                    .map(|r| {
                        let out = one(&tracker.map_from_odom, r);
                        if let Some((c, _)) = &out {
                            tracker.map_from_odom = c.map_from_odom;
                        }
                        out
                    })
                    .collect()
            }
            Mode::Estimate => self.pool.install(|| {
                ready
                    .par_iter()
                    .with_min_len(ESTIMATE_BATCH / 8)
                    .map(|r| one(&start, r))
                    .collect()
            }),
        };
        ready
            .into_iter()
            .zip(outcomes)
            .map(|((r, _), out)| {
                let outcome = match (out, r.odom_from_child) {
                    (Some((corrected, odometry)), _) => ScanOutcome::Aligned {
                        corrected,
                        odometry,
                    },
                    (None, Err(miss)) => ScanOutcome::NoOdometry(miss),
                    (None, Ok(_)) => unreachable!("aligned whenever there is odometry"),
                };
                ScanResult {
                    observation: r.observation,
                    outcome,
                }
            })
            .collect()
    }

    fn write_result(&mut self, r: ScanResult) -> Result<()> {
        let o = r.observation;
        let corrected = match r.outcome {
            ScanOutcome::Aligned {
                corrected,
                odometry,
            } => {
                self.summary.tally(&corrected);
                self.truth_errors.push_position(TrackedPosition {
                    stamp: o.stamp,
                    corrected: Point::from(corrected.map_from_child.translation.vector),
                    odometry: Point::from(odometry.translation.vector),
                });
                corrected
            }
            ScanOutcome::NoOdometry(miss) => {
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
                self.summary.skip_record(
                    counter,
                    format!(
                        "scan {} at stamp {}: skipped, {why}",
                        o.ordinal,
                        seconds(o.stamp)
                    ),
                );
                return Ok(());
            }
        };
        if self.outputs.is_none() {
            let config = self.config;
            let family = config
                .output_family
                .or(self.scan_family)
                .unwrap_or(Family::Ros2);
            let tf = self.tf_channels.get(&family).copied();
            let sink = self.sink()?;
            self.outputs = Some(create_output_channels(sink, family, tf, config)?);
        }
        let out = self.outputs.as_mut().expect("created");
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
            if let Some(map) = &self.landmark_map {
                let cx = &out.encode;
                let data = match cx.family {
                    Family::Ros2 => crate::viz::landmarks_ros2(map, &cx.map_frame, o.stamp),
                    family => scene_bytes(
                        family,
                        &crate::viz::landmarks_scene(map, &cx.map_frame, o.stamp),
                    ),
                };
                let header = MessageHeader {
                    channel_id: out.landmarks,
                    sequence: 1,
                    log_time: o.log_time,
                    publish_time: o.log_time,
                };
                self.batch.landmarks = Some((header, data));
            }
        }
        self.batch.scans.push(ScanOutput {
            log_time: o.log_time,
            stamp: o.stamp,
            sequence: out.sequence,
            corrected,
            segment,
        });
        if self.batch.scans.len() >= OUTPUT_BATCH {
            self.cut_batch()?;
        }
        Ok(())
    }

    /// Sends the aligned scans so far to be encoded into a chunk of posefix's own.
    fn cut_batch(&mut self) -> Result<()> {
        if self.batch.scans.is_empty() && self.batch.landmarks.is_none() {
            return Ok(());
        }
        let batch = std::mem::replace(&mut self.batch, OutputBatch::new());
        let cx = Arc::clone(
            &self
                .outputs
                .as_ref()
                .expect("created with the first scan")
                .encode,
        );
        let chunk = if self.pool.current_num_threads() == 1 {
            OwnChunk::Ready(encode_batch(batch, &cx))
        } else {
            let (tx, rx) = sync_channel(1);
            self.pool.spawn(move || {
                let _ = tx.send(encode_batch(batch, &cx));
            });
            OwnChunk::Pending(rx)
        };
        self.own_chunks
            .push_back((self.input_chunks + OWN_DELAY, chunk));
        while self.own_chunks.len() > OWN_PENDING {
            self.write_own_chunk()?;
        }
        Ok(())
    }

    /// Writes the oldest own chunk (waiting for its worker).
    fn write_own_chunk(&mut self) -> Result<()> {
        let Some((_, chunk)) = self.own_chunks.pop_front() else {
            return Ok(());
        };
        let built = match chunk {
            OwnChunk::Ready(b) => b,
            OwnChunk::Pending(rx) => rx.recv().context("a worker thread died")?,
        }?;
        self.sink()?.write_built_chunk(&built)
    }

    /// Writes the own chunks due before the next input chunk.
    fn write_due_own_chunks(&mut self) -> Result<()> {
        while self
            .own_chunks
            .front()
            .is_some_and(|(due, _)| *due <= self.input_chunks)
        {
            self.write_own_chunk()?;
        }
        Ok(())
    }

    fn finish(mut self) -> Result<Summary> {
        self.report_bad_chunk();
        self.pump(true)?;
        if self.outputs.is_some() {
            self.cut_batch()?;
        }
        while !self.own_chunks.is_empty() {
            self.write_own_chunk()?;
        }
        let mut summary = std::mem::take(&mut self.summary);
        for (flag, explicit, found) in [
            ("--scan-topic", &self.config.scan_topic, &self.scan_topic),
            (
                "--odom-topic",
                &self.config.odom_topic,
                &self.explicit_odom_found.then(String::new),
            ),
        ] {
            if let (Some(t), None) = (explicit, found) {
                bail!(
                    "{flag} {t}: the input has no channel of that topic with a type posefix reads"
                );
            }
        }
        if summary.scans == 0 {
            summary.warn(format!(
                "no scans in the input (no {} or {} channel{}): copied through unchanged",
                crate::codec::ros2::LASER_SCAN,
                crate::codec::foxglove::LASER_SCAN,
                self.config
                    .scan_topic
                    .as_ref()
                    .map(|t| format!(" on {t}"))
                    .unwrap_or_default()
            ));
        } else if self.stream.odom_source().is_none() {
            summary.warn(format!(
                "no odometry in the input (nav_msgs/msg/Odometry, foxglove.PoseInFrame(s) in frame `{odom}`, a {odom}→{base} transform, or sensor_msgs/msg/JointState): every scan is skipped",
                odom = self.config.odom_frame(),
                base = self.config.base_frame()
            ));
        }
        if self.stream.late_samples > 0 {
            let n = self.stream.late_samples;
            let why = format!(
                "{n} odometry or truth samples arrived more than {} s after later ones: not used",
                REORDER_WINDOW_NS / 1_000_000_000
            );
            summary.skip_many(Counter::LateSample, n, why);
        }
        summary.add_truth_errors(std::mem::take(&mut self.truth_errors));
        let sink = self
            .sink
            .take()
            .context("the input has no MCAP header record")?;
        let written = sink.finish()?;
        summary.messages_written = written.messages;
        summary.profile = self.profile;
        summary.scan_topic = self.scan_topic;
        summary.odometry_topic = match self.stream.odom_source() {
            Some(OdomSource::Poses) => self.odom_topic.or(self.pose_channel.map(|(_, t)| t)),
            Some(OdomSource::Tf) => self.tf_odom_topic,
            Some(OdomSource::Wheels) => self.wheel_topic,
            None => None,
        };
        summary.truth_topic = self.config.truth_topic.clone();
        Ok(summary)
    }
}

/// Adds posefix's channels in `family`: pose, map→odom (on the input's `/tf` of that family
/// when it has one), diagnostics, and the landmarks, detections and path to draw.
fn create_output_channels(
    sink: &mut Sink,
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
