//! One chunk's content: decompression (zstd, lz4 or none) with sizes bounded before allocation
//! and the CRC checked, and the records inside with the message index they imply. Pure: bytes
//! in, values out, so workers can run it in parallel.

use mcap::records::{op, ChunkHeader, MessageIndexEntry, Record};
use std::io::Read;

use super::mcap_writer::ChunkMessageIndex;

/// Largest decompressed chunk posefix accepts (1 GiB): a corrupt size cannot make it allocate
/// without bound.
pub const MAX_UNCOMPRESSED: u64 = 1 << 30;

/// Why a chunk's content could not be read, with what was expected and found.
#[derive(Debug, thiserror::Error)]
pub enum ChunkError {
    #[error(
        "chunk claims {claimed} bytes uncompressed, more than the limit of {MAX_UNCOMPRESSED}"
    )]
    TooLarge { claimed: u64 },
    #[error("{compression} chunk does not decompress")]
    Decompress {
        compression: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("chunk compression `{0}` is not supported (zstd, lz4 or none)")]
    Unsupported(String),
    #[error("chunk decompresses to {found} bytes, its header says {expected}")]
    Size { expected: usize, found: usize },
    #[error("chunk CRC mismatch: expected {expected:08X}, found {found:08X}")]
    Crc { expected: u32, found: u32 },
    #[error("chunk ends inside a record header at byte {at}")]
    CutHeader { at: usize },
    #[error("record at chunk byte {at} claims {claimed} bytes, only {left} left")]
    CutRecord {
        at: usize,
        claimed: u64,
        left: usize,
    },
    #[error("record with opcode 0x{opcode:02x} at chunk byte {at} does not parse")]
    Record {
        opcode: u8,
        at: usize,
        #[source]
        source: mcap::McapError,
    },
}

type Result<T, E = ChunkError> = std::result::Result<T, E>;

fn zstd_error(source: std::io::Error) -> ChunkError {
    ChunkError::Decompress {
        compression: "zstd",
        source,
    }
}

fn lz4_error(source: std::io::Error) -> ChunkError {
    ChunkError::Decompress {
        compression: "lz4",
        source,
    }
}

/// Decompresses a chunk's records and checks their CRC.
pub fn decompress(header: &ChunkHeader, data: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    decompress_into(header, data, &mut out, None)?;
    Ok(out)
}

/// [`decompress`] into `out` (cleared first; its allocation is reused), with a zstd context
/// to reuse when given.
pub fn decompress_into(
    header: &ChunkHeader,
    data: &[u8],
    out: &mut Vec<u8>,
    zstd_context: Option<&mut zstd::bulk::Decompressor<'static>>,
) -> Result<()> {
    out.clear();
    if header.uncompressed_size > MAX_UNCOMPRESSED {
        return Err(ChunkError::TooLarge {
            claimed: header.uncompressed_size,
        });
    }
    let size = header.uncompressed_size as usize;
    // streaming decoders: the buffer grows with what actually decompresses, never to a size a
    // corrupt header merely claims
    match header.compression.as_str() {
        "" => out.extend_from_slice(data),
        // zstd compresses records rarely better than 1:64: a claim within that is believed and
        // decompressed in one go; a bigger one streams, growing with what actually comes out
        "zstd" if (size as u64) <= (data.len() as u64).saturating_mul(64) + (1 << 20) => {
            out.reserve(size);
            match zstd_context {
                Some(d) => d.decompress_to_buffer(data, out),
                None => zstd::bulk::Decompressor::new()
                    .map_err(zstd_error)?
                    .decompress_to_buffer(data, out),
            }
            .map_err(zstd_error)?;
        }
        "zstd" => {
            zstd::stream::read::Decoder::with_buffer(data)
                .map_err(zstd_error)?
                .take(size as u64 + 1)
                .read_to_end(out)
                .map_err(zstd_error)?;
        }
        "lz4" => {
            lz4::Decoder::new(data)
                .map_err(lz4_error)?
                .take(size as u64 + 1)
                .read_to_end(out)
                .map_err(lz4_error)?;
        }
        other => return Err(ChunkError::Unsupported(other.to_owned())),
    }
    if out.len() != size {
        return Err(ChunkError::Size {
            expected: size,
            found: out.len(),
        });
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(out);
        if crc != header.uncompressed_crc {
            return Err(ChunkError::Crc {
                expected: header.uncompressed_crc,
                found: crc,
            });
        }
    }
    Ok(())
}

