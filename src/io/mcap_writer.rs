//! A streaming MCAP writer that can copy an input's compressed chunks through as they are.
//!
//! The mcap crate's `Writer` re-chunks and recompresses every message; posefix copies each input
//! chunk record byte for byte, writes a fresh message index after it, and rebuilds the summary
//! (schemas, channels, statistics, chunk, attachment and metadata indexes, summary offsets) for
//! the new file. posefix's own messages go into chunks of their own. Needs only `Write`: the
//! output can be a pipe.
//!
//! Records are serialised with the mcap crate's own record types (through `binrw`, which it
//! uses), so the byte layout is the crate's.

use binrw::BinWrite;
use mcap::records::{
    op, Channel, ChunkHeader, ChunkIndex, DataEnd, Header, MessageHeader, MessageIndexEntry,
    Statistics, SummaryOffset,
};
use std::collections::BTreeMap;
use std::io::{Cursor, Write};

use super::MAGIC;

/// Why the writer could not write: the output failed, or a record would contradict one
/// written before.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// Writing (or compressing) failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A record built for the output does not parse back.
    #[error(transparent)]
    Record(#[from] mcap::McapError),
    #[error("schema id {id} is used twice with different content")]
    SchemaTwice { id: u16 },
    #[error("channel id {id} is used twice with different content")]
    ChannelTwice { id: u16 },
    #[error("message on unknown channel {id}")]
    UnknownChannel { id: u16 },
}

type Result<T, E = WriteError> = std::result::Result<T, E>;

/// Uncompressed size at which posefix's own chunks are closed.
const OWN_CHUNK_SIZE: usize = 1 << 20;
/// zstd level of posefix's own chunks: a fast level (negative levels trade a little size for
/// speed; the README's performance section has the figures).
const ZSTD_LEVEL: i32 = -3;

/// How posefix compresses the chunks it writes (input chunks are copied as they are).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Compression {
    /// zstd at a fast level: small and quick to write and to read.
    #[default]
    Zstd,
    /// LZ4 frames: quicker to read than zstd, larger, and no quicker to write.
    Lz4,
    /// Uncompressed: the fastest to write and to read, the largest.
    None,
}

impl Compression {
    /// The chunk record's `compression` string.
    pub fn name(self) -> &'static str {
        match self {
            Compression::Zstd => "zstd",
            Compression::Lz4 => "lz4",
            Compression::None => "",
        }
    }

    fn compress(self, data: &[u8]) -> Result<Vec<u8>> {
        Ok(match self {
            Compression::Zstd => {
                // one compression context per thread, kept from chunk to chunk
                thread_local! {
                    static ZSTD: std::cell::RefCell<Option<zstd::bulk::Compressor<'static>>> =
                        const { std::cell::RefCell::new(None) };
                }
                ZSTD.with_borrow_mut(|c| -> Result<Vec<u8>> {
                    if c.is_none() {
                        *c = Some(zstd::bulk::Compressor::new(ZSTD_LEVEL)?);
                    }
                    let c = c.as_mut().expect("made above");
                    Ok(c.compress(data)?)
                })?
            }
            Compression::Lz4 => {
                let mut e = lz4::EncoderBuilder::new()
                    .level(0)
                    .build(Vec::with_capacity(data.len() / 2 + 64))?;
                e.write_all(data)?;
                let (out, done) = e.finish();
                done?;
                out
            }
            Compression::None => data.to_vec(),
        })
    }
}

/// Per-channel message index of one chunk: `(log_time, offset in the uncompressed records)`.
pub type ChunkMessageIndex = BTreeMap<u16, Vec<MessageIndexEntry>>;

/// A Write that counts bytes and keeps a running CRC.
struct Counting<W: Write> {
    out: W,
    offset: u64,
    crc: crc32fast::Hasher,
}

impl<W: Write> Counting<W> {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.out.write_all(bytes)?;
        self.crc.update(bytes);
        self.offset += bytes.len() as u64;
        Ok(())
    }

    fn record(&mut self, opcode: u8, body: &[u8]) -> std::io::Result<()> {
        self.write(&[opcode])?;
        self.write(&(body.len() as u64).to_le_bytes())?;
        self.write(body)
    }
}

fn serialise<T>(value: &T) -> Vec<u8>
where
    T: for<'a> BinWrite<Args<'a> = ()>,
{
    let mut buf = Vec::new();
    value
        .write_le(&mut Cursor::new(&mut buf))
        .expect("writing to a Vec cannot fail");
    buf
}

