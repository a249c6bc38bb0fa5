//! `posefix run --bag`: the output as a rosbag2 bag folder, `NAME/NAME_0.mcap` beside
//! `NAME/metadata.yaml`, as `ros2 bag record -s mcap` lays it out, for the ROS 2 releases and
//! tools that open a bag by its folder (Humble's `ros2 bag play`, `rosbags`).
//!
//! **Layout.** The MCAP inside is named `NAME_0.mcap` after the folder, as rosbag2's sequential
//! writer names the first (here the only) file of a bag (`<folder name>_<index>` plus the
//! storage plugin's extension).
//!
//! **metadata.yaml** is [`BagMetadata::from_mcap`] of the finished MCAP, written by
//! [`BagMetadata::to_yaml`]: every channel of the output (the input's and posefix's own) with its
//! message count from the Statistics record, start and duration from its message times. It is
//! version 8 of rosbag2's format, whose `offered_qos_profiles` is one YAML string per topic with
//! integer enums: the newest version Humble reads (Humble's reader takes that field as a string
//! for every version from 4 on; version 9 made it a YAML list, which Humble cannot read), and
//! Jazzy and later read every version. The QoS string is the one `ros2 bag record` stored in the
//! channel's metadata (`offered_qos_profiles`) when the input has it, else the profile posefix
//! gives its own channels ([`crate::codec::ros2::qos_profiles_yaml`]).
//!
//! **Only ROS 2 channels.** rosbag2 keeps a serialization format per topic, but plays a topic
//! by loading its type (`pkg/msg/Type`) and converts only between formats it has a plugin for;
//! `rosbags` refuses any format but `cdr`. A channel that is not CDR with a `ros2msg` (or
//! `ros2idl`) schema (a Foxglove JSON or protobuf log's) makes `--bag` fail, naming it.
//!
//! **Atomic.** The folder is built under a temporary name beside it (`.NAME.posefix-PID.tmp/`,
//! removed on failure and by the signal handler, like the MCAP's temporary) and renamed into
//! place when the MCAP is complete and metadata.yaml written. An existing bag folder at the
//! destination (one holding metadata.yaml and nothing but `*.mcap` files besides, or nothing but
//! the files posefix writes there) is replaced, as `posefix run` replaces an existing output
//! file; any other existing folder or file is refused.

use super::source::parse_record;
use super::summary_reader::SummarySection;
use crate::codec::ros2::qos_profiles_yaml;
use mcap::records::Record;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The bag's metadata file, in its folder.
pub const METADATA_FILE: &str = "metadata.yaml";
/// The rosbag2 metadata version written (see the module's doc).
pub const METADATA_VERSION: u32 = 8;
/// rosbag2's `storage_identifier` of the MCAP storage plugin.
pub const STORAGE_IDENTIFIER: &str = "mcap";

/// Why a bag folder could not be written.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("--bag: {} has no folder name: give -o the bag's folder, e.g. -o out_bag", path.display())]
    NoName { path: PathBuf },
    #[error("--bag: the output {} is a file: with --bag, -o names the bag's folder", path.display())]
    IsAFile { path: PathBuf },
    #[error(
        "--bag: {} exists and is not a bag folder (metadata.yaml with *.mcap files only): remove it or give -o another folder",
        path.display()
    )]
    NotABag { path: PathBuf },
    #[error("--bag: the input {} is inside the bag folder {} the output would replace", input.display(), folder.display())]
    InputInside { input: PathBuf, folder: PathBuf },
    #[error(
        "--bag: the channel {topic} is not a ROS 2 topic (message encoding {message_encoding:?}, schema {schema:?} of encoding {schema_encoding:?}); a rosbag2 bag holds CDR topics with ROS 2 message definitions only: run without --bag"
    )]
    NotRos2 {
        topic: String,
        message_encoding: String,
        schema: String,
        schema_encoding: String,
    },
    #[error("--bag: cannot read the summary of {}: {reason}", path.display())]
    Summary { path: PathBuf, reason: String },
    #[error("--bag: cannot {what} {}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// One topic of a bag: a channel of its MCAP.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagTopic {
    pub name: String,
    /// `pkg/msg/Type`, the schema's name.
    pub type_name: String,
    /// The channel's message encoding (`cdr`).
    pub serialization_format: String,
    /// rosbag2's YAML text of the publishers' QoS profiles.
    pub offered_qos_profiles: String,
    /// The channel's `topic_type_hash` metadata (RIHS01_…), or empty.
    pub type_description_hash: String,
    pub message_count: u64,
}

