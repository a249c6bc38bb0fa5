//! The output log: a file written under a temporary name in its folder and renamed into place
//! only when complete, or stdout (`-`, never a terminal). Input chunks are copied through as
//! they are; posefix's own messages go into chunks of their own (see [`super::mcap_writer`]).

use super::mcap_writer::{
    BuiltChunk, ChunkMessageIndex, Compression, McapWriter, SchemaRecord, WriteError,
};
use mcap::records::{Channel, ChunkHeader, MessageHeader, Record};
use mcap::Attachment;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};

/// Why the output could not be written, naming the file where there is one.
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    #[error("refusing to write binary MCAP to a terminal: redirect stdout or give -o FILE")]
    StdoutTerminal,
    #[error(
        "refusing to write binary MCAP to a terminal ({}): redirect it or give -o FILE",
        path.display()
    )]
    Terminal { path: PathBuf },
    #[error("cannot open {} for writing", path.display())]
    Open {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot create {}", path.display())]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A record of a copied chunk contradicts one seen before.
    #[error("schema id {id} is defined twice with different content")]
    SchemaTwice { id: u16 },
    #[error("channel id {id} is defined twice with different content")]
    ChannelTwice { id: u16 },
    /// No id is left for a schema or channel of posefix's own.
    #[error("the input uses every {what} id")]
    NoIdLeft { what: &'static str },
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error("cannot finish the output MCAP")]
    Finish(#[source] WriteError),
    #[error("cannot flush the output")]
    Flush(#[source] std::io::Error),
    /// The output just written does not read back as complete (a bug or the disk's).
    #[error("the output written is not complete, not renamed into place")]
    Incomplete(#[source] super::complete::Incomplete),
    #[error("cannot move {} to {}", from.display(), to.display())]
    Move {
        from: PathBuf,
        to: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

type Result<T, E = SinkError> = std::result::Result<T, E>;

/// Counts of what went into the output.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Written {
    pub messages: u64,
    pub chunks: u32,
    pub attachments: u32,
    pub metadata: u32,
}

/// Where the bytes go.
enum Target {
    File {
        tmp: PathBuf,
        dest: PathBuf,
    },
    /// Stdout, or a path that is not a regular file (`/dev/stdout`, a named pipe): written
    /// as it goes, never replaced.
    Stream,
}

/// Output buffer size. Small records gather here; a chunk copied through is larger and goes
/// to the file in one write, not through the buffer.
const OUT_BUFFER: usize = 64 << 10;

/// The output log, written into `W`: a file or stdout ([`Sink::create`]), or any writer such
/// as a `Vec<u8>` ([`Sink::new`]).
pub struct Sink<W: Write = Box<dyn Write + Send>> {
    writer: Option<McapWriter<W>>,
    target: Target,
    /// Ids posefix's own schemas and channels start after (the input's largest, when known
    /// before any of ours is added).
    reserved_schema_id: u16,
    reserved_channel_id: u16,
}

impl Sink {
    /// Starts an output at `dest` (`-` for stdout) with the given MCAP profile.
    pub fn create(dest: &Path, profile: &str) -> Result<Sink> {
        let (out, target): (Box<dyn Write + Send>, Target) = if dest == Path::new("-") {
            if std::io::stdout().is_terminal() {
                return Err(SinkError::StdoutTerminal);
            }
            (
                Box::new(BufWriter::with_capacity(OUT_BUFFER, std::io::stdout())),
                Target::Stream,
            )
        } else if std::fs::metadata(dest).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
            // a device or a pipe: a temporary file renamed over it would replace it
            let file = std::fs::OpenOptions::new()
                .write(true)
                .open(dest)
                .map_err(|source| SinkError::Open {
                    path: dest.to_path_buf(),
                    source,
                })?;
            if file.is_terminal() {
                return Err(SinkError::Terminal {
                    path: dest.to_path_buf(),
                });
            }
            let file = Named::new(file, dest.display().to_string());
            (
                Box::new(BufWriter::with_capacity(OUT_BUFFER, file)),
                Target::Stream,
            )
        } else {
            let dir = match dest.parent() {
                Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                _ => PathBuf::from("."),
            };
            let name = dest
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "out".into());
            let tmp = dir.join(format!(".{name}.posefix-{}.tmp", std::process::id()));
            let file = File::create(&tmp).map_err(|source| SinkError::Create {
                path: tmp.clone(),
                source,
            })?;
            // from here until it is renamed or removed, a signal removes it too
            temporaries::register(&tmp);
            let file = Named::new(
                file,
                format!("{} (as its temporary {})", dest.display(), tmp.display()),
            );
            (
                Box::new(BufWriter::with_capacity(OUT_BUFFER, file)),
                Target::File {
                    tmp,
                    dest: dest.to_path_buf(),
                },
            )
        };
        // from here on, dropping the sink removes the temporary file
        let mut sink = Sink {
            writer: None,
            target,
            reserved_schema_id: 0,
            reserved_channel_id: 0,
        };
        sink.writer = Some(McapWriter::new(out, profile, LIBRARY)?);
        Ok(sink)
    }

    /// Writes the summary and footer, then renames the file into place.
    pub fn finish(self) -> Result<Written> {
        Ok(self.finish_into()?.0)
    }
}

/// The `library` field of the header record.
const LIBRARY: &str = concat!("posefix ", env!("CARGO_PKG_VERSION"));

impl<W: Write> Sink<W> {
    /// Starts an output into `out` with the given MCAP profile: every byte goes to `out` as it
    /// is written, and [`Sink::finish_into`] gives it back.
    pub fn new(out: W, profile: &str) -> Result<Sink<W>> {
        Ok(Sink {
            writer: Some(McapWriter::new(out, profile, LIBRARY)?),
            target: Target::Stream,
            reserved_schema_id: 0,
            reserved_channel_id: 0,
        })
    }

    fn w(&mut self) -> &mut McapWriter<W> {
        self.writer.as_mut().expect("sink used after finish")
    }

    /// Makes posefix's own ids start after these (the input's largest schema and channel ids,
    /// when the input's summary gives them up front).
    pub fn reserve_ids(&mut self, schema_id: u16, channel_id: u16) {
        self.reserved_schema_id = self.reserved_schema_id.max(schema_id);
        self.reserved_channel_id = self.reserved_channel_id.max(channel_id);
    }

    /// Registers a schema of a copied chunk for the summary.
    pub fn note_schema(&mut self, schema: SchemaRecord) -> Result<()> {
        let id = schema.id;
        if !self.w().note_schema(schema) {
            return Err(SinkError::SchemaTwice { id });
        }
        Ok(())
    }

    /// Registers a channel of a copied chunk for the summary.
    pub fn note_channel(&mut self, channel: Channel) -> Result<()> {
        let id = channel.id;
        if !self.w().note_channel(channel) {
            return Err(SinkError::ChannelTwice { id });
        }
        Ok(())
    }

    /// Copies an input chunk record as it is, with a message index.
    pub fn copy_chunk(
        &mut self,
        header: &ChunkHeader,
        body: &[u8],
        index: &ChunkMessageIndex,
    ) -> Result<()> {
        Ok(self.w().copy_chunk(header, body, index)?)
    }

    /// Copies a record found outside chunks (schemas, channels, loose messages, attachments,
    /// metadata, private records). Summary, index and framing records are rebuilt, not copied.
    pub fn copy_record(&mut self, opcode: u8, body: &[u8], record: &Record<'_>) -> Result<()> {
        match record {
            Record::Schema { .. }
            | Record::Channel(_)
            | Record::Message { .. }
            | Record::Attachment { .. }
            | Record::Metadata(_) => self.w().copy_record(opcode, body, record)?,
            Record::Unknown { opcode, .. } if *opcode >= 0x80 => {
                self.w().copy_record(*opcode, body, record)?
            }
            _ => {}
        }
        Ok(())
    }

    /// Adds a schema of posefix's own, with an id after every input schema.
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> Result<u16> {
        let base = self.reserved_schema_id.max(self.w().max_schema_id());
        let id = base
            .checked_add(1)
            .ok_or(SinkError::NoIdLeft { what: "schema" })?;
        self.w().schema(SchemaRecord {
            id,
            name: name.into(),
            encoding: encoding.into(),
            data: data.to_vec(),
        })?;
        Ok(id)
    }

    /// Adds a channel of posefix's own, with an id after every input channel.
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16> {
        let base = self.reserved_channel_id.max(self.w().max_channel_id());
        let id = base
            .checked_add(1)
            .ok_or(SinkError::NoIdLeft { what: "channel" })?;
        self.w().channel(Channel {
            id,
            schema_id,
            topic: topic.into(),
            message_encoding: encoding.into(),
            metadata: metadata.clone(),
        })?;
        Ok(id)
    }

    /// Writes a chunk of posefix's own messages built elsewhere (see [`super::mcap_writer::ChunkBuilder`]).
    pub fn write_built_chunk(&mut self, chunk: &BuiltChunk) -> Result<()> {
        Ok(self.w().write_built_chunk(chunk)?)
    }

    /// Sets the compression of the chunks the sink builds itself.
    pub fn set_compression(&mut self, compression: Compression) {
        self.w().set_compression(compression)
    }

    /// Writes a message of posefix's own (into its own chunks).
    pub fn write(&mut self, header: &MessageHeader, data: &[u8]) -> Result<()> {
        Ok(self.w().message(header, data)?)
    }

    pub fn attach(&mut self, a: &Attachment<'_>) -> Result<()> {
        Ok(self
            .w()
            .attach(a.log_time, a.create_time, &a.name, &a.media_type, &a.data)?)
    }

    /// Writes the summary and footer, renames a file into place, and gives the writer back.
    pub fn finish_into(mut self) -> Result<(Written, W)> {
        let writer = self.writer.take().expect("finish called twice");
        let (mut out, stats) = writer.finish().map_err(SinkError::Finish)?;
        out.flush().map_err(SinkError::Flush)?;
        if let Target::File { tmp, dest } = &self.target {
            // the one definition of a complete output, on what was just written, before it
            // takes the output's name
            if let Err(e) = super::complete::check_output(tmp, stats.message_count) {
                let _ = std::fs::remove_file(tmp);
                temporaries::unregister(tmp);
                return Err(SinkError::Incomplete(e));
            }
            let renamed = std::fs::rename(tmp, dest);
            temporaries::unregister(tmp);
            renamed.map_err(|source| SinkError::Move {
                from: tmp.clone(),
                to: dest.clone(),
                source,
            })?;
        }
        let written = Written {
            messages: stats.message_count,
            chunks: stats.chunk_count,
            attachments: stats.attachment_count,
            metadata: stats.metadata_count,
        };
        Ok((written, out))
    }
}

impl<W: Write> Drop for Sink<W> {
    /// An unfinished output leaves nothing behind.
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            if let Target::File { tmp, .. } = &self.target {
                let _ = std::fs::remove_file(tmp);
                temporaries::unregister(tmp);
            }
        }
    }
}