fn schema_body(id: u16, name: &str, encoding: &str, data: &[u8]) -> Vec<u8> {
    let mut b = Vec::with_capacity(14 + name.len() + encoding.len() + data.len());
    b.extend_from_slice(&id.to_le_bytes());
    for s in [name.as_bytes(), encoding.as_bytes(), data] {
        b.extend_from_slice(&(s.len() as u32).to_le_bytes());
        b.extend_from_slice(s);
    }
    b
}

fn message_index_body(channel_id: u16, entries: &[MessageIndexEntry]) -> Vec<u8> {
    let mut b = Vec::with_capacity(6 + 16 * entries.len());
    b.extend_from_slice(&channel_id.to_le_bytes());
    b.extend_from_slice(&((16 * entries.len()) as u32).to_le_bytes());
    for e in entries {
        b.extend_from_slice(&e.log_time.to_le_bytes());
        b.extend_from_slice(&e.offset.to_le_bytes());
    }
    b
}

/// A schema as the summary repeats it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaRecord {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// Messages being gathered into a chunk of posefix's own. A value: it can be filled and
/// [finished](ChunkBuilder::finish) (compressed) on any thread, and the result written later
/// with [`McapWriter::write_built_chunk`].
#[derive(Default)]
pub struct ChunkBuilder {
    records: Vec<u8>,
    index: ChunkMessageIndex,
    start: u64,
    end: u64,
    messages: u64,
}

/// A finished chunk: the chunk record's body (header and compressed records) and its message
/// index.
pub struct BuiltChunk {
    header: ChunkHeader,
    body: Vec<u8>,
    index: ChunkMessageIndex,
}

impl ChunkBuilder {
    /// An empty chunk with room for `bytes` of records.
    pub fn with_capacity(bytes: usize) -> Self {
        ChunkBuilder {
            records: Vec::with_capacity(bytes),
            ..ChunkBuilder::default()
        }
    }

    /// Size of the records so far (uncompressed).
    pub fn len(&self) -> usize {
        self.records.len()
    }

    pub fn is_empty(&self) -> bool {
        self.messages == 0
    }

    /// Appends a message record.
    pub fn push(&mut self, header: &MessageHeader, data: &[u8]) {
        self.push_with(header, |records| records.extend_from_slice(data));
    }

    /// Appends a message record whose data `write` appends to the records, in place: no
    /// buffer per message.
    pub fn push_with(&mut self, header: &MessageHeader, write: impl FnOnce(&mut Vec<u8>)) {
        if self.messages == 0 {
            (self.start, self.end) = (header.log_time, header.log_time);
        } else {
            self.start = self.start.min(header.log_time);
            self.end = self.end.max(header.log_time);
        }
        let offset = self.records.len() as u64;
        self.index
            .entry(header.channel_id)
            .or_default()
            .push(MessageIndexEntry {
                log_time: header.log_time,
                offset,
            });
        // the message header: channel id, sequence, log time, publish time; the record's
        // length is filled in once the data is there
        const HEADER_LEN: usize = 2 + 4 + 8 + 8;
        let r = &mut self.records;
        let start = r.len();
        r.push(op::MESSAGE);
        r.extend_from_slice(&[0; 8]);
        r.extend_from_slice(&header.channel_id.to_le_bytes());
        r.extend_from_slice(&header.sequence.to_le_bytes());
        r.extend_from_slice(&header.log_time.to_le_bytes());
        r.extend_from_slice(&header.publish_time.to_le_bytes());
        write(r);
        let len = (r.len() - start - 9) as u64;
        debug_assert!(len >= HEADER_LEN as u64);
        r[start + 1..start + 9].copy_from_slice(&len.to_le_bytes());
        self.messages += 1;
    }

    /// Compresses the records into a chunk record.
    pub fn finish(self, compression: Compression) -> Result<BuiltChunk> {
        let compressed = compression.compress(&self.records)?;
        let header = ChunkHeader {
            message_start_time: self.start,
            message_end_time: self.end,
            uncompressed_size: self.records.len() as u64,
            uncompressed_crc: crc32fast::hash(&self.records),
            compression: compression.name().into(),
            compressed_size: compressed.len() as u64,
        };
        let mut body = serialise(&header);
        body.extend_from_slice(&compressed);
        Ok(BuiltChunk {
            header,
            body,
            index: self.index,
        })
    }
}

