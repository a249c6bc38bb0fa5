//! Writing a simulation into an MCAP file: the channels and each message in the family of the
//! options, through the family's encoder, and the landmark map as an attachment.

use super::SimulateError;
use super::{SimChannel, SimReport, SimulateOptions, Simulation, LANDMARKS_ATTACHMENT};
use crate::io::sink::Sink;
use crate::landmarks;
use std::borrow::Cow;
use std::path::Path;

/// Simulates a log and streams it into an MCAP file at `output` in `options.family` (profile
/// `ros2` for ROS 2; written under a temporary name and renamed when complete), with the
/// landmark map as the attachment `landmarks.json`. Memory use does not grow with `options.scans`.
pub fn write_simulation(
    options: &SimulateOptions,
    output: &Path,
) -> Result<SimReport, SimulateError> {
    let mut sim = Simulation::new(options)?;
    let landmarks = sim.landmarks().clone();
    let encoder = options.family.encoder();
    let mut sink = Sink::create(output, encoder.profile())?;
    let mut channel_ids = [0u16; SimChannel::ALL.len()];
    for channel in SimChannel::ALL {
        let schema = encoder.schema(encoder.input_type(channel.input()));
        let schema_id = sink.add_schema(schema.name, schema.encoding, &schema.data)?;
        channel_ids[channel.index()] = sink.add_channel(
            schema_id,
            channel.topic(),
            encoder.message_encoding(),
            &encoder.channel_metadata(channel.transient_local()),
        )?;
    }
    let json = landmarks::to_json(&landmarks);
    sink.attach(&mcap::Attachment {
        log_time: options.epoch_ns,
        create_time: options.epoch_ns,
        name: LANDMARKS_ATTACHMENT.to_string(),
        media_type: "application/json".to_string(),
        data: Cow::Borrowed(json.as_bytes()),
    })?;
    for m in sim.by_ref() {
        let header = mcap::records::MessageHeader {
            channel_id: channel_ids[m.channel.index()],
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        sink.write(&header, &m.encode(encoder))?;
    }
    let written = sink.finish()?;
    Ok(SimReport {
        landmarks,
        stats: sim.stats(),
        written,
    })
}
