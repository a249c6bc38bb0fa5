//! The channel catalog: what each schema and channel of the input is to posefix, and the role
//! each channel it reads plays in the run (scans, odometry, transforms, wheels, initial pose,
//! truth). Decided once per channel id, as the records come; the workers see the read-only
//! [`Codecs`] part.

use crate::config::RunConfig;
use crate::core::tf::normalize_frame;
use crate::family::{Codec, Family, MessageKind, Rejected};
use crate::io::mcap_writer::SchemaRecord;
use crate::io::source::SummaryPeek;
use crate::summary::Summary;
use mcap::records::Channel;
use rustc_hash::{FxHashMap, FxHashSet};
use std::collections::HashMap;

/// A map by channel or schema id (looked up for every message: a fast hasher).
pub(super) type IdMap<V> = FxHashMap<u16, V>;
/// A set of channel or schema ids.
pub(super) type IdSet = FxHashSet<u16>;
use std::sync::Arc;

/// The role a channel plays in the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Role {
    Scan,
    /// nav_msgs/Odometry.
    Odometry,
    /// foxglove.PoseInFrame / PosesInFrame: odometry when in the odom frame.
    PoseOdometry,
    /// tf2_msgs/TFMessage, foxglove.FrameTransform(s): the laser mount (static edges) and, when
    /// `odometry`, the odom→base odometry.
    Transforms {
        static_topic: bool,
        odometry: bool,
    },
    Wheels,
    InitialPose,
    Truth,
}

/// What a schema record means to posefix: `None` a type it does not read.
type SchemaCodec = Option<Result<Codec, Rejected>>;

fn schema_codec(schema: &SchemaRecord) -> SchemaCodec {
    Codec::of_schema(&schema.name, &schema.encoding, &schema.data)
}

/// What workers know of the channels: how to decode each one posefix reads (protobuf decoders
/// built once per schema). Shared read-only; replaced when a channel is added.
#[derive(Debug, Default, Clone)]
pub(super) struct Codecs {
    schemas: IdMap<SchemaCodec>,
    channels: IdMap<Option<Codec>>,
    /// The channels posefix reads as the summary section declares them: for the first chunks,
    /// read before the main thread has handled the records that declare their channels, so
    /// that workers decode their messages too. The main thread uses such a message's decoding
    /// only once the data section has declared its channel and schema exactly so.
    from_summary: IdMap<Codec>,
}

impl Codecs {
    /// The codec of a channel, by the schemas of its chunk (`local`) or those seen before.
    pub(super) fn channel_codec(&self, local: &IdMap<SchemaCodec>, c: &Channel) -> Option<Codec> {
        let codec = local
            .get(&c.schema_id)
            .or_else(|| self.schemas.get(&c.schema_id))?
            .as_ref()?
            .as_ref()
            .ok()?;
        codec.accepts(&c.message_encoding).then(|| codec.clone())
    }

    /// Whether a schema id is known: from the chunk's own records (`local`) or those seen
    /// before.
    pub(super) fn knows_schema(&self, local: &IdMap<SchemaCodec>, schema_id: u16) -> bool {
        local.contains_key(&schema_id) || self.schemas.contains_key(&schema_id)
    }

    /// A worker's view of a chunk's own schema records.
    pub(super) fn local_schema(local: &mut IdMap<SchemaCodec>, schema: &SchemaRecord) {
        local.insert(schema.id, schema_codec(schema));
    }

    /// How a channel declared before its chunk is decoded: `None` not known yet, `Some(None)`
    /// known and not read.
    pub(super) fn known(&self, channel_id: u16) -> Option<&Option<Codec>> {
        self.channels.get(&channel_id)
    }

    /// The summary section's word for a channel posefix reads.
    pub(super) fn summary_word(&self, channel_id: u16) -> Option<&Codec> {
        self.from_summary.get(&channel_id)
    }
}

/// The topics chosen for the run's inputs.
#[derive(Debug, Default)]
pub(super) struct Chosen {
    pub scan_topic: Option<String>,
    pub odom_topic: Option<String>,
    pub wheel_topic: Option<String>,
    /// Whether `--odom-topic` named a channel posefix reads.
    pub explicit_odom_found: bool,
    /// Family of the scans' channel.
    pub scan_family: Option<Family>,
    /// The input's `/tf` channel per family, to append map→odom to.
    pub tf_channels: HashMap<Family, u16>,
}

