//! What a worker does with an input chunk: decompress it, parse its records, decode the
//! messages of the channels posefix reads and detect the cylinders of its scans. Pure apart from
//! the worker's reused buffers; the results go back to the main thread in file order.

use super::catalog::Codecs;
use super::catalog::IdMap;
use crate::core::detect::{detect, Cylinder, DetectParams};
use crate::core::geometry::Pose2;
use crate::family::{Codec, DecodeError, Decoded, MessageKind};
use crate::io::chunk::{self, ChunkError};
use crate::io::mcap_writer::{ChunkMessageIndex, SchemaRecord};
use mcap::records::{op, Channel, ChunkHeader, MessageHeader, Record};

/// Why a worker could not open a chunk: its record does not parse, or its content does not
/// decompress or parse.
#[derive(Debug, thiserror::Error)]
pub(super) enum ChunkFailure {
    #[error(transparent)]
    Record(#[from] mcap::McapError),
    #[error(transparent)]
    Content(#[from] ChunkError),
}

type Result<T, E = ChunkFailure> = std::result::Result<T, E>;

/// A scan reduced to what the rest of the run needs.
pub(super) struct Detected {
    pub stamp: u64,
    pub frame_id: String,
    pub frame_from_laser: Pose2,
    pub cylinders: Vec<Cylinder>,
}

pub(super) fn detect_scan(
    codec: &Codec,
    data: &[u8],
    params: &DetectParams,
) -> Result<Detected, DecodeError> {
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
pub(super) enum Decoding {
    /// A LaserScan, decoded and its cylinders detected.
    Scan(Result<Detected, DecodeError>),
    /// A message of another kind posefix reads.
    Other(Result<Decoded, DecodeError>),
}

/// What workers need to decode: the detector's parameters and the wheel joint names.
pub(super) struct WorkerParams {
    pub detect: DetectParams,
    pub left_joint: String,
    pub right_joint: String,
}

impl WorkerParams {
    pub(super) fn decode(&self, codec: &Codec, data: &[u8]) -> Decoding {
        if codec.kind == MessageKind::LaserScan {
            Decoding::Scan(detect_scan(codec, data, &self.detect))
        } else {
            Decoding::Other(codec.decode(data, (&self.left_joint, &self.right_joint)))
        }
    }
}

/// One record of a chunk, as the main thread needs it.
pub(super) enum Item {
    Schema(SchemaRecord),
    Channel(Channel),
    /// A message of a channel posefix reads, decoded.
    Message(MessageHeader, Decoding),
    /// A message on a channel the worker did not know yet: the main thread decodes it, unless
    /// the data section confirms the summary's word for the channel, by which it was decoded.
    Raw(MessageHeader, Vec<u8>, Option<Box<Decoding>>),
}

/// A chunk's records as the main thread handles them, with its header and message index.
pub(super) type Chunk = (ChunkHeader, ChunkMessageIndex, Vec<Item>);

/// A chunk as a worker returns it.
pub(super) struct ChunkDone {
    /// The chunk record, to be copied through as it is.
    pub body: Vec<u8>,
    pub offset: u64,
    pub result: Result<Chunk>,
}

/// Largest decompression buffer a worker keeps for the next chunk.
const KEPT_BUFFER: usize = 64 << 20;

/// Decompresses, parses, decodes and detects one chunk record's body.
pub(super) fn process_chunk(body: &[u8], codecs: &Codecs, params: &WorkerParams) -> Result<Chunk> {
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
        let result = chunk_items(content, codecs, params);
        if content.capacity() > KEPT_BUFFER {
            *content = Vec::new(); // a huge chunk's buffer is not kept
        }
        let (index, items) = result?;
        Ok((header, index, items))
    })
}

/// The records of a decompressed chunk, decoded, with its message index.
fn chunk_items(
    content: &[u8],
    codecs: &Codecs,
    params: &WorkerParams,
) -> Result<(ChunkMessageIndex, Vec<Item>)> {
    let parsed = chunk::parse(content)?;
    let mut local_schemas = IdMap::default();
    let mut local_channels = IdMap::default();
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
                Codecs::local_schema(&mut local_schemas, &s);
                items.push(Item::Schema(s));
            }
            Record::Channel(c) => {
                // a channel whose schema came in an earlier chunk that the main thread had not
                // handled when this one was sent: its messages go to the main thread, which
                // knows the schema by then (before, they were dropped as of a type posefix
                // does not read, so what was used depended on the chunk size)
                if codecs.knows_schema(&local_schemas, c.schema_id) {
                    local_channels.insert(c.id, codecs.channel_codec(&local_schemas, &c));
                }
                items.push(Item::Channel(c));
            }
            Record::Message { header: h, data } => {
                match local_channels
                    .get(&h.channel_id)
                    .or_else(|| codecs.known(h.channel_id))
                {
                    Some(Some(codec)) => items.push(Item::Message(h, params.decode(codec, &data))),
                    None => {
                        let early = codecs
                            .summary_word(h.channel_id)
                            .map(|codec| Box::new(params.decode(codec, &data)));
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
