//! Where posefix's own chunks go in the output. Each is encoded on a worker, and written before
//! the input chunk a fixed count of input chunks after the one whose handling cut it, or
//! earlier when too many wait. Both are counts, never timings, so the output bytes do not
//! depend on which worker finishes first or on the number of threads.

use super::output::{encode_batch, EncodeContext, OutputBatch};
use super::PipelineError;
use crate::io::mcap_writer::{BuiltChunk, WriteError};
use crate::io::sink::Sink;
use std::collections::VecDeque;
use std::io::Write;
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::Arc;

/// An own chunk is written before the input chunk this many input chunks after the one whose
/// handling cut it, or earlier when more than [`OWN_PENDING`] wait. Long enough that the chunk
/// jobs queued before its encoding are done by then, so the main thread rarely waits for it.
const OWN_DELAY: u64 = 16;
/// Own chunks that may wait to be written (each holds up to 256 scans' messages).
const OWN_PENDING: usize = 16;

type Result<T, E = PipelineError> = std::result::Result<T, E>;

/// A chunk of posefix's own: built where it was cut (one thread) or coming from a worker.
enum OwnChunk {
    Ready(Result<BuiltChunk, WriteError>),
    Pending(Receiver<Result<BuiltChunk, WriteError>>),
}

/// The own chunks cut and not written yet, in order, each with the input chunk it goes before.
pub(super) struct OwnChunks {
    queue: VecDeque<(u64, OwnChunk)>,
    /// Input chunks handled so far.
    input_chunks: u64,
}

impl OwnChunks {
    pub(super) fn new() -> OwnChunks {
        OwnChunks {
            queue: VecDeque::new(),
            input_chunks: 0,
        }
    }

    /// Before an input chunk is handled: writes the own chunks due before it (there are none
    /// before the output has a sink).
    pub(super) fn before_input_chunk<W: Write>(
        &mut self,
        sink: Option<&mut Sink<W>>,
    ) -> Result<()> {
        if let Some(sink) = sink {
            while self
                .queue
                .front()
                .is_some_and(|(due, _)| *due <= self.input_chunks)
            {
                self.write_oldest(sink)?;
            }
        }
        self.input_chunks += 1;
        Ok(())
    }

    /// Sends a batch to be encoded and compressed (on `pool`, or here with one thread).
    pub(super) fn schedule<W: Write>(
        &mut self,
        (batch, cx): (OutputBatch, Arc<EncodeContext>),
        pool: &rayon::ThreadPool,
        sink: &mut Sink<W>,
    ) -> Result<()> {
        let chunk = if pool.current_num_threads() == 1 {
            OwnChunk::Ready(encode_batch(batch, &cx))
        } else {
            let (tx, rx) = sync_channel(1);
            pool.spawn(move || {
                let _ = tx.send(encode_batch(batch, &cx));
            });
            OwnChunk::Pending(rx)
        };
        self.queue.push_back((self.input_chunks + OWN_DELAY, chunk));
        while self.queue.len() > OWN_PENDING {
            self.write_oldest(sink)?;
        }
        Ok(())
    }

    /// Writes every chunk still waiting.
    pub(super) fn finish<W: Write>(&mut self, sink: &mut Sink<W>) -> Result<()> {
        while !self.queue.is_empty() {
            self.write_oldest(sink)?;
        }
        Ok(())
    }

    /// Writes the oldest own chunk (waiting for its worker).
    fn write_oldest<W: Write>(&mut self, sink: &mut Sink<W>) -> Result<()> {
        let Some((_, chunk)) = self.queue.pop_front() else {
            return Ok(());
        };
        let built = match chunk {
            OwnChunk::Ready(b) => b,
            OwnChunk::Pending(rx) => rx.recv().map_err(PipelineError::WorkerDied)?,
        }?;
        Ok(sink.write_built_chunk(&built)?)
    }
}