/// A file that names itself in its write errors: a full disk says which output could not be
/// written ("cannot write out.mcap (as its temporary .out.mcap.posefix-7.tmp): No space left
/// on device"), not only the OS error.
struct Named<F> {
    file: F,
    name: String,
}

impl<F> Named<F> {
    fn new(file: F, name: String) -> Self {
        Named { file, name }
    }

    fn named(&self, e: std::io::Error) -> std::io::Error {
        std::io::Error::new(e.kind(), format!("cannot write {}: {e}", self.name))
    }
}

impl<F: Write> Write for Named<F> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file.write(buf).map_err(|e| self.named(e))
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.file.write_all(buf).map_err(|e| self.named(e))
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush().map_err(|e| self.named(e))
    }
}

/// The temporary outputs of this process not yet renamed or removed, for
/// [`remove_temporaries`] when a signal ends the process.
mod temporaries {
    use std::path::{Path, PathBuf};
    use std::sync::Mutex;

    static FILES: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

    pub(super) fn register(path: &Path) {
        FILES
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(path.to_path_buf());
    }

    pub(super) fn unregister(path: &Path) {
        let mut files = FILES.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = files.iter().position(|p| p == path) {
            files.swap_remove(i);
        }
    }

    pub(super) fn remove_all() -> usize {
        let files = std::mem::take(&mut *FILES.lock().unwrap_or_else(|e| e.into_inner()));
        // a file, or a bag's temporary folder with what is in it
        files
            .iter()
            .filter(|p| std::fs::remove_file(p).is_ok() || std::fs::remove_dir_all(p).is_ok())
            .count()
    }
}

