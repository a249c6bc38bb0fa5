//! Rewriting a log with the mcap crate's writer in smaller chunks: the same messages (bytes,
//! times, sequence numbers), channels, schemas and attachments, so that tests can put many
//! chunks in flight or a damaged chunk in the middle.

use std::path::Path;

/// Rewrites `input` into `output` in chunks of about `chunk_size` bytes.
pub fn rechunk(input: &Path, output: &Path, chunk_size: u64) {
    rechunk_with(
        input,
        output,
        mcap::WriteOptions::new().chunk_size(Some(chunk_size)),
    );
}

/// Rewrites `input` into `output` in chunks of about `chunk_size` bytes, uncompressed: each
/// record of a chunk is then at a known byte of the file.
pub fn rechunk_uncompressed(input: &Path, output: &Path, chunk_size: u64) {
    let options = mcap::WriteOptions::new()
        .chunk_size(Some(chunk_size))
        .compression(None);
    rechunk_with(input, output, options);
}

fn rechunk_with(input: &Path, output: &Path, options: mcap::WriteOptions) {
    let bytes = std::fs::read(input).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let out = std::io::BufWriter::new(std::fs::File::create(output).unwrap());
    let mut w = options.profile("ros2").create(out).unwrap();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        w.write(&m.unwrap()).unwrap();
    }
    for a in &summary.attachment_indexes {
        let a = mcap::read::attachment(&bytes, a).unwrap();
        w.attach(&a).unwrap();
    }
    w.finish().unwrap();
}
