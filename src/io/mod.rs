//! MCAP in and out: [`source`] reads MCAP records, [`complete`] says whether an output is whole,
//! [`summary_reader`] reads a file's footer and summary section by seeking to its end,
//! [`chunk`] opens chunks, [`mcap_writer`] and [`sink`] write the output, [`readback`] reads
//! an output back,
//! [`bag`] lays an output out as a rosbag2 bag folder (`--bag`).

pub mod bag;
pub mod chunk;
pub mod complete;
pub mod mcap_writer;
pub mod readback;
pub mod sink;
pub mod source;
pub mod summary_reader;

/// The MCAP magic that starts and ends every file (the bytes of `mcap::MAGIC`).
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
