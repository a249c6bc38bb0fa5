//! Writing the output MCAP: every input record copied through with its ids and times, plus the
//! channels posefix adds. Chunked, indexed, zstd, with statistics. The file is written under a
//! temporary name in the output's folder and renamed into place only when complete.

use anyhow::{Context, Result};
use mcap::records::{MessageHeader, Metadata, Record};
use mcap::write::PrivateRecordOptions;
use mcap::{Attachment, WriteOptions, Writer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Counts of what went into the output.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Written {
    pub messages: u64,
    pub attachments: u64,
    pub metadata: u64,
}

/// The output log.
pub struct Sink {
    writer: Option<Writer<BufWriter<File>>>,
    tmp: PathBuf,
    dest: PathBuf,
    max_schema_id: u16,
    max_channel_id: u16,
    pub written: Written,
}

impl Sink {
    /// Starts an output at `dest` with the given MCAP profile (`ros2` for rosbag2 logs).
    pub fn create(dest: &Path, profile: &str) -> Result<Sink> {
        let dir = match dest.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let file_name = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        let tmp = dir.join(format!(".{file_name}.posefix-{}.tmp", std::process::id()));
        let file =
            File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        let options = WriteOptions::new()
            .profile(profile)
            .library(concat!("posefix ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(4 << 20));
        let writer = options
            .create(BufWriter::with_capacity(1 << 20, file))
            .context("cannot start the output MCAP")?;
        Ok(Sink {
            writer: Some(writer),
            tmp,
            dest: dest.to_path_buf(),
            max_schema_id: 0,
            max_channel_id: 0,
            written: Written::default(),
        })
    }

    fn w(&mut self) -> &mut Writer<BufWriter<File>> {
        self.writer.as_mut().expect("sink used after finish")
    }

    /// Copies one input record. Index, summary and framing records are not copied: the writer
    /// rebuilds them for the new file.
    pub fn copy(&mut self, record: &Record<'_>) -> Result<()> {
        match record {
            Record::Schema { header, data } => {
                self.max_schema_id = self.max_schema_id.max(header.id);
                self.w()
                    .add_schema_with_id(header.id, &header.name, &header.encoding, data)?;
            }
            Record::Channel(c) => {
                self.max_channel_id = self.max_channel_id.max(c.id);
                self.w().add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                )?;
            }
            Record::Message { header, data } => self.write(header, data)?,
            Record::Attachment { header, data, .. } => {
                self.w().attach(&Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name.clone(),
                    media_type: header.media_type.clone(),
                    data: std::borrow::Cow::Borrowed(data),
                })?;
                self.written.attachments += 1;
            }
            Record::Metadata(m) => {
                self.w().write_metadata(m)?;
                self.written.metadata += 1;
            }
            Record::Unknown { opcode, data } if *opcode >= 0x80 => {
                self.w().write_private_record(
                    *opcode,
                    data,
                    PrivateRecordOptions::IncludeInChunks.into(),
                )?;
            }
            _ => {}
        }
        Ok(())
    }

    /// Adds a schema of posefix's own, with an id after every input schema.
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> Result<u16> {
        let id = self
            .max_schema_id
            .checked_add(1)
            .context("the input uses every schema id")?;
        self.max_schema_id = id;
        Ok(self.w().add_schema_with_id(id, name, encoding, data)?)
    }

    /// Adds a channel of posefix's own, with an id after every input channel.
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16> {
        let id = self
            .max_channel_id
            .checked_add(1)
            .context("the input uses every channel id")?;
        self.max_channel_id = id;
        Ok(self
            .w()
            .add_channel_with_id(id, schema_id, topic, encoding, metadata)?)
    }

    pub fn write(&mut self, header: &MessageHeader, data: &[u8]) -> Result<()> {
        self.w().write_to_known_channel(header, data)?;
        self.written.messages += 1;
        Ok(())
    }

    pub fn attach(&mut self, attachment: &Attachment<'_>) -> Result<()> {
        self.w().attach(attachment)?;
        self.written.attachments += 1;
        Ok(())
    }

    pub fn write_metadata(&mut self, metadata: &Metadata) -> Result<()> {
        self.w().write_metadata(metadata)?;
        self.written.metadata += 1;
        Ok(())
    }

    /// Writes the summary and footer, then renames the file into place.
    pub fn finish(mut self) -> Result<Written> {
        let mut writer = self.writer.take().expect("finish called twice");
        writer.finish().context("cannot finish the output MCAP")?;
        let file = writer
            .into_inner()
            .into_inner()
            .map_err(|e| e.into_error())
            .context("cannot flush the output")?;
        file.sync_all().ok();
        drop(file);
        std::fs::rename(&self.tmp, &self.dest).with_context(|| {
            format!(
                "cannot move {} to {}",
                self.tmp.display(),
                self.dest.display()
            )
        })?;
        Ok(self.written.clone())
    }
}

impl Drop for Sink {
    /// An unfinished output leaves nothing behind.
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}
