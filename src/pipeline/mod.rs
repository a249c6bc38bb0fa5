//! The run: one streaming pass over the input, on the worker pool of [`crate::parallel`].
//!
//! ```text
//! reader ──chunk──▶ workers (worker.rs): decompress, parse, decode scans, detect cylinders
//!    │                                   │ results, in file order
//!    └──loose records──────────────────▶ main (this file): copy the chunk through as it is;
//!                                         catalog.rs: what each channel is;
//!                                         ingest.rs: messages into the stream and frame tree;
//!                                         align.rs: the fold (track) or parallel (estimate)
//!                                          │ every 256 aligned scans (output.rs)
//!                                          ▼
//!                                        workers: encode the new messages, compress them
//!                                         into a chunk of posefix's own
//!                                          │ written by main at a place fixed by counts
//!                                          ▼ (order.rs)
//!                                        sink
//! ```
//!
//! Workers fill private results; the main thread consumes them in file order and writes own
//! chunks at places fixed by counts (never by which worker finished first), so the output
//! bytes do not depend on the thread count. At most a few chunks are in flight, so memory does
//! not grow with the log.

mod align;
mod catalog;
mod ingest;
mod order;
mod output;
mod worker;

use crate::config::{CylinderOffset, Method, RunConfig};
use crate::core::geometry::{Point, Pose2};
use crate::core::model::{ScanOutcome, ScanResult};
use crate::core::odometry::OdomMiss;
use crate::core::stream::{OdomSource, Stream, StreamParams};
use crate::error::{Chain, ParseError};
use crate::family::Family;
use crate::io::mcap_writer::WriteError;
use crate::io::sink::{Sink, SinkError};
use crate::io::source::{Source, SourceError, SummaryPeek};
use crate::landmarks::LandmarkMap;
use crate::parallel::PoolError;
use crate::summary::{
    seconds, Counter, CylinderOffsetClass, CylinderOffsets, ScanTime, Summary, TrackedPosition,
    TruthErrors,
};
use align::Aligner;
use catalog::{Catalog, Role};
use ingest::Ingest;
use mcap::records::{op, MessageHeader, Record};
use order::OwnChunks;
use output::{Outputs, Stamps};
use std::collections::VecDeque;
use std::io::Write;
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::Arc;
use worker::{process_chunk, ChunkDone, Decoding, Item, WorkerParams};

/// Name of the attachment that carries the landmark map.
pub const LANDMARKS_ATTACHMENT: &str = "landmarks.json";
/// Out-of-order window: a message may arrive up to this long (in log time) after messages with
/// later stamps, as in multi-writer logs.
pub const REORDER_WINDOW_NS: u64 = 1_000_000_000;