/// The writer. Call [`McapWriter::finish`] to get a complete file.
pub struct McapWriter<W: Write> {
    out: Counting<W>,
    schemas: BTreeMap<u16, SchemaRecord>,
    channels: BTreeMap<u16, Channel>,
    stats: Statistics,
    chunk_indexes: Vec<ChunkIndex>,
    attachment_indexes: Vec<mcap::records::AttachmentIndex>,
    metadata_indexes: Vec<mcap::records::MetadataIndex>,
    own: ChunkBuilder,
    compression: Compression,
}

impl<W: Write> McapWriter<W> {
    /// Starts a file: magic and header.
    pub fn new(out: W, profile: &str, library: &str) -> Result<Self> {
        let mut out = Counting {
            out,
            offset: 0,
            crc: crc32fast::Hasher::new(),
        };
        out.write(MAGIC)?;
        out.record(
            op::HEADER,
            &serialise(&Header {
                profile: profile.into(),
                library: library.into(),
            }),
        )?;
        Ok(McapWriter {
            out,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            stats: Statistics::default(),
            chunk_indexes: Vec::new(),
            attachment_indexes: Vec::new(),
            metadata_indexes: Vec::new(),
            own: ChunkBuilder::default(),
            compression: Compression::default(),
        })
    }

    /// Sets the compression of the chunks the writer builds itself.
    pub fn set_compression(&mut self, compression: Compression) {
        self.compression = compression;
    }

    pub fn max_schema_id(&self) -> u16 {
        self.schemas.keys().next_back().copied().unwrap_or(0)
    }

    pub fn max_channel_id(&self) -> u16 {
        self.channels.keys().next_back().copied().unwrap_or(0)
    }

    /// Registers a schema for the summary. Returns false if the id was known with other content.
    pub fn note_schema(&mut self, schema: SchemaRecord) -> bool {
        match self.schemas.get(&schema.id) {
            Some(known) => known == &schema,
            None => {
                self.schemas.insert(schema.id, schema);
                self.stats.schema_count = self.schemas.len() as u16;
                true
            }
        }
    }

    /// Registers a channel for the summary. Returns false if the id was known with other content.
    pub fn note_channel(&mut self, channel: Channel) -> bool {
        match self.channels.get(&channel.id) {
            Some(known) => known == &channel,
            None => {
                self.channels.insert(channel.id, channel);
                self.stats.channel_count = self.channels.len() as u32;
                true
            }
        }
    }

    /// Writes a schema record in the data section (once per id).
    pub fn schema(&mut self, schema: SchemaRecord) -> Result<()> {
        if self.schemas.contains_key(&schema.id) {
            if self.schemas[&schema.id] != schema {
                return Err(WriteError::SchemaTwice { id: schema.id });
            }
            return Ok(());
        }
        self.out.record(
            op::SCHEMA,
            &schema_body(schema.id, &schema.name, &schema.encoding, &schema.data),
        )?;
        self.note_schema(schema);
        Ok(())
    }

    /// Writes a channel record in the data section (once per id).
    pub fn channel(&mut self, channel: Channel) -> Result<()> {
        if let Some(known) = self.channels.get(&channel.id) {
            if known != &channel {
                return Err(WriteError::ChannelTwice { id: channel.id });
            }
            return Ok(());
        }
        self.out.record(op::CHANNEL, &serialise(&channel))?;
        self.note_channel(channel);
        Ok(())
    }

    /// Counts `n` messages of a channel, from `start` to `end` in log time.
    fn count_messages(&mut self, channel_id: u16, n: u64, start: u64, end: u64) {
        if n == 0 {
            return;
        }
        if self.stats.message_count == 0 {
            self.stats.message_start_time = start;
            self.stats.message_end_time = end;
        } else {
            self.stats.message_start_time = self.stats.message_start_time.min(start);
            self.stats.message_end_time = self.stats.message_end_time.max(end);
        }
        self.stats.message_count += n;
        *self
            .stats
            .channel_message_counts
            .entry(channel_id)
            .or_insert(0) += n;
    }

    fn count_index(&mut self, index: &ChunkMessageIndex) {
        for (&channel, entries) in index {
            let times = entries.iter().map(|e| e.log_time);
            let (start, end) = (times.clone().min(), times.max());
            if let (Some(start), Some(end)) = (start, end) {
                self.count_messages(channel, entries.len() as u64, start, end);
            }
        }
    }

