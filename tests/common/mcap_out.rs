//! Small helpers for the integration tests: read an output MCAP (messages per topic, decoded
//! messages, attachments), run the `posefix` binary, and unique temporary directories.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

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

// ---------------------------------------------------------------- running posefix

pub struct Outcome {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs the binary with `args`; panics if it cannot be started or was killed by a signal.
pub fn posefix<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Outcome {
    let out = Command::new(env!("CARGO_BIN_EXE_posefix"))
        .args(args)
        .output()
        .expect("posefix starts");
    Outcome {
        code: out.status.code().expect("posefix exits normally"),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Runs the binary and asserts the exit code is one of `ok_codes`.
pub fn posefix_ok<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(
    args: &[S],
    ok_codes: &[i32],
) -> Outcome {
    let o = posefix(args);
    assert!(
        ok_codes.contains(&o.code),
        "posefix {args:?} exited with {} (expected one of {ok_codes:?})\nstdout:\n{}\nstderr:\n{}",
        o.code,
        o.stdout,
        o.stderr
    );
    o
}

// ---------------------------------------------------------------- temporary directories

/// A fresh directory under the system temp dir, removed on drop.
pub struct TempDir(PathBuf);

impl TempDir {
    pub fn new(label: &str) -> Self {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!(
            "posefix-test-{label}-{}-{nanos}-{n}",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir)
            .unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
        Self(dir)
    }

    pub fn path(&self) -> &Path {
        &self.0
    }

    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
