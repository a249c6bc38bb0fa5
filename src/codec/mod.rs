//! Message codecs, one module per message family. Pure: bytes in, values out, and back.

pub mod foxglove;
pub mod ros2;