/// What metadata.yaml says of a one-file MCAP bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMetadata {
    /// The MCAP's file name in the folder.
    pub file: String,
    /// Log time of the first message, nanoseconds since the epoch (0 without messages).
    pub starting_time: u64,
    /// Last message's log time minus the first's, nanoseconds.
    pub duration: u64,
    pub message_count: u64,
    /// Every channel, by channel id.
    pub topics: Vec<BagTopic>,
}

/// The MCAP file name inside the bag folder `folder`: `NAME_0.mcap`.
pub fn mcap_name(folder: &Path) -> Option<String> {
    let name = folder.file_name()?.to_string_lossy();
    Some(format!("{name}_0.mcap"))
}

/// The MCAP file of the bag folder `folder`: `folder/NAME_0.mcap`.
pub fn mcap_path(folder: &Path) -> Option<PathBuf> {
    mcap_name(folder).map(|n| folder.join(n))
}

/// Whether `folder` is a bag folder posefix may replace: a folder holding metadata.yaml and
/// nothing but `*.mcap` files besides.
pub fn is_bag_folder(folder: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(folder) else {
        return false;
    };
    let mut has_metadata = false;
    for entry in entries {
        let Ok(entry) = entry else { return false };
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if name == METADATA_FILE && is_file {
            has_metadata = true;
        } else if !(is_file && name.to_ascii_lowercase().ends_with(".mcap")) {
            return false;
        }
    }
    has_metadata
}

/// Whether every entry of `folder` is one posefix writes there (`NAME_0.mcap`,
/// metadata.yaml): a bag of posefix's that lost its metadata.yaml, or an empty folder.
fn holds_only_own_files(folder: &Path) -> bool {
    let (Some(mcap), Ok(entries)) = (mcap_name(folder), std::fs::read_dir(folder)) else {
        return false;
    };
    entries.into_iter().all(|e| {
        e.is_ok_and(|e| {
            let name = e.file_name();
            e.file_type().is_ok_and(|t| t.is_file()) && (name == *METADATA_FILE || name == *mcap)
        })
    })
}

impl BagMetadata {
    /// The metadata of the MCAP at `path` from its summary section (schemas, channels,
    /// Statistics), to be written beside it as `file`. Fails on a channel that is not ROS 2.
    pub fn from_mcap(path: &Path, file: &str) -> Result<BagMetadata, BagError> {
        let summary_error = |reason: String| BagError::Summary {
            path: path.to_path_buf(),
            reason,
        };
        let section = SummarySection::read(path).map_err(|e| summary_error(e.to_string()))?;
        let mut schemas = BTreeMap::new();
        let mut channels = BTreeMap::new();
        let mut statistics = None;
        for (opcode, body) in section.records() {
            match parse_record(opcode, body) {
                Ok(Record::Schema { header, .. }) => {
                    schemas.insert(header.id, (header.name, header.encoding));
                }
                Ok(Record::Channel(c)) => {
                    channels.insert(c.id, c);
                }
                Ok(Record::Statistics(s)) => statistics = Some(s),
                Ok(_) => {}
                Err(e) => return Err(summary_error(format!("a bad summary record: {e}"))),
            }
        }
        let statistics = statistics.ok_or_else(|| summary_error("no Statistics record".into()))?;
        let mut topics = Vec::with_capacity(channels.len());
        for (id, c) in channels {
            let (schema, schema_encoding) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
            if c.message_encoding != "cdr"
                || !matches!(schema_encoding.as_str(), "ros2msg" | "ros2idl")
            {
                return Err(BagError::NotRos2 {
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    schema,
                    schema_encoding,
                });
            }
            let offered_qos_profiles = match c.metadata.get("offered_qos_profiles") {
                Some(q) if !q.trim().is_empty() => q.clone(),
                _ => qos_profiles_yaml(is_latched(&c.topic)),
            };
            topics.push(BagTopic {
                message_count: statistics
                    .channel_message_counts
                    .get(&id)
                    .copied()
                    .unwrap_or(0),
                name: c.topic,
                type_name: schema,
                serialization_format: c.message_encoding,
                offered_qos_profiles,
                type_description_hash: c
                    .metadata
                    .get("topic_type_hash")
                    .cloned()
                    .unwrap_or_default(),
            });
        }
        let (starting_time, duration) = if statistics.message_count == 0 {
            (0, 0)
        } else {
            (
                statistics.message_start_time,
                statistics
                    .message_end_time
                    .saturating_sub(statistics.message_start_time),
            )
        };
        Ok(BagMetadata {
            file: file.to_owned(),
            starting_time,
            duration,
            message_count: statistics.message_count,
            topics,
        })
    }