    /// Copies an input chunk record byte for byte (`body` is the record after opcode and
    /// length), followed by a message index built from its decompressed content.
    pub fn copy_chunk(
        &mut self,
        header: &ChunkHeader,
        body: &[u8],
        index: &ChunkMessageIndex,
    ) -> Result<()> {
        self.count_index(index);
        self.write_chunk(header, body, index)
    }

    /// Writes a chunk built with [`ChunkBuilder`] (its channels must have been written).
    pub fn write_built_chunk(&mut self, chunk: &BuiltChunk) -> Result<()> {
        if let Some(id) = chunk
            .index
            .keys()
            .find(|id| !self.channels.contains_key(id))
        {
            return Err(WriteError::UnknownChannel { id: *id });
        }
        self.count_index(&chunk.index);
        self.write_chunk(&chunk.header, &chunk.body, &chunk.index)
    }

    fn write_chunk(
        &mut self,
        header: &ChunkHeader,
        body: &[u8],
        index: &ChunkMessageIndex,
    ) -> Result<()> {
        let chunk_start = self.out.offset;
        self.out.record(op::CHUNK, body)?;
        let chunk_length = self.out.offset - chunk_start;
        let index_start = self.out.offset;
        let mut message_index_offsets = BTreeMap::new();
        for (&channel_id, entries) in index {
            message_index_offsets.insert(channel_id, self.out.offset);
            self.out
                .record(op::MESSAGE_INDEX, &message_index_body(channel_id, entries))?;
        }
        self.chunk_indexes.push(ChunkIndex {
            message_start_time: header.message_start_time,
            message_end_time: header.message_end_time,
            chunk_start_offset: chunk_start,
            chunk_length,
            message_index_offsets,
            message_index_length: self.out.offset - index_start,
            compression: header.compression.clone(),
            compressed_size: header.compressed_size,
            uncompressed_size: header.uncompressed_size,
        });
        self.stats.chunk_count += 1;
        Ok(())
    }

    /// Adds a message to posefix's own chunks (its channel must have been written).
    pub fn message(&mut self, header: &MessageHeader, data: &[u8]) -> Result<()> {
        if !self.channels.contains_key(&header.channel_id) {
            return Err(WriteError::UnknownChannel {
                id: header.channel_id,
            });
        }
        if self.own.records.capacity() == 0 {
            self.own = ChunkBuilder::with_capacity(OWN_CHUNK_SIZE + (64 << 10));
        }
        self.own.push(header, data);
        if self.own.len() >= OWN_CHUNK_SIZE {
            self.flush_own_chunk()?;
        }
        Ok(())
    }

    /// Closes the current chunk of posefix's own messages, if any.
    pub fn flush_own_chunk(&mut self) -> Result<()> {
        if self.own.is_empty() {
            return Ok(());
        }
        let chunk = std::mem::take(&mut self.own).finish(self.compression)?;
        self.count_index(&chunk.index);
        self.write_chunk(&chunk.header, &chunk.body, &chunk.index)
    }

    /// Copies a record that lives outside chunks (a loose message, an attachment, metadata, a
    /// private record) byte for byte, indexing it.
    pub fn copy_record(
        &mut self,
        opcode: u8,
        body: &[u8],
        record: &mcap::records::Record<'_>,
    ) -> Result<()> {
        use mcap::records::Record;
        let start = self.out.offset;
        match record {
            Record::Message { header, data } => {
                // loose input messages are gathered into chunks too
                return self.message(header, data);
            }
            Record::Schema { header, data } => {
                return self.schema(SchemaRecord {
                    id: header.id,
                    name: header.name.clone(),
                    encoding: header.encoding.clone(),
                    data: data.to_vec(),
                });
            }
            Record::Channel(c) => return self.channel(c.clone()),
            _ => {}
        }
        self.out.record(opcode, body)?;
        let length = self.out.offset - start;
        match record {
            Record::Attachment { header, data, .. } => {
                self.attachment_indexes
                    .push(mcap::records::AttachmentIndex {
                        offset: start,
                        length,
                        log_time: header.log_time,
                        create_time: header.create_time,
                        data_size: data.len() as u64,
                        name: header.name.clone(),
                        media_type: header.media_type.clone(),
                    });
                self.stats.attachment_count += 1;
            }
            Record::Metadata(m) => {
                self.metadata_indexes.push(mcap::records::MetadataIndex {
                    offset: start,
                    length,
                    name: m.name.clone(),
                });
                self.stats.metadata_count += 1;
            }
            _ => {}
        }
        Ok(())
    }