/// Removes every temporary output of this process that is not renamed into place yet (the
/// `.NAME.posefix-PID.tmp` files and bag folders), and returns how many. For the binary's
/// signal handler (Ctrl-C, SIGTERM), which then ends the process as the signal would have; an
/// output already renamed stays.
pub fn remove_temporaries() -> usize {
    temporaries::remove_all()
}

/// Registers a temporary output of another kind (a bag's temporary folder, see
/// [`super::bag`]) for [`remove_temporaries`] until [`unregister_temporary`].
pub(crate) fn register_temporary(path: &Path) {
    temporaries::register(path)
}

/// Takes back a path [`register_temporary`] registered (renamed into place, or removed).
pub(crate) fn unregister_temporary(path: &Path) {
    temporaries::unregister(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A writer whose every write fails as a full disk does.
    struct Full;

    impl Write for Full {
        fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
            Err(std::io::Error::from_raw_os_error(28))
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_write_error_names_the_output_and_its_temporary() {
        let mut f = Named::new(
            Full,
            "out.mcap (as its temporary ./.out.mcap.posefix-7.tmp)".into(),
        );
        let e = f.write_all(b"x").unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::StorageFull);
        assert!(
            e.to_string().starts_with(
                "cannot write out.mcap (as its temporary ./.out.mcap.posefix-7.tmp): No space left on device"
            ),
            "{e}"
        );
    }
}
