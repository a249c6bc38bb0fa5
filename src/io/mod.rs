//! The only code that touches bytes and files: [`source`] reads MCAP records, [`sink`] writes
//! them.

pub mod sink;
pub mod source;
