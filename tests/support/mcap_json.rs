//! Content model shared by the conformance tests: the records a reader must see in an MCAP file,
//! built either from a conformance `.json` (the suite's expected-records listing) or from an
//! actual `.mcap` (read with the `mcap` crate), plus a comparison that names the first
//! difference.
//!
//! Only content records are kept: Header (profile), Schema, Channel, Message, Attachment and
//! Metadata. Index, summary, statistics and chunk records are ignored because a writer rebuilds
//! them. Schemas and channels are deduplicated by id (a file may repeat them in its summary);
//! a repeated id whose content differs from the first occurrence is reported as a conflict.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use serde_json::Value;

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attachment {
    pub name: String,
    pub media_type: String,
    pub log_time: u64,
    pub create_time: u64,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Metadata {
    pub name: String,
    pub metadata: BTreeMap<String, String>,
}

/// The content of one MCAP file, in file order (schemas and channels in order of first
/// appearance).
#[derive(Debug, Default, Clone)]
pub struct Content {
    /// Profile of every Header record seen (a valid file has exactly one).
    pub header_profiles: Vec<String>,
    pub schemas: Vec<Schema>,
    pub channels: Vec<Channel>,
    pub messages: Vec<Message>,
    pub attachments: Vec<Attachment>,
    pub metadata: Vec<Metadata>,
    /// Repeated schema/channel ids whose content differs from the first occurrence.
    pub conflicts: Vec<String>,
}

impl Content {
    pub fn add_schema(&mut self, s: Schema) {
        match self.schemas.iter().find(|x| x.id == s.id) {
            None => self.schemas.push(s),
            Some(first) if *first == s => {}
            Some(first) => self.conflicts.push(format!(
                "schema id {} repeated with different content: first {first:?}, later {s:?}",
                s.id
            )),
        }
    }

    pub fn add_channel(&mut self, c: Channel) {
        match self.channels.iter().find(|x| x.id == c.id) {
            None => self.channels.push(c),
            Some(first) if *first == c => {}
            Some(first) => self.conflicts.push(format!(
                "channel id {} repeated with different content: first {first:?}, later {c:?}",
                c.id
            )),
        }
    }

    /// Messages grouped by channel id, each group in file order.
    pub fn messages_by_channel(&self) -> BTreeMap<u16, Vec<&Message>> {
        let mut out: BTreeMap<u16, Vec<&Message>> = BTreeMap::new();
        for m in &self.messages {
            out.entry(m.channel_id).or_default().push(m);
        }
        out
    }
}

// ---------------------------------------------------------------------------------------------
// Reading a conformance .json

fn field<'a>(fields: &'a BTreeMap<String, Value>, name: &str) -> Result<&'a Value, String> {
    fields
        .get(name)
        .ok_or_else(|| format!("missing field {name:?}"))
}

fn str_field(fields: &BTreeMap<String, Value>, name: &str) -> Result<String, String> {
    field(fields, name)?
        .as_str()
        .map(str::to_owned)
        .ok_or_else(|| format!("field {name:?} is not a string"))
}

fn num_field<T: std::str::FromStr>(
    fields: &BTreeMap<String, Value>,
    name: &str,
) -> Result<T, String> {
    let s = str_field(fields, name)?;
    s.parse::<T>()
        .map_err(|_| format!("field {name:?}: cannot parse {s:?} as a number of the right width"))
}

fn bytes_field(fields: &BTreeMap<String, Value>, name: &str) -> Result<Vec<u8>, String> {
    let arr = field(fields, name)?
        .as_array()
        .ok_or_else(|| format!("field {name:?} is not a list"))?;
    arr.iter()
        .map(|v| {
            v.as_str()
                .and_then(|s| s.parse::<u8>().ok())
                .ok_or_else(|| format!("field {name:?}: bad byte {v}"))
        })
        .collect()
}

fn map_field(
    fields: &BTreeMap<String, Value>,
    name: &str,
) -> Result<BTreeMap<String, String>, String> {
    let obj = field(fields, name)?
        .as_object()
        .ok_or_else(|| format!("field {name:?} is not an object"))?;
    obj.iter()
        .map(|(k, v)| {
            v.as_str()
                .map(|s| (k.clone(), s.to_owned()))
                .ok_or_else(|| format!("field {name:?}: value of {k:?} is not a string"))
        })
        .collect()
}

/// Record types of the suite that carry no content this model keeps.
const NON_CONTENT_TYPES: &[&str] = &[
    "Footer",
    "DataEnd",
    "Chunk",
    "MessageIndex",
    "ChunkIndex",
    "AttachmentIndex",
    "MetadataIndex",
    "Statistics",
    "SummaryOffset",
];

