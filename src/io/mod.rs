//! The only code that touches bytes and files: [`source`] reads MCAP records, [`chunk`] opens
//! chunks, [`mcap_writer`] and [`sink`] write the output.

pub mod chunk;
pub mod mcap_writer;
pub mod readback;
pub mod sink;
pub mod source;