/// The main thread's catalog of the input's schemas and channels.
#[derive(Debug, Default)]
pub(super) struct Catalog {
    codecs: Arc<Codecs>,
    /// The summary section's channels, each with its schema record.
    summary_channels: IdMap<(Channel, Option<SchemaRecord>)>,
    /// The channels the data section declared as the summary does.
    confirmed_from_summary: IdSet,
    schemas: IdMap<SchemaRecord>,
    seen_channels: IdSet,
    roles: IdMap<Role>,
    /// Topics of the channels, by id.
    topics: IdMap<String>,
    pub chosen: Chosen,
}

impl Catalog {
    /// A catalog that knows the summary section's schemas and channels up front.
    pub(super) fn new(peek: Option<&SummaryPeek>) -> Catalog {
        let mut catalog = Catalog::default();
        let Some(p) = peek else {
            return catalog;
        };
        let mut schemas: IdMap<&SchemaRecord> = IdMap::default();
        for s in &p.schemas {
            schemas.entry(s.id).or_insert(s);
        }
        let local = schemas
            .iter()
            .map(|(&id, s)| (id, schema_codec(s)))
            .collect();
        let mut codecs = Codecs::default();
        for c in &p.channels {
            if catalog.summary_channels.contains_key(&c.id) {
                continue; // the first record of an id counts, as in the data section
            }
            if let Some(codec) = codecs.channel_codec(&local, c) {
                codecs.from_summary.insert(c.id, codec);
            }
            let schema = schemas.get(&c.schema_id).map(|s| (*s).clone());
            catalog.summary_channels.insert(c.id, (c.clone(), schema));
        }
        catalog.codecs = Arc::new(codecs);
        catalog
    }

    /// The workers' read-only view.
    pub(super) fn codecs(&self) -> &Arc<Codecs> {
        &self.codecs
    }

    pub(super) fn role(&self, channel_id: u16) -> Option<Role> {
        self.roles.get(&channel_id).copied()
    }

    /// The codec of a channel posefix reads.
    pub(super) fn codec(&self, channel_id: u16) -> Option<&Codec> {
        self.codecs.channels.get(&channel_id)?.as_ref()
    }

    /// Whether the data section declared the channel and its schema as the summary did.
    pub(super) fn confirmed(&self, channel_id: u16) -> bool {
        self.confirmed_from_summary.contains(&channel_id)
    }

    pub(super) fn topic(&self, channel_id: u16) -> Option<&str> {
        self.topics.get(&channel_id).map(String::as_str)
    }

    pub(super) fn add_schema(&mut self, s: SchemaRecord) {
        if !self.codecs.schemas.contains_key(&s.id) {
            let codec = schema_codec(&s);
            Arc::make_mut(&mut self.codecs).schemas.insert(s.id, codec);
        }
        self.schemas.entry(s.id).or_insert(s);
    }

    /// Decides what a channel is used for (once per id: channels are repeated in summaries).
    pub(super) fn add_channel(&mut self, c: &Channel, config: &RunConfig, summary: &mut Summary) {
        if !self.seen_channels.insert(c.id) {
            return;
        }
        if let Some((channel, schema)) = self.summary_channels.get(&c.id) {
            if channel == c && schema.as_ref() == self.schemas.get(&c.schema_id) {
                self.confirmed_from_summary.insert(c.id);
            }
        }
        let codec = self.codecs.channel_codec(&IdMap::default(), c);
        Arc::make_mut(&mut self.codecs).channels.insert(c.id, codec);
        self.topics.insert(c.id, c.topic.clone());
        if let Some(role) = self.choose_role(c, config, summary) {
            self.roles.insert(c.id, role);
        }
    }