/// Parses the text of a conformance `.json` (`{"records":[{"type":..,"fields":[[name,value],..]},..],..}`).
pub fn content_from_json_str(text: &str) -> Result<Content, String> {
    let root: Value = serde_json::from_str(text).map_err(|e| format!("invalid JSON: {e}"))?;
    let records = root
        .get("records")
        .and_then(Value::as_array)
        .ok_or("no \"records\" list")?;
    let mut c = Content::default();
    for (i, rec) in records.iter().enumerate() {
        let ty = rec
            .get("type")
            .and_then(Value::as_str)
            .ok_or_else(|| format!("record {i}: no \"type\""))?;
        let pairs = rec
            .get("fields")
            .and_then(Value::as_array)
            .ok_or_else(|| format!("record {i} ({ty}): no \"fields\" list"))?;
        let mut fields = BTreeMap::new();
        for p in pairs {
            match p.as_array().map(Vec::as_slice) {
                Some([Value::String(k), v]) => {
                    fields.insert(k.clone(), v.clone());
                }
                _ => {
                    return Err(format!(
                        "record {i} ({ty}): field is not a [name, value] pair: {p}"
                    ))
                }
            }
        }
        let ctx = |e: String| format!("record {i} ({ty}): {e}");
        match ty {
            "Header" => c
                .header_profiles
                .push(str_field(&fields, "profile").map_err(ctx)?),
            "Schema" => {
                let s = Schema {
                    id: num_field(&fields, "id").map_err(ctx)?,
                    name: str_field(&fields, "name").map_err(ctx)?,
                    encoding: str_field(&fields, "encoding").map_err(ctx)?,
                    data: bytes_field(&fields, "data").map_err(ctx)?,
                };
                c.add_schema(s);
            }
            "Channel" => {
                let ch = Channel {
                    id: num_field(&fields, "id").map_err(ctx)?,
                    schema_id: num_field(&fields, "schema_id").map_err(ctx)?,
                    topic: str_field(&fields, "topic").map_err(ctx)?,
                    message_encoding: str_field(&fields, "message_encoding").map_err(ctx)?,
                    metadata: map_field(&fields, "metadata").map_err(ctx)?,
                };
                c.add_channel(ch);
            }
            "Message" => c.messages.push(Message {
                channel_id: num_field(&fields, "channel_id").map_err(ctx)?,
                sequence: num_field(&fields, "sequence").map_err(ctx)?,
                log_time: num_field(&fields, "log_time").map_err(ctx)?,
                publish_time: num_field(&fields, "publish_time").map_err(ctx)?,
                data: bytes_field(&fields, "data").map_err(ctx)?,
            }),
            "Attachment" => c.attachments.push(Attachment {
                name: str_field(&fields, "name").map_err(ctx)?,
                media_type: str_field(&fields, "media_type").map_err(ctx)?,
                log_time: num_field(&fields, "log_time").map_err(ctx)?,
                create_time: num_field(&fields, "create_time").map_err(ctx)?,
                data: bytes_field(&fields, "data").map_err(ctx)?,
            }),
            "Metadata" => c.metadata.push(Metadata {
                name: str_field(&fields, "name").map_err(ctx)?,
                metadata: map_field(&fields, "metadata").map_err(ctx)?,
            }),
            t if NON_CONTENT_TYPES.contains(&t) => {}
            other => return Err(format!("record {i}: unknown record type {other:?}")),
        }
    }
    Ok(c)
}

pub fn content_from_json_file(path: &Path) -> Result<Content, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    content_from_json_str(&text)
}

// ---------------------------------------------------------------------------------------------
// Reading an .mcap with the mcap crate

/// Reads every record of an MCAP file (chunks unpacked, summary included) into a [`Content`].
/// Chunk CRCs are checked.
pub fn content_from_mcap_bytes(buf: &[u8]) -> Result<Content, String> {
    use mcap::records::Record;
    let reader = mcap::read::ChunkFlattener::new_with_options(
        buf,
        mcap::read::Options::ValidateChunkCrcs.into(),
    )
    .map_err(|e| format!("cannot open MCAP: {e}"))?;
    let mut c = Content::default();
    for (i, rec) in reader.enumerate() {
        let rec = rec.map_err(|e| format!("MCAP read error at record {i}: {e}"))?;
        match rec {
            Record::Header(h) => c.header_profiles.push(h.profile),
            Record::Schema { header, data } => c.add_schema(Schema {
                id: header.id,
                name: header.name,
                encoding: header.encoding,
                data: data.into_owned(),
            }),
            Record::Channel(ch) => c.add_channel(Channel {
                id: ch.id,
                schema_id: ch.schema_id,
                topic: ch.topic,
                message_encoding: ch.message_encoding,
                metadata: ch.metadata,
            }),
            Record::Message { header, data } => c.messages.push(Message {
                channel_id: header.channel_id,
                sequence: header.sequence,
                log_time: header.log_time,
                publish_time: header.publish_time,
                data: data.into_owned(),
            }),
            Record::Attachment { header, data, .. } => c.attachments.push(Attachment {
                name: header.name,
                media_type: header.media_type,
                log_time: header.log_time,
                create_time: header.create_time,
                data: data.into_owned(),
            }),
            Record::Metadata(m) => c.metadata.push(Metadata {
                name: m.name,
                metadata: m.metadata,
            }),
            _ => {}
        }
    }
    Ok(c)
}

pub fn content_from_mcap_file(path: &Path) -> Result<Content, String> {
    let buf = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    content_from_mcap_bytes(&buf)
}

