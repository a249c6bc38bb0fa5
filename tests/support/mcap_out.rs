//! Reading an output MCAP: its messages (all, per topic, decoded), attachments and profile.

use std::path::Path;

use posefix::codec::ros2::Message;

/// One message of an MCAP file, owned.
#[derive(Debug, Clone)]
pub struct Msg {
    pub topic: String,
    pub schema_name: Option<String>,
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// One attachment of an MCAP file, owned.
#[derive(Debug, Clone)]
pub struct Att {
    pub log_time: u64,
    pub create_time: u64,
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

pub fn read_bytes(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// Every message, in file order.
pub fn messages(bytes: &[u8]) -> Vec<Msg> {
    mcap::MessageStream::new(bytes)
        .expect("MCAP opens")
        .map(|m| {
            let m = m.expect("MCAP message reads");
            Msg {
                topic: m.channel.topic.clone(),
                schema_name: m.channel.schema.as_ref().map(|s| s.name.clone()),
                channel_id: m.channel.id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data.into_owned(),
            }
        })
        .collect()
}

/// Messages of one topic, in file order.
pub fn topic_messages(bytes: &[u8], topic: &str) -> Vec<Msg> {
    messages(bytes)
        .into_iter()
        .filter(|m| m.topic == topic)
        .collect()
}

/// Decoded messages of one topic, with their log times, in file order.
pub fn decode_topic<T: Message>(bytes: &[u8], topic: &str) -> Vec<(u64, T)> {
    topic_messages(bytes, topic)
        .into_iter()
        .map(|m| {
            let v = T::decode(&m.data).unwrap_or_else(|e| {
                panic!("{topic}: message at {} does not decode: {e:?}", m.log_time)
            });
            (m.log_time, v)
        })
        .collect()
}

/// Every attachment, in file order.
pub fn attachments(bytes: &[u8]) -> Vec<Att> {
    let mut out = Vec::new();
    for rec in mcap::read::LinearReader::new(bytes).expect("MCAP opens") {
        if let mcap::records::Record::Attachment { header, data, .. } =
            rec.expect("MCAP record reads")
        {
            out.push(Att {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name,
                media_type: header.media_type,
                data: data.into_owned(),
            });
        }
    }
    out
}

/// The profile of the MCAP header record.
pub fn profile(bytes: &[u8]) -> Option<String> {
    for rec in mcap::read::LinearReader::new(bytes).expect("MCAP opens") {
        if let mcap::records::Record::Header(h) = rec.expect("MCAP record reads") {
            return Some(h.profile);
        }
    }
    None
}
