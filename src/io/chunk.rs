//! One chunk's content: decompression (zstd, lz4 or none) with sizes bounded before allocation
//! and the CRC checked, and the records inside with the message index they imply. Pure: bytes
//! in, values out, so workers can run it in parallel.

use anyhow::{bail, Context, Result};
use mcap::records::{op, ChunkHeader, MessageIndexEntry, Record};
use std::io::Read;

use super::mcap_writer::ChunkMessageIndex;

/// Largest decompressed chunk posefix accepts (1 GiB): a corrupt size cannot make it allocate
/// without bound.
pub const MAX_UNCOMPRESSED: u64 = 1 << 30;

/// Decompresses a chunk's records and checks their CRC.
pub fn decompress(header: &ChunkHeader, data: &[u8]) -> Result<Vec<u8>> {
    if header.uncompressed_size > MAX_UNCOMPRESSED {
        bail!("chunk claims {} bytes uncompressed, more than the limit of {MAX_UNCOMPRESSED}", header.uncompressed_size);
    }
    let size = header.uncompressed_size as usize;
    let out = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size).context("zstd chunk does not decompress")?,
        "lz4" => {
            let mut out = Vec::with_capacity(size);
            lz4::Decoder::new(data)
                .context("lz4 chunk does not decompress")?
                .take(size as u64 + 1)
                .read_to_end(&mut out)
                .context("lz4 chunk does not decompress")?;
            out
        }
        other => bail!("chunk compression `{other}` is not supported (zstd, lz4 or none)"),
    };
    if out.len() != size {
        bail!("chunk decompresses to {} bytes, its header says {size}", out.len());
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&out);
        if crc != header.uncompressed_crc {
            bail!("chunk CRC mismatch: expected {:08X}, found {crc:08X}", header.uncompressed_crc);
        }
    }
    Ok(out)
}

/// The records of a decompressed chunk, in order, with their message index.
pub struct ChunkContent<'a> {
    pub records: Vec<Record<'a>>,
    pub index: ChunkMessageIndex,
}

/// Parses the records of a decompressed chunk.
pub fn parse(content: &[u8]) -> Result<ChunkContent<'_>> {
    let mut records = Vec::new();
    let mut index = ChunkMessageIndex::new();
    let mut pos = 0usize;
    while pos < content.len() {
        if content.len() - pos < 9 {
            bail!("chunk ends inside a record header at byte {pos}");
        }
        let opcode = content[pos];
        let len = u64::from_le_bytes(content[pos + 1..pos + 9].try_into().expect("8 bytes"));
        let body_start = pos + 9;
        if len > (content.len() - body_start) as u64 {
            bail!("record at chunk byte {pos} claims {len} bytes, only {} left", content.len() - body_start);
        }
        let body = &content[body_start..body_start + len as usize];
        let record = mcap::parse_record(opcode, body)
            .with_context(|| format!("record with opcode 0x{opcode:02x} at chunk byte {pos} does not parse"))?;
        if let Record::Message { header, .. } = &record {
            index.entry(header.channel_id).or_default().push(MessageIndexEntry { log_time: header.log_time, offset: pos as u64 });
        } else if opcode == op::MESSAGE {
            unreachable!("a message opcode parses as a message");
        }
        records.push(record);
        pos = body_start + len as usize;
    }
    Ok(ChunkContent { records, index })
}