/// The complete records at the start of a chunk record cut short (`body` is what there is of
/// it): as much as decompresses, split into whole records. Schema, channel and message records
/// only: they are what a reader needs.
pub fn salvage(body: &[u8]) -> Vec<(u8, Vec<u8>)> {
    // the chunk header: start, end, uncompressed size, crc, compression, records length
    let fixed = 8 + 8 + 8 + 4;
    if body.len() < fixed + 4 {
        return Vec::new();
    }
    let name_len = u32::from_le_bytes(body[fixed..fixed + 4].try_into().expect("4 bytes")) as usize;
    let data_start = fixed + 4 + name_len + 8;
    if body.len() < data_start {
        return Vec::new();
    }
    let compression = String::from_utf8_lossy(&body[fixed + 4..fixed + 4 + name_len]).into_owned();
    let data = &body[data_start..];
    let mut content = Vec::new();
    let limit = MAX_UNCOMPRESSED;
    match compression.as_str() {
        "" => content.extend_from_slice(data),
        "zstd" => {
            if let Ok(d) = zstd::stream::read::Decoder::with_buffer(data) {
                read_prefix(d.take(limit), &mut content);
            }
        }
        "lz4" => {
            if let Ok(d) = lz4::Decoder::new(data) {
                read_prefix(d.take(limit), &mut content);
            }
        }
        _ => {}
    }
    let mut out = Vec::new();
    let mut pos = 0usize;
    while content.len() - pos >= 9 {
        let opcode = content[pos];
        let len = u64::from_le_bytes(content[pos + 1..pos + 9].try_into().expect("8 bytes"));
        if len > (content.len() - pos - 9) as u64 {
            break;
        }
        let body = &content[pos + 9..pos + 9 + len as usize];
        if matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE)
            && super::source::parse_record(opcode, body).is_ok()
        {
            out.push((opcode, body.to_vec()));
        }
        pos += 9 + len as usize;
    }
    out
}

/// Reads what a decoder gives until it fails or ends.
fn read_prefix(mut r: impl Read, out: &mut Vec<u8>) {
    let mut buf = [0u8; 64 * 1024];
    loop {
        match r.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => out.extend_from_slice(&buf[..n]),
        }
    }
}

/// The records of a decompressed chunk, in order, with their message index.
pub struct ChunkContent<'a> {
    pub records: Vec<Record<'a>>,
    pub index: ChunkMessageIndex,
}

/// Parses the records of a decompressed chunk.
pub fn parse(content: &[u8]) -> Result<ChunkContent<'_>> {
    // most records are messages of a few hundred bytes or more
    let mut records = Vec::with_capacity(content.len() / 256 + 4);
    let mut index = ChunkMessageIndex::new();
    let mut pos = 0usize;
    while pos < content.len() {
        if content.len() - pos < 9 {
            return Err(ChunkError::CutHeader { at: pos });
        }
        let opcode = content[pos];
        let len = u64::from_le_bytes(content[pos + 1..pos + 9].try_into().expect("8 bytes"));
        let body_start = pos + 9;
        if len > (content.len() - body_start) as u64 {
            return Err(ChunkError::CutRecord {
                at: pos,
                claimed: len,
                left: content.len() - body_start,
            });
        }
        let body = &content[body_start..body_start + len as usize];
        let record =
            super::source::parse_record(opcode, body).map_err(|source| ChunkError::Record {
                opcode,
                at: pos,
                source,
            })?;
        if let Record::Message { header, .. } = &record {
            index
                .entry(header.channel_id)
                .or_default()
                .push(MessageIndexEntry {
                    log_time: header.log_time,
                    offset: pos as u64,
                });
        } else if opcode == op::MESSAGE {
            unreachable!("a message opcode parses as a message");
        }
        records.push(record);
        pos = body_start + len as usize;
    }
    Ok(ChunkContent { records, index })
}