// ---------------------------------------------------------------------------------------------
// Comparison

/// The first difference found between expected and actual content.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Difference {
    /// Short category, for grouping failures: "header", "schemas", "channels", "messages",
    /// "attachments", "metadata", "conflict".
    pub kind: &'static str,
    pub detail: String,
}

impl fmt::Display for Difference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}] {}", self.kind, self.detail)
    }
}

fn diff<T: fmt::Debug>(kind: &'static str, what: &str, expected: &T, actual: &T) -> Difference {
    Difference {
        kind,
        detail: format!("{what}: expected {expected:?}, got {actual:?}"),
    }
}

/// Compares two lists element by element and names the first differing position.
fn compare_lists<T: PartialEq + fmt::Debug>(
    kind: &'static str,
    what: &str,
    expected: &[T],
    actual: &[T],
) -> Option<Difference> {
    for (i, (e, a)) in expected.iter().zip(actual).enumerate() {
        if e != a {
            return Some(diff(kind, &format!("{what} #{i}"), e, a));
        }
    }
    if expected.len() != actual.len() {
        let extra = if actual.len() > expected.len() {
            format!("first extra: {:?}", actual[expected.len()])
        } else {
            format!("first missing: {:?}", expected[actual.len()])
        };
        return Some(Difference {
            kind,
            detail: format!(
                "{what}: expected {} records, got {} ({extra})",
                expected.len(),
                actual.len()
            ),
        });
    }
    None
}

/// Compares content: header profile, schemas and channels (by id, order ignored), messages per
/// channel (order kept within a channel), attachments and metadata (in order). Returns the first
/// difference, or `None` when they match.
pub fn compare(expected: &Content, actual: &Content) -> Option<Difference> {
    if let Some(c) = expected.conflicts.first() {
        return Some(Difference {
            kind: "conflict",
            detail: format!("in expected: {c}"),
        });
    }
    if let Some(c) = actual.conflicts.first() {
        return Some(Difference {
            kind: "conflict",
            detail: format!("in actual: {c}"),
        });
    }
    // Header: exactly one, same profile.
    if actual.header_profiles.len() != 1 {
        return Some(Difference {
            kind: "header",
            detail: format!(
                "expected exactly one Header record, got {} ({:?})",
                actual.header_profiles.len(),
                actual.header_profiles
            ),
        });
    }
    if expected.header_profiles.first() != actual.header_profiles.first() {
        return Some(diff(
            "header",
            "header profile",
            &expected.header_profiles.first(),
            &actual.header_profiles.first(),
        ));
    }

    let by_id = |v: &[Schema]| {
        v.iter()
            .map(|s| (s.id, s.clone()))
            .collect::<BTreeMap<_, _>>()
    };
    let (es, as_) = (by_id(&expected.schemas), by_id(&actual.schemas));
    if es != as_ {
        let ids = |m: &BTreeMap<u16, Schema>| m.keys().copied().collect::<Vec<_>>();
        if ids(&es) != ids(&as_) {
            return Some(diff("schemas", "schema ids", &ids(&es), &ids(&as_)));
        }
        let (id, e) = es.iter().find(|(id, e)| as_.get(id) != Some(e)).unwrap();
        return Some(diff("schemas", &format!("schema id {id}"), e, &as_[id]));
    }

    let by_id = |v: &[Channel]| {
        v.iter()
            .map(|c| (c.id, c.clone()))
            .collect::<BTreeMap<_, _>>()
    };
    let (ec, ac) = (by_id(&expected.channels), by_id(&actual.channels));
    if ec != ac {
        let ids = |m: &BTreeMap<u16, Channel>| m.keys().copied().collect::<Vec<_>>();
        if ids(&ec) != ids(&ac) {
            let topics = |m: &BTreeMap<u16, Channel>| {
                m.values()
                    .map(|c| (c.id, c.topic.clone()))
                    .collect::<Vec<_>>()
            };
            return Some(diff(
                "channels",
                "channel (id, topic) list",
                &topics(&ec),
                &topics(&ac),
            ));
        }
        let (id, e) = ec.iter().find(|(id, e)| ac.get(id) != Some(e)).unwrap();
        return Some(diff("channels", &format!("channel id {id}"), e, &ac[id]));
    }

    let (em, am) = (expected.messages_by_channel(), actual.messages_by_channel());
    let count =
        |m: &BTreeMap<u16, Vec<&Message>>| m.iter().map(|(k, v)| (*k, v.len())).collect::<Vec<_>>();
    if count(&em) != count(&am) {
        return Some(diff(
            "messages",
            "message count per channel id",
            &count(&em),
            &count(&am),
        ));
    }
    for (ch, e) in &em {
        if let Some(d) = compare_lists("messages", &format!("channel {ch} message"), e, &am[ch]) {
            return Some(d);
        }
    }

    if let Some(d) = compare_lists(
        "attachments",
        "attachment",
        &expected.attachments,
        &actual.attachments,
    ) {
        return Some(d);
    }
    compare_lists("metadata", "metadata", &expected.metadata, &actual.metadata)
}