/// Why a run stopped: the input, the output, the landmark map, or what the input lacks.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Source(#[from] SourceError),
    #[error(transparent)]
    Sink(#[from] SinkError),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error(transparent)]
    Pool(#[from] PoolError),
    #[error("a worker thread died")]
    WorkerDied(#[source] std::sync::mpsc::RecvError),
    /// The `landmarks.json` attachment is not text.
    #[error("{attachment} is not UTF-8 text")]
    AttachmentNotUtf8 {
        attachment: String,
        #[source]
        source: std::str::Utf8Error,
    },
    #[error(transparent)]
    Landmarks(#[from] ParseError),
    #[error("no landmark map: give one with --landmarks FILE (JSON, CSV or the lecture's text), or attach it to the log as {LANDMARKS_ATTACHMENT}")]
    NoLandmarks,
    #[error("the input has two MCAP header records")]
    TwoHeaders,
    /// A record that needs the output before the header record opened it.
    #[error("the input has no MCAP header record before its other records")]
    NoHeader,
    /// The input ended without a header record.
    #[error("the input has no MCAP header record")]
    NoHeaderAtAll,
    /// A damaged chunk with `strict` set; the message is the warning it would have been.
    #[error("{0}")]
    BadChunk(String),
    /// A topic given explicitly that the input has no readable channel of.
    #[error("{flag} {topic}: the input has no channel of that topic with a type posefix reads")]
    NoTopic { flag: &'static str, topic: String },
}

type Result<T, E = PipelineError> = std::result::Result<T, E>;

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
    let name = output.display().to_string();
    let open = |profile: &str| Sink::create(output, profile);
    Ok(drive(config, landmarks, peek, source, &name, Box::new(open))?.0)
}

/// [`run_with`] into a writer (a `Vec<u8>`, say) instead of a file: the output is written into
/// `out` as it goes, and given back with the summary.
pub fn run_into<W: Write>(
    config: &RunConfig,
    landmarks: Option<LandmarkMap>,
    peek: Option<SummaryPeek>,
    source: &mut Source,
    out: W,
) -> Result<(Summary, W)> {
    let open = move |profile: &str| Sink::new(out, profile);
    let (summary, out) = drive(config, landmarks, peek, source, "<writer>", Box::new(open))?;
    Ok((summary, out.expect("a finished run has its output")))
}

/// Opens the output with the input's MCAP profile, once.
type Open<'a, W> = Box<dyn FnOnce(&str) -> Result<Sink<W>, SinkError> + 'a>;

/// The reader loop: records in file order, chunks to the workers, at most a few in flight.
fn drive<'a, W: Write>(
    config: &'a RunConfig,
    landmarks: Option<LandmarkMap>,
    peek: Option<SummaryPeek>,
    source: &mut Source,
    output_name: &str,
    open: Open<'a, W>,
) -> Result<(Summary, Option<W>)> {
    let started = std::time::Instant::now();
    let pool = crate::parallel::pool(config.threads)?;
    let max_in_flight = 2 * pool.current_num_threads() + 2;
    // one thread: chunks are processed where they are read, in order
    let inline = pool.current_num_threads() == 1;
    let mut run = Run::new(config, &pool, open, peek, source.name(), output_name);
    if let Some(l) = landmarks {
        run.set_landmarks(l);
    }
    if run.landmarks.is_none() {
        if let Some(bytes) = run.peek.as_mut().and_then(|p| p.attachment.take()) {
            run.set_landmarks(parse_landmarks_attachment(&bytes)?);
        }
    }

    let mut queue: VecDeque<Pending> = VecDeque::new();
    let mut chunks_queued = 0usize;
    let mut progress = config
        .progress
        .then(|| crate::progress::Progress::new(source.len));
    let stopped = source.for_each_raw(|opcode, body, offset| -> Result<()> {
        if let Some(p) = progress.as_mut() {
            p.update(offset, run.summary.scans);
        }
        match opcode {
            op::CHUNK if inline => {
                let result = process_chunk(body, run.catalog.codecs(), &run.params);
                queue.push_back(Pending::Done(ChunkDone {
                    body: std::mem::take(body),
                    offset,
                    result,
                }));
            }
            op::CHUNK => {
                let (tx, rx) = sync_channel(1);
                let body = std::mem::take(body);
                let codecs = Arc::clone(run.catalog.codecs());
                let params = Arc::clone(&run.params);
                pool.spawn(move || {
                    let result = process_chunk(&body, &codecs, &params);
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
            run.open_sink("")?;
        }
        run.summary
            .warn(format!("{why}; the output holds everything before it"));
    }
    let (mut summary, out) = run.finish()?;
    summary.elapsed_s = started.elapsed().as_secs_f64();
    Ok((summary, out))
}

/// The robust method's offsets for the summary: per diameter class (diameter, offset,
/// samples) of [`Aligner::offsets`].
fn cylinder_offsets(mode: CylinderOffset, classes: &[(f64, f64, u64)]) -> CylinderOffsets {
    CylinderOffsets {
        mode: match mode {
            CylinderOffset::Auto => "auto",
            CylinderOffset::Fixed(_) => "fixed",
        },
        classes: classes
            .iter()
            .map(|&(diameter, offset, samples)| CylinderOffsetClass {
                diameter_m: (diameter > 0.0).then_some(diameter),
                offset_m: offset,
                samples,
            })
            .collect(),
    }
}

fn points_of(map: &LandmarkMap) -> Vec<Point> {
    map.landmarks.iter().map(|l| Point::new(l.x, l.y)).collect()
}

fn parse_landmarks_attachment(data: &[u8]) -> Result<LandmarkMap> {
    let source = format!("<attachment {LANDMARKS_ATTACHMENT}>");
    let text = std::str::from_utf8(data).map_err(|e| PipelineError::AttachmentNotUtf8 {
        attachment: source.clone(),
        source: e,
    })?;
    Ok(crate::landmarks::parse_json(text, &source)?)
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

/// The main thread's state, one room each: the catalog of channels, the intake, the
/// alignment, posefix's own channels and the order of its chunks.
struct Run<'a, W: Write> {
    config: &'a RunConfig,
    pool: &'a rayon::ThreadPool,
    params: Arc<WorkerParams>,
    open: Option<Open<'a, W>>,
    peek: Option<SummaryPeek>,
    sink: Option<Sink<W>>,
    summary: Summary,
    /// The map as given (ids, diameters), for the landmark markers.
    landmark_map: Option<LandmarkMap>,
    landmarks: Option<Vec<Point>>,
    /// The warning of the last damaged chunk and the messages its index counted so far.
    bad_chunk: Option<(usize, u64)>,
    catalog: Catalog,
    ingest: Ingest,
    aligner: Aligner,
    /// Scans released by the stream, waiting for their laser's mount.
    waiting: VecDeque<crate::core::stream::Ready>,
    outputs: Outputs,
    own_chunks: OwnChunks,
    truth_errors: TruthErrors,
    profile: String,
}

impl<'a, W: Write> Run<'a, W> {
    fn new(
        config: &'a RunConfig,
        pool: &'a rayon::ThreadPool,
        open: Open<'a, W>,
        peek: Option<SummaryPeek>,
        input: &str,
        output: &str,
    ) -> Self {
        let stream = Stream::new(StreamParams {
            window: REORDER_WINDOW_NS,
            max_gap: config.max_odom_gap_ns(),
            robot: config.robot(),
        });
        Run {
            config,
            pool,
            params: Arc::new(WorkerParams {
                detect: config.detect_params(),
                left_joint: config.left_joint.clone(),
                right_joint: config.right_joint.clone(),
            }),
            open: Some(open),
            catalog: Catalog::new(peek.as_ref()),
            peek,
            sink: None,
            summary: Summary::new(input, output),
            landmark_map: None,
            landmarks: None,
            bad_chunk: None,
            ingest: Ingest::new(stream),
            aligner: Aligner::new(),
            waiting: VecDeque::new(),
            outputs: Outputs::new(),
            own_chunks: OwnChunks::new(),
            truth_errors: TruthErrors::new(config.max_odom_gap_ns()),
            profile: String::new(),
        }
    }

    fn open_sink(&mut self, profile: &str) -> Result<()> {
        let open = self.open.take().ok_or(PipelineError::TwoHeaders)?;
        self.sink = Some(open(profile)?);
        Ok(())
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

    fn sink(&mut self) -> Result<&mut Sink<W>> {
        self.sink.as_mut().ok_or(PipelineError::NoHeader)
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
                let done = rx.recv().map_err(PipelineError::WorkerDied)?;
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
            Record::Header(_) if self.sink.is_some() => {
                self.summary.skip_record(
                    Counter::BadOther,
                    format!("a second header record before byte {offset}; skipped"),
                );
                return Ok(());
            }
            Record::Header(h) => {
                self.profile = h.profile.clone();
                self.open_sink(&h.profile)?;
                if let Some(p) = &self.peek {
                    let (schema, channel) = p.max_ids();
                    self.sink()?.reserve_ids(schema, channel);
                }
                return Ok(());
            }
            Record::Schema { header, data } => {
                self.catalog
                    .add_schema(crate::io::mcap_writer::SchemaRecord {
                        id: header.id,
                        name: header.name.clone(),
                        encoding: header.encoding.clone(),
                        data: data.to_vec(),
                    });
            }
            Record::Channel(c) => self.catalog.add_channel(c, self.config, &mut self.summary),
            Record::Message { header, data } => {
                self.summary.note_log_time(header.log_time);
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
        Ok(self.sink()?.copy_record(opcode, body, &record)?)
    }

    fn handle_chunk(&mut self, done: ChunkDone) -> Result<()> {
        self.own_chunks.before_input_chunk(self.sink.as_mut())?;
        let (header, index, items) = match done.result {
            Ok(r) => r,
            Err(e) => {
                let why = format!("chunk at byte {}: {}; skipped", done.offset, Chain(&e));
                if self.config.strict {
                    return Err(PipelineError::BadChunk(why));
                }
                let before = self.summary.warnings.len();
                self.summary.skip_record(Counter::BadChunk, why);
                self.bad_chunk = (self.summary.warnings.len() > before).then_some((before, 0));
                return Ok(());
            }
        };
        // the log's start, for the times the summary names (an empty chunk has 0 for both)
        if header.message_start_time <= header.message_end_time && header.message_end_time > 0 {
            self.summary.note_log_time(header.message_start_time);
        }
        for item in items {
            match item {
                Item::Schema(s) => {
                    if !self.config.only_new {
                        self.sink()?.note_schema(s.clone())?;
                    }
                    self.catalog.add_schema(s);
                }
                Item::Channel(c) => {
                    if !self.config.only_new {
                        self.sink()?.note_channel(c.clone())?;
                    }
                    self.catalog.add_channel(&c, self.config, &mut self.summary);
                }
                Item::Message(h, decoding) => self.take_decoding(&h, decoding),
                Item::Raw(h, data, early) => self.handle_message(&h, &data, early),
            }
        }
        self.ingest.stream.advance(header.message_end_time);
        if self.config.only_new {
            return Ok(());
        }
        Ok(self.sink()?.copy_chunk(&header, &done.body, &index)?)
    }

    /// Decodes one message of a channel posefix reads, unless a worker has (`early`, by the
    /// summary's word for the channel): that decoding is used once the data section has declared
    /// the channel and its schema as the summary does, so the codec is the one used here.
    fn handle_message(&mut self, h: &MessageHeader, data: &[u8], early: Option<Box<Decoding>>) {
        self.ingest.stream.advance(h.log_time);
        if self.catalog.role(h.channel_id).is_none() {
            return;
        }
        let Some(codec) = self.catalog.codec(h.channel_id) else {
            return;
        };
        let decoding = match early.filter(|_| self.catalog.confirmed(h.channel_id)) {
            Some(early) => *early,
            None => self.params.decode(codec, data),
        };
        self.take_decoding(h, decoding);
    }

    /// Feeds a decoded message of a channel posefix reads into the intake, by its role.
    fn take_decoding(&mut self, h: &MessageHeader, decoding: Decoding) {
        let role = self.catalog.role(h.channel_id);
        match (role, decoding) {
            (Some(Role::Scan), Decoding::Scan(detected)) => {
                self.ingest.push_scan(h, detected, &mut self.summary)
            }
            (_, Decoding::Scan(_)) => {}
            (role, Decoding::Other(decoded)) => {
                self.ingest.stream.advance(h.log_time);
                let Some(role) = role else {
                    return;
                };
                let topic = self.catalog.topic(h.channel_id).unwrap_or_default();
                self.ingest.push_decoded(
                    role,
                    h,
                    topic,
                    decoded,
                    self.aligner.started(),
                    self.config,
                    &mut self.summary,
                );
            }
        }
    }

    /// Aligns the scans the stream releases and writes their results.
    fn pump(&mut self, end: bool) -> Result<()> {
        if self.landmarks.is_none() && !end {
            return Ok(()); // the map may still come as an attachment
        }
        // scans wait, in order, until their mount is settled (ingest::MOUNT_WAIT_NS)
        self.waiting.extend(self.ingest.stream.release(end));
        let mut ready = Vec::with_capacity(self.waiting.len());
        while let Some(r) = self.waiting.front() {
            if !(end || self.ingest.mount_settled(&r.observation, self.config)) {
                break;
            }
            ready.extend(self.waiting.pop_front());
        }
        for t in self.ingest.stream.drain_truth() {
            self.truth_errors.push_truth(t);
        }
        // at the end, the smoother's window still holds the last scans
        if ready.is_empty() && !(end && self.aligner.holds_scans()) {
            return Ok(());
        }
        let Some(landmarks) = self.landmarks.take() else {
            return Err(PipelineError::NoLandmarks);
        };
        let offset = self.params.detect.cylinder_offset;
        let mounted: Vec<_> = ready
            .into_iter()
            .map(|mut r| {
                let (mount, projection) =
                    self.ingest
                        .mount(&r.observation, self.config, &mut self.summary);
                if let Some(p) = projection {
                    // an upside-down or tilted laser: its cylinders as a level laser at
                    // `mount` would see them
                    let cylinders = std::mem::take(&mut r.observation.cylinders);
                    r.observation.cylinders = cylinders
                        .iter()
                        .filter_map(|c| p.cylinder(c, offset))
                        .collect();
                }
                (r, mount)
            })
            .collect::<Vec<(_, Pose2)>>();
        let diameters: Vec<f64> = self
            .landmark_map
            .as_ref()
            .map(|m| m.landmarks.iter().map(|l| l.diameter).collect())
            .unwrap_or_else(|| vec![0.0; landmarks.len()]);
        let results = self.aligner.align(
            mounted,
            (&landmarks, &diameters),
            &self.ingest.stream,
            self.config,
            self.pool,
            end,
        );
        self.landmarks = Some(landmarks);
        for r in results {
            self.write_result(r)?;
        }
        Ok(())
    }

    fn write_result(&mut self, r: ScanResult) -> Result<()> {
        let o = r.observation;
        let aligned = match r.outcome {
            ScanOutcome::Aligned { record, odometry } => {
                let at = ScanTime {
                    scan: o.ordinal,
                    log_time: o.log_time,
                    stamp: o.stamp,
                };
                self.summary.tally(&record.tally(), at);
                self.truth_errors.push_position(TrackedPosition {
                    stamp: o.stamp,
                    corrected: Point::from(record.map_from_child().translation.vector),
                    odometry: Point::from(odometry.translation.vector),
                });
                output::AlignedScan { record, odometry }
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
        let family = self
            .config
            .output_family
            .or(self.catalog.chosen.scan_family)
            .unwrap_or(Family::Ros2);
        let tf = self.catalog.chosen.tf_channels.get(&family).copied();
        let at = Stamps {
            log_time: o.log_time,
            stamp: o.stamp,
        };
        // not self.sink(): the borrow of the sink alone leaves self.outputs free
        let sink = self.sink.as_mut().ok_or(PipelineError::NoHeader)?;
        let full = self.outputs.push(
            at,
            aligned,
            self.landmark_map.as_ref(),
            family,
            tf,
            self.config,
            sink,
        )?;
        if let Some(batch) = full {
            self.own_chunks.schedule(batch, self.pool, sink)?;
        }
        Ok(())
    }

    fn finish(mut self) -> Result<(Summary, Option<W>)> {
        self.report_bad_chunk();
        self.pump(true)?;
        if let Some(batch) = self.outputs.cut() {
            let sink = self.sink.as_mut().ok_or(PipelineError::NoHeaderAtAll)?;
            self.own_chunks.schedule(batch, self.pool, sink)?;
        }
        if let Some(sink) = self.sink.as_mut() {
            self.own_chunks.finish(sink)?;
        }
        let mut summary = std::mem::take(&mut self.summary);
        let chosen = std::mem::take(&mut self.catalog.chosen);
        for (flag, explicit, found) in [
            ("--scan-topic", &self.config.scan_topic, &chosen.scan_topic),
            (
                "--odom-topic",
                &self.config.odom_topic,
                &chosen.explicit_odom_found.then(String::new),
            ),
        ] {
            if let (Some(t), None) = (explicit, found) {
                return Err(PipelineError::NoTopic {
                    flag,
                    topic: t.clone(),
                });
            }
        }
        let stream = &self.ingest.stream;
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
        } else if stream.odom_source().is_none() {
            let base = match self.config.base_frame() {
                Some(base) => format!("`{base}` (--base-frame)"),
                None => "the base frame".into(),
            };
            summary.warn(format!(
                "no odometry in the input (nav_msgs/msg/Odometry, foxglove.PoseInFrame(s) in frame `{odom}`, a transform from `{odom}` to {base} on /tf, or sensor_msgs/msg/JointState; {tf}): every scan is skipped",
                odom = self.config.odom_frame(),
                tf = self.ingest.tf_report(self.config),
            ));
        }
        self.ingest.mount_warnings(self.config, &mut summary);
        for (topic, first) in &self.ingest.foreign_map_odom {
            if *topic == self.config.tf_topic {
                summary.warn(format!(
                    "channel {topic} already carries {map}→{odom} from another publisher (a localizer such as amcl; first at log time {}): posefix's {map}→{odom} on the same channel contradicts it in the TF tree; write posefix's elsewhere with --tf-topic /posefix/tf (see the README's frames section for Foxglove and RViz)",
                    seconds(*first),
                    map = self.config.map_frame(),
                    odom = self.config.odom_frame(),
                ));
            }
        }
        let others = self.ingest.other_odom_children(self.config);
        if stream.odom_source() == Some(OdomSource::Tf) && !others.is_empty() {
            summary.warn(format!(
                "/tf has more than one child of `{odom}`: the odometry is {odom}→{base}, not {}; choose with --base-frame",
                ingest::quoted(&others),
                odom = self.config.odom_frame(),
                base = self.ingest.base_frame(self.config),
            ));
        }
        if stream.late_samples > 0 {
            let n = stream.late_samples;
            let why = format!(
                "{n} odometry or truth samples arrived more than {} s after later ones: not used",
                REORDER_WINDOW_NS / 1_000_000_000
            );
            summary.skip_many(Counter::LateSample, n, why);
        }
        summary.add_truth_errors(std::mem::take(&mut self.truth_errors));
        if self.config.method == Method::Robust {
            summary.report_tracking();
            summary.cylinder_offsets = self
                .aligner
                .offsets()
                .map(|classes| cylinder_offsets(self.config.cylinder_offset, &classes));
            summary.odometry_scale = self.aligner.odometry_scale();
        }
        let sink = self.sink.take().ok_or(PipelineError::NoHeaderAtAll)?;
        let (written, out) = sink.finish_into()?;
        summary.messages_written = written.messages;
        summary.profile = self.profile;
        summary.scan_topic = chosen.scan_topic;
        summary.base_frame = match self.ingest.stream.odom_source() {
            Some(OdomSource::Poses | OdomSource::Tf) => {
                Some(self.ingest.base_frame(self.config).to_owned())
            }
            Some(OdomSource::Wheels) | None => None,
        };
        summary.odometry_topic = match self.ingest.stream.odom_source() {
            Some(OdomSource::Poses) => chosen
                .odom_topic
                .or(self.ingest.pose_channel.map(|(_, t)| t)),
            Some(OdomSource::Tf) => self.ingest.tf_odom_topic,
            Some(OdomSource::Wheels) => chosen.wheel_topic,
            None => None,
        };
        summary.truth_topic = self.config.truth_topic.clone();
        Ok((summary, Some(out)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::source::peek_summary;

    fn sample() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/sample.mcap")
    }

    /// The sample log in memory, corrected into memory.
    fn in_memory(config: &RunConfig) -> (Summary, Vec<u8>) {
        let bytes = std::fs::read(sample()).unwrap();
        let len = Some(bytes.len() as u64);
        let mut source =
            Source::from_reader("sample".into(), Box::new(std::io::Cursor::new(bytes)), len)
                .unwrap();
        let peek = peek_summary(&sample(), LANDMARKS_ATTACHMENT);
        run_into(config, None, peek, &mut source, Vec::new()).unwrap()
    }

    #[test]
    fn a_run_into_memory_writes_the_bytes_a_run_into_a_file_does() {
        let config = RunConfig {
            threads: 2,
            ..RunConfig::default()
        };
        let dir = std::env::temp_dir().join(format!("posefix-run-into-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("out.mcap");
        let mut source = Source::open(&sample()).unwrap();
        let peek = peek_summary(&sample(), LANDMARKS_ATTACHMENT);
        let on_disk = run_with(&config, None, peek, &mut source, &file).unwrap();
        let written = std::fs::read(&file).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();

        let (summary, bytes) = in_memory(&config);
        assert_eq!(bytes, written);
        assert_eq!(summary.scans, 300);
        assert_eq!(summary.scans, on_disk.scans);
        assert_eq!(summary.messages_written, on_disk.messages_written);
        assert!(
            summary.messages_written > 5 * 300,
            "posefix's messages are there"
        );
        assert_eq!(summary.output, "<writer>");
    }

    #[test]
    fn the_bytes_are_the_same_for_every_thread_count_and_differ_by_mode() {
        let run = |threads, mode| {
            in_memory(&RunConfig {
                threads,
                mode,
                method: crate::config::Method::Lecture,
                ..RunConfig::default()
            })
            .1
        };
        let robust = |threads| {
            in_memory(&RunConfig {
                threads,
                ..RunConfig::default()
            })
            .1
        };
        assert_eq!(robust(1), robust(2));
        let one = run(1, crate::config::Mode::Track);
        assert_ne!(one, robust(1), "the method changes the corrections");
        assert_eq!(one, run(3, crate::config::Mode::Track));
        let estimate = run(1, crate::config::Mode::Estimate);
        assert_eq!(estimate, run(2, crate::config::Mode::Estimate));
        assert_ne!(one, estimate, "the mode changes the corrections");
    }
}