    /// Writes an attachment of posefix's own.
    pub fn attach(
        &mut self,
        log_time: u64,
        create_time: u64,
        name: &str,
        media_type: &str,
        data: &[u8],
    ) -> Result<()> {
        let mut body = Vec::with_capacity(40 + name.len() + media_type.len() + data.len());
        body.extend_from_slice(&log_time.to_le_bytes());
        body.extend_from_slice(&create_time.to_le_bytes());
        for s in [name.as_bytes(), media_type.as_bytes()] {
            body.extend_from_slice(&(s.len() as u32).to_le_bytes());
            body.extend_from_slice(s);
        }
        body.extend_from_slice(&(data.len() as u64).to_le_bytes());
        body.extend_from_slice(data);
        let crc = crc32fast::hash(&body);
        body.extend_from_slice(&crc.to_le_bytes());
        let record = mcap::parse_record(op::ATTACHMENT, &body)?.into_owned();
        self.copy_record(op::ATTACHMENT, &body, &record)
    }

    /// Writes the data end, the summary and the footer; returns the output and its statistics.
    pub fn finish(mut self) -> Result<(W, Statistics)> {
        self.flush_own_chunk()?;
        let data_section_crc = self.out.crc.clone().finalize();
        self.out
            .record(op::DATA_END, &serialise(&DataEnd { data_section_crc }))?;

        // the summary has its own CRC, over everything from its start through the footer's
        // offsets
        self.out.crc = crc32fast::Hasher::new();
        let summary_start = self.out.offset;
        let mut offsets = Vec::new();
        let mut group =
            |out: &mut Counting<W>, opcode: u8, bodies: Vec<Vec<u8>>| -> std::io::Result<()> {
                if bodies.is_empty() {
                    return Ok(());
                }
                let start = out.offset;
                for b in bodies {
                    out.record(opcode, &b)?;
                }
                offsets.push(SummaryOffset {
                    group_opcode: opcode,
                    group_start: start,
                    group_length: out.offset - start,
                });
                Ok(())
            };
        let schemas = self
            .schemas
            .values()
            .map(|s| schema_body(s.id, &s.name, &s.encoding, &s.data))
            .collect();
        group(&mut self.out, op::SCHEMA, schemas)?;
        group(
            &mut self.out,
            op::CHANNEL,
            self.channels.values().map(serialise).collect(),
        )?;
        group(&mut self.out, op::STATISTICS, vec![serialise(&self.stats)])?;
        group(
            &mut self.out,
            op::CHUNK_INDEX,
            self.chunk_indexes.iter().map(serialise).collect(),
        )?;
        group(
            &mut self.out,
            op::ATTACHMENT_INDEX,
            self.attachment_indexes.iter().map(serialise).collect(),
        )?;
        group(
            &mut self.out,
            op::METADATA_INDEX,
            self.metadata_indexes.iter().map(serialise).collect(),
        )?;
        let summary_offset_start = self.out.offset;
        for o in &offsets {
            self.out.record(op::SUMMARY_OFFSET, &serialise(o))?;
        }
        self.out.write(&[op::FOOTER])?;
        self.out.write(&20u64.to_le_bytes())?;
        self.out.write(&summary_start.to_le_bytes())?;
        self.out.write(&summary_offset_start.to_le_bytes())?;
        let summary_crc = self.out.crc.clone().finalize();
        self.out.write(&summary_crc.to_le_bytes())?;
        self.out.write(MAGIC)?;
        self.out.out.flush()?;
        Ok((self.out.out, self.stats))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::borrow::Cow;

    fn channel(id: u16, schema_id: u16, topic: &str) -> Channel {
        Channel {
            id,
            schema_id,
            topic: topic.into(),
            message_encoding: "cdr".into(),
            metadata: BTreeMap::new(),
        }
    }

    /// Writes a file with the crate's own writer, copies its chunks through ours, and reads the
    /// result back with the crate's readers: messages, summary and indexes must hold.
    #[test]
    fn copied_chunks_read_back_with_the_mcap_crate() {
        let mut original = Vec::new();
        {
            let mut w = mcap::WriteOptions::new()
                .profile("ros2")
                .chunk_size(Some(64))
                .create(Cursor::new(&mut original))
                .unwrap();
            let s = w.add_schema("pkg/msg/T", "ros2msg", b"int32 a").unwrap();
            let c = w.add_channel(s, "/a", "cdr", &BTreeMap::new()).unwrap();
            for i in 0..20u32 {
                let h = MessageHeader {
                    channel_id: c,
                    sequence: i,
                    log_time: 100 + u64::from(i),
                    publish_time: 7,
                };
                w.write_to_known_channel(&h, &i.to_le_bytes().repeat(8))
                    .unwrap();
            }
            w.finish().unwrap();
        }

        let mut out = McapWriter::new(Vec::new(), "ros2", "test").unwrap();
        let mut reader = mcap::sans_io::linear_reader::LinearReader::new_with_options(
            mcap::sans_io::linear_reader::LinearReaderOptions::default().with_emit_chunks(true),
        );
        let mut fed = false;
        while let Some(event) = reader.next_event() {
            match event.unwrap() {
                mcap::sans_io::linear_reader::LinearReadEvent::ReadRequest(_) => {
                    if !fed {
                        let buf = reader.insert(original.len());
                        buf.copy_from_slice(&original);
                        reader.notify_read(original.len());
                        fed = true;
                    } else {
                        reader.notify_read(0);
                    }
                }
                mcap::sans_io::linear_reader::LinearReadEvent::Record { opcode, data } => {
                    let body = data.to_vec();
                    match mcap::parse_record(opcode, &body).unwrap() {
                        mcap::records::Record::Chunk { header, data } => {
                            let contents = crate::io::chunk::decompress(&header, &data).unwrap();
                            let parsed = crate::io::chunk::parse(&contents).unwrap();
                            for r in &parsed.records {
                                match r {
                                    mcap::records::Record::Schema { header, data } => {
                                        out.note_schema(SchemaRecord {
                                            id: header.id,
                                            name: header.name.clone(),
                                            encoding: header.encoding.clone(),
                                            data: data.to_vec(),
                                        });
                                    }
                                    mcap::records::Record::Channel(c) => {
                                        out.note_channel(c.clone());
                                    }
                                    _ => {}
                                }
                            }
                            out.copy_chunk(&header, &body, &parsed.index).unwrap();
                        }
                        other @ (mcap::records::Record::Attachment { .. }
                        | mcap::records::Record::Metadata(_)) => {
                            out.copy_record(opcode, &body, &other).unwrap();
                        }
                        _ => {}
                    }
                }
            }
        }
        out.schema(SchemaRecord {
            id: 2,
            name: "posefix/T".into(),
            encoding: "ros2msg".into(),
            data: b"uint8 b".to_vec(),
        })
        .unwrap();
        out.channel(channel(9, 2, "/posefix/b")).unwrap();
        for i in 0..3u64 {
            let h = MessageHeader {
                channel_id: 9,
                sequence: i as u32,
                log_time: 200 + i,
                publish_time: 200 + i,
            };
            out.message(&h, &[i as u8]).unwrap();
        }
        out.attach(5, 6, "x.json", "application/json", b"{}")
            .unwrap();
        let (bytes, stats) = out.finish().unwrap();
        assert_eq!(stats.message_count, 23);

        let messages: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(messages.len(), 23);
        assert_eq!(
            messages[5].data,
            Cow::<[u8]>::Owned(5u32.to_le_bytes().repeat(8))
        );
        assert_eq!(messages[22].channel.topic, "/posefix/b");
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let st = summary.stats.clone().unwrap();
        assert_eq!(
            (
                st.message_count,
                st.channel_count,
                st.schema_count,
                st.attachment_count
            ),
            (23, 2, 2, 1)
        );
        assert_eq!(st.channel_message_counts[&9], 3);
        assert!(summary.chunk_indexes.len() > 2);
        // the indexed reader finds every message through the chunk and message indexes
        let mut n = 0;
        for ci in summary
            .chunk_indexes
            .iter()
            .filter(|c| !c.message_index_offsets.is_empty())
        {
            n += summary
                .read_message_indexes(&bytes, ci)
                .unwrap()
                .values()
                .map(Vec::len)
                .sum::<usize>();
        }
        assert_eq!(n, 23);
        assert_eq!(summary.attachment_indexes[0].name, "x.json");
        let att = mcap::read::attachment(&bytes, &summary.attachment_indexes[0]).unwrap();
        assert_eq!(&att.data[..], b"{}");
    }
}