    /// The text of metadata.yaml, laid out as rosbag2 writes it (version
    /// [`METADATA_VERSION`]); every string double-quoted, so any topic name or QoS text reads
    /// back as written.
    pub fn to_yaml(&self) -> String {
        let mut y = String::new();
        let file = quoted(&self.file);
        // writing into a String cannot fail
        let _ = write!(
            y,
            "rosbag2_bagfile_information:\n\
             \x20 version: {METADATA_VERSION}\n\
             \x20 storage_identifier: {STORAGE_IDENTIFIER}\n\
             \x20 duration:\n\
             \x20   nanoseconds: {duration}\n\
             \x20 starting_time:\n\
             \x20   nanoseconds_since_epoch: {start}\n\
             \x20 message_count: {count}\n",
            duration = self.duration,
            start = self.starting_time,
            count = self.message_count,
        );
        if self.topics.is_empty() {
            y.push_str("  topics_with_message_count: []\n");
        } else {
            y.push_str("  topics_with_message_count:\n");
        }
        for t in &self.topics {
            let _ = write!(
                y,
                "    - topic_metadata:\n\
                 \x20       name: {}\n\
                 \x20       type: {}\n\
                 \x20       serialization_format: {}\n\
                 \x20       offered_qos_profiles: {}\n\
                 \x20       type_description_hash: {}\n\
                 \x20     message_count: {}\n",
                quoted(&t.name),
                quoted(&t.type_name),
                quoted(&t.serialization_format),
                quoted(&t.offered_qos_profiles),
                quoted(&t.type_description_hash),
                t.message_count,
            );
        }
        let _ = write!(
            y,
            "  compression_format: \"\"\n\
             \x20 compression_mode: \"\"\n\
             \x20 relative_file_paths:\n\
             \x20   - {file}\n\
             \x20 files:\n\
             \x20   - path: {file}\n\
             \x20     starting_time:\n\
             \x20       nanoseconds_since_epoch: {start}\n\
             \x20     duration:\n\
             \x20       nanoseconds: {duration}\n\
             \x20     message_count: {count}\n\
             \x20 custom_data: ~\n\
             \x20 ros_distro: \"\"\n",
            duration = self.duration,
            start = self.starting_time,
            count = self.message_count,
        );
        y
    }
}

/// Whether a topic's publishers latch (transient local): `/tf_static`, as posefix's own.
fn is_latched(topic: &str) -> bool {
    topic.trim_start_matches('/') == "tf_static"
}