    fn choose_role(
        &mut self,
        c: &Channel,
        config: &RunConfig,
        summary: &mut Summary,
    ) -> Option<Role> {
        let (family, kind, rejected) = match self.codecs.schemas.get(&c.schema_id)? {
            None => return None,
            Some(Ok(codec)) => (codec.family, codec.kind, None),
            Some(Err(r)) => (r.family, r.kind, Some(r.reason.clone())),
        };
        if c.message_encoding != family.message_encoding() {
            if kind == MessageKind::LaserScan {
                summary.warn(format!(
                    "channel {}: message encoding `{}` is not `{}` (the encoding of its {} schema); its scans are not used",
                    c.topic,
                    c.message_encoding,
                    family.message_encoding(),
                    self.schemas.get(&c.schema_id).map_or("", |s| s.encoding.as_str())
                ));
            }
            return None;
        }
        let topic = c.topic.as_str();
        let chosen = &mut self.chosen;
        let wanted = |explicit: &Option<String>, taken: bool| match explicit {
            Some(t) => t == topic,
            None => !taken,
        };
        let odom_explicit = config.odom_topic.as_deref();
        let truth_topic = config.truth_topic.as_deref().unwrap_or("/ground_truth");
        let role = match kind {
            MessageKind::LaserScan if wanted(&config.scan_topic, chosen.scan_topic.is_some()) => {
                Role::Scan
            }
            MessageKind::LaserScan => {
                if config.scan_topic.is_none() {
                    let used = chosen.scan_topic.as_deref().unwrap_or("?");
                    summary.warn(format!("LaserScan channel {topic} not used (scans come from {used}); choose with --scan-topic"));
                }
                return None;
            }
            MessageKind::Odometry if wanted(&config.odom_topic, chosen.odom_topic.is_some()) => {
                Role::Odometry
            }
            // Foxglove has no types of their own for these: a pose in the map frame on their
            // topics (the odometry's topic, when named, is odometry)
            MessageKind::PoseInFrame if odom_explicit != Some(topic) && topic == "/initialpose" => {
                Role::InitialPose
            }
            MessageKind::PoseInFrame if odom_explicit != Some(topic) && truth_topic == topic => {
                Role::Truth
            }
            MessageKind::PoseInFrame | MessageKind::PosesInFrame
                if odom_explicit.is_none_or(|t| t == topic) =>
            {
                Role::PoseOdometry
            }
            MessageKind::JointState if wanted(&config.odom_topic, chosen.wheel_topic.is_some()) => {
                Role::Wheels
            }
            MessageKind::PoseWithCovarianceStamped if topic == "/initialpose" => Role::InitialPose,
            MessageKind::PointStamped | MessageKind::PoseStamped if truth_topic == topic => {
                Role::Truth
            }
            k if k.is_transforms() => {
                let static_topic = normalize_frame(topic) == "tf_static";
                if rejected.is_none()
                    && topic == config.tf_topic
                    && matches!(k, MessageKind::TfMessage | MessageKind::FrameTransform)
                {
                    chosen.tf_channels.entry(family).or_insert(c.id);
                }
                Role::Transforms {
                    static_topic,
                    odometry: !static_topic && odom_explicit.is_none_or(|t| t == topic),
                }
            }
            _ => return None,
        };
        if let Some(reason) = rejected {
            summary.warn(format!(
                "channel {topic}: {reason}; its messages are not used"
            ));
            return None;
        }
        if odom_explicit == Some(topic)
            && matches!(
                role,
                Role::Odometry | Role::PoseOdometry | Role::Wheels | Role::Transforms { .. }
            )
        {
            chosen.explicit_odom_found = true;
        }
        match role {
            Role::Scan => {
                chosen.scan_topic = Some(topic.into());
                chosen.scan_family = Some(family);
            }
            Role::Odometry => chosen.odom_topic = Some(topic.into()),
            Role::Wheels => chosen.wheel_topic = Some(topic.into()),
            _ => {}
        }
        Some(role)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::ros2 as r;
    use std::collections::BTreeMap;

    /// A catalog with one ROS 2 schema per type name, ids from 1.
    struct Log {
        catalog: Catalog,
        config: RunConfig,
        summary: Summary,
        next_id: u16,
    }

    impl Log {
        fn new(config: RunConfig) -> Log {
            Log {
                catalog: Catalog::new(None),
                config,
                summary: Summary::new("in", "out"),
                next_id: 1,
            }
        }

        /// Declares a channel on `topic` with the embedded ROS 2 definition of `type_name`
        /// (or a made-up definition for a type posefix does not know), and returns its role.
        fn channel(&mut self, topic: &str, type_name: &str, encoding: &str) -> Option<Role> {
            let id = self.next_id;
            self.next_id += 1;
            let data = r::definition(type_name)
                .unwrap_or_else(|| "int32 x\n".into())
                .into_bytes();
            self.catalog.add_schema(SchemaRecord {
                id,
                name: type_name.into(),
                encoding: r::SCHEMA_ENCODING.into(),
                data,
            });
            let c = Channel {
                id,
                schema_id: id,
                topic: topic.into(),
                message_encoding: encoding.into(),
                metadata: BTreeMap::new(),
            };
            self.catalog
                .add_channel(&c, &self.config, &mut self.summary);
            self.catalog.role(id)
        }

        fn cdr(&mut self, topic: &str, type_name: &str) -> Option<Role> {
            self.channel(topic, type_name, r::MESSAGE_ENCODING)
        }
    }

    #[test]
    fn the_first_scan_channel_is_used_and_the_next_is_named_in_a_warning() {
        let mut log = Log::new(RunConfig::default());
        assert_eq!(log.cdr("/scan", r::LASER_SCAN), Some(Role::Scan));
        assert_eq!(log.cdr("/scan2", r::LASER_SCAN), None);
        assert_eq!(log.catalog.chosen.scan_topic.as_deref(), Some("/scan"));
        assert_eq!(log.catalog.chosen.scan_family, Some(Family::Ros2));
        assert_eq!(log.summary.warnings.len(), 1);
        assert!(log.summary.warnings[0].contains("/scan2 not used (scans come from /scan)"));
    }

    #[test]
    fn an_explicit_scan_topic_picks_that_channel_without_warnings() {
        let config = RunConfig {
            scan_topic: Some("/scan2".into()),
            ..RunConfig::default()
        };
        let mut log = Log::new(config);
        assert_eq!(log.cdr("/scan", r::LASER_SCAN), None);
        assert_eq!(log.cdr("/scan2", r::LASER_SCAN), Some(Role::Scan));
        assert!(log.summary.warnings.is_empty());
    }

    #[test]
    fn odometry_wheels_truth_and_initial_pose_by_type_and_topic() {
        let mut log = Log::new(RunConfig::default());
        assert_eq!(log.cdr("/odom", r::ODOMETRY), Some(Role::Odometry));
        assert_eq!(log.cdr("/odom2", r::ODOMETRY), None, "only the first");
        assert_eq!(log.cdr("/joint_states", r::JOINT_STATE), Some(Role::Wheels));
        assert_eq!(
            log.cdr("/ground_truth", r::POINT_STAMPED),
            Some(Role::Truth)
        );
        assert_eq!(log.cdr("/elsewhere", r::POINT_STAMPED), None);
        assert_eq!(
            log.cdr("/initialpose", r::POSE_WITH_COVARIANCE_STAMPED),
            Some(Role::InitialPose)
        );
        assert_eq!(log.cdr("/chatter", "std_msgs/msg/String"), None);
    }

    #[test]
    fn tf_is_odometry_unless_static_or_another_odometry_topic_is_named() {
        let mut log = Log::new(RunConfig::default());
        assert_eq!(
            log.cdr("/tf", r::TF_MESSAGE),
            Some(Role::Transforms {
                static_topic: false,
                odometry: true
            })
        );
        assert_eq!(
            log.cdr("/tf_static", r::TF_MESSAGE),
            Some(Role::Transforms {
                static_topic: true,
                odometry: false
            })
        );
        assert_eq!(log.catalog.chosen.tf_channels.get(&Family::Ros2), Some(&1));

        let mut log = Log::new(RunConfig {
            odom_topic: Some("/odom".into()),
            ..RunConfig::default()
        });
        assert_eq!(
            log.cdr("/tf", r::TF_MESSAGE),
            Some(Role::Transforms {
                static_topic: false,
                odometry: false
            })
        );
        assert!(!log.catalog.chosen.explicit_odom_found);
        assert_eq!(log.cdr("/odom", r::ODOMETRY), Some(Role::Odometry));
        assert!(log.catalog.chosen.explicit_odom_found);
    }

    #[test]
    fn a_scan_channel_in_another_message_encoding_is_not_used_and_named() {
        let mut log = Log::new(RunConfig::default());
        assert_eq!(log.channel("/scan", r::LASER_SCAN, "json"), None);
        assert!(log.summary.warnings[0].contains("message encoding `json` is not `cdr`"));
        assert!(log.catalog.chosen.scan_topic.is_none());
    }

    #[test]
    fn a_channel_id_is_decided_once() {
        let mut log = Log::new(RunConfig::default());
        assert_eq!(log.cdr("/scan", r::LASER_SCAN), Some(Role::Scan));
        let again = Channel {
            id: 1,
            schema_id: 1,
            topic: "/scan".into(),
            message_encoding: r::MESSAGE_ENCODING.into(),
            metadata: BTreeMap::new(),
        };
        log.catalog
            .add_channel(&again, &log.config, &mut log.summary);
        assert!(
            log.summary.warnings.is_empty(),
            "a repeated record is not a second channel"
        );
        assert_eq!(log.catalog.topic(1), Some("/scan"));
        assert!(log.catalog.codec(1).is_some());
    }
}