/// `s` as a YAML double-quoted scalar: `"` and `\` escaped, line breaks, tabs and every other
/// character YAML does not allow printed as escapes.
pub fn quoted(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if (c as u32) < 0x20 || c == '\u{7f}' => {
                let _ = write!(out, "\\x{:02x}", c as u32);
            }
            // C1 controls, the byte-order mark and the non-characters YAML excludes; U+0085,
            // U+2028 and U+2029 are line breaks to YAML
            '\u{80}'..='\u{9f}'
            | '\u{2028}'
            | '\u{2029}'
            | '\u{feff}'
            | '\u{fffe}'
            | '\u{ffff}' => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// Writes the bag folder `folder`: `produce` writes its MCAP at the path it is given (inside
/// the temporary folder), then metadata.yaml is written from that MCAP and the folder renamed
/// into place (see the module's doc). `input`, when a file, must not lie in the folder replaced.
pub fn write_bag<T, E: From<BagError>>(
    folder: &Path,
    input: Option<&Path>,
    produce: impl FnOnce(&Path) -> Result<T, E>,
) -> Result<T, E> {
    let dest = std::path::absolute(folder).map_err(|source| BagError::Io {
        what: "resolve",
        path: folder.to_path_buf(),
        source,
    })?;
    let (Some(parent), Some(name)) = (dest.parent(), dest.file_name()) else {
        return Err(BagError::NoName {
            path: folder.to_path_buf(),
        }
        .into());
    };
    let name = name.to_string_lossy().into_owned();
    if name == "." || name == ".." {
        return Err(BagError::NoName {
            path: folder.to_path_buf(),
        }
        .into());
    }
    let replace = check_destination(folder, input)?;
    let tmp =
        TempFolder::create(parent.join(format!(".{name}.posefix-{}.tmp", std::process::id())))?;
    let file = format!("{name}_0.mcap");
    let mcap = tmp.path.join(&file);
    let produced = produce(&mcap)?;
    let metadata = BagMetadata::from_mcap(&mcap, &file)?;
    let yaml_path = tmp.path.join(METADATA_FILE);
    std::fs::write(&yaml_path, metadata.to_yaml()).map_err(|source| BagError::Io {
        what: "write",
        path: yaml_path,
        source,
    })?;
    tmp.rename_to(&dest, replace)?;
    Ok(produced)
}

/// Whether the destination is to be replaced (an existing bag folder), or an error when it
/// cannot be written.
fn check_destination(folder: &Path, input: Option<&Path>) -> Result<bool, BagError> {
    let Ok(meta) = std::fs::symlink_metadata(folder) else {
        return Ok(false);
    };
    if !meta.is_dir() {
        return Err(if std::fs::metadata(folder).is_ok_and(|m| m.is_dir()) {
            BagError::NotABag {
                path: folder.to_path_buf(),
            }
        } else {
            BagError::IsAFile {
                path: folder.to_path_buf(),
            }
        });
    }
    if !is_bag_folder(folder) && !holds_only_own_files(folder) {
        return Err(BagError::NotABag {
            path: folder.to_path_buf(),
        });
    }
    if let Some(input) = input.filter(|i| *i != Path::new("-")) {
        if let (Ok(i), Ok(f)) = (std::fs::canonicalize(input), std::fs::canonicalize(folder)) {
            if i.starts_with(&f) {
                return Err(BagError::InputInside {
                    input: input.to_path_buf(),
                    folder: folder.to_path_buf(),
                });
            }
        }
    }
    Ok(true)
}

/// The temporary folder a bag is built in: removed when dropped unless renamed into place, and
/// by the signal handler meanwhile.
struct TempFolder {
    path: PathBuf,
    renamed: bool,
}

impl TempFolder {
    fn create(path: PathBuf) -> Result<TempFolder, BagError> {
        // a leftover of an earlier process with this id
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir(&path).map_err(|source| BagError::Io {
            what: "create the temporary folder",
            path: path.clone(),
            source,
        })?;
        super::sink::register_temporary(&path);
        Ok(TempFolder {
            path,
            renamed: false,
        })
    }

    /// Renames the folder to `dest`; with `replace`, the bag folder there goes (moved aside
    /// first, put back when the rename fails, removed after).
    fn rename_to(mut self, dest: &Path, replace: bool) -> Result<(), BagError> {
        let io = |what, path: &Path| {
            let path = path.to_path_buf();
            move |source| BagError::Io { what, path, source }
        };
        let old = replace.then(|| self.path.with_extension("old"));
        if let Some(old) = &old {
            let _ = std::fs::remove_dir_all(old);
            std::fs::rename(dest, old).map_err(io("move aside the bag folder", dest))?;
        }
        if let Err(e) = std::fs::rename(&self.path, dest) {
            if let Some(old) = &old {
                let _ = std::fs::rename(old, dest);
            }
            return Err(io("rename the finished bag folder into", dest)(e));
        }
        self.renamed = true;
        super::sink::unregister_temporary(&self.path);
        if let Some(old) = &old {
            std::fs::remove_dir_all(old).map_err(io("remove the replaced bag folder", old))?;
        }
        Ok(())
    }
}

impl Drop for TempFolder {
    fn drop(&mut self) {
        if !self.renamed {
            let _ = std::fs::remove_dir_all(&self.path);
            super::sink::unregister_temporary(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn topic(name: &str, count: u64) -> BagTopic {
        BagTopic {
            name: name.into(),
            type_name: "tf2_msgs/msg/TFMessage".into(),
            serialization_format: "cdr".into(),
            offered_qos_profiles: qos_profiles_yaml(is_latched(name)),
            type_description_hash: String::new(),
            message_count: count,
        }
    }

    #[test]
    fn the_yaml_is_rosbag2s_layout() {
        let m = BagMetadata {
            file: "out_0.mcap".into(),
            starting_time: 1_700_000_000_000_000_000,
            duration: 59_900_000_000,
            message_count: 3,
            topics: vec![topic("/tf", 2), topic("/tf_static", 1)],
        };
        let q = |latched| quoted(&qos_profiles_yaml(latched));
        let expected = format!(
            r#"rosbag2_bagfile_information:
  version: 8
  storage_identifier: mcap
  duration:
    nanoseconds: 59900000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 3
  topics_with_message_count:
    - topic_metadata:
        name: "/tf"
        type: "tf2_msgs/msg/TFMessage"
        serialization_format: "cdr"
        offered_qos_profiles: {}
        type_description_hash: ""
      message_count: 2
    - topic_metadata:
        name: "/tf_static"
        type: "tf2_msgs/msg/TFMessage"
        serialization_format: "cdr"
        offered_qos_profiles: {}
        type_description_hash: ""
      message_count: 1
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - "out_0.mcap"
  files:
    - path: "out_0.mcap"
      starting_time:
        nanoseconds_since_epoch: 1700000000000000000
      duration:
        nanoseconds: 59900000000
      message_count: 3
  custom_data: ~
  ros_distro: ""
"#,
            q(false),
            q(true)
        );
        assert_eq!(m.to_yaml(), expected);
        assert!(q(true).contains(r"\n  durability: 1\n"), "{}", q(true));
        let empty = BagMetadata {
            topics: vec![],
            ..m
        };
        assert!(empty
            .to_yaml()
            .contains("\n  topics_with_message_count: []\n"));
    }

    #[test]
    fn quoting_escapes_what_yaml_needs() {
        assert_eq!(quoted("/a b: c # d"), r#""/a b: c # d""#);
        assert_eq!(quoted("say \"hi\"\\"), r#""say \"hi\"\\""#);
        assert_eq!(quoted("a\nb\tc\r\u{1}\u{7f}"), r#""a\nb\tc\r\x01\x7f""#);
        assert_eq!(
            quoted("\u{85}\u{2028}\u{feff}é"),
            "\"\\u0085\\u2028\\ufeffé\""
        );
        assert_eq!(quoted(""), r#""""#);
    }

    #[test]
    fn the_mcap_is_named_after_the_folder() {
        assert_eq!(
            mcap_name(Path::new("runs/out_bag")).as_deref(),
            Some("out_bag_0.mcap")
        );
        assert_eq!(
            mcap_path(Path::new("runs/b")),
            Some(PathBuf::from("runs/b/b_0.mcap"))
        );
    }

    #[test]
    fn only_a_bag_folder_is_replaced() {
        let dir = std::env::temp_dir().join(format!("posefix-bag-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        assert!(!is_bag_folder(&dir), "empty: no metadata.yaml");
        assert!(check_destination(&dir, None).unwrap(), "empty: replaced");
        let own = dir.join(mcap_name(&dir).unwrap());
        std::fs::write(&own, b"").unwrap();
        assert!(!is_bag_folder(&dir));
        assert!(
            check_destination(&dir, None).unwrap(),
            "posefix's MCAP only"
        );
        std::fs::remove_file(&own).unwrap();
        std::fs::write(dir.join("x_0.mcap"), b"").unwrap();
        assert!(!is_bag_folder(&dir));
        assert!(check_destination(&dir, None).is_err(), "another MCAP only");
        std::fs::write(dir.join(METADATA_FILE), b"").unwrap();
        assert!(is_bag_folder(&dir));
        assert!(check_destination(&dir, None).unwrap());
        let input = dir.join("x_0.mcap");
        assert!(matches!(
            check_destination(&dir, Some(&input)),
            Err(BagError::InputInside { .. })
        ));
        std::fs::write(dir.join("notes.txt"), b"mine").unwrap();
        assert!(!is_bag_folder(&dir));
        assert!(matches!(
            check_destination(&dir, None),
            Err(BagError::NotABag { .. })
        ));
        assert!(matches!(
            check_destination(&dir.join("notes.txt"), None),
            Err(BagError::IsAFile { .. })
        ));
        assert!(!check_destination(&dir.join("new"), None).unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
