//! Message intake: every decoded message of a channel posefix reads goes, by the channel's
//! role, into the stream (scans, odometry, truth, the initial pose) or the static frame tree
//! (the laser mount). Bad messages are counted and named, never fatal.

use super::catalog::Role;
use super::worker::Detected;
use crate::config::RunConfig;
use crate::core::geometry::Pose2;
use crate::core::model::{Observation, StampedPose, TruthSample};
use crate::core::odometry::OdomSample;
use crate::core::stream::{OdomSource, Stream};
use crate::core::tf::{LookupError, Projection, TfTree, TILT_WARNING};
use crate::family::{DecodeError, Decoded};
use crate::summary::{seconds, Counter, Summary};
use mcap::records::MessageHeader;
use std::collections::{BTreeSet, HashSet};

/// How long a scan waits for its laser's mount, in log time: a static transform logged up to
/// this long after a scan is used for it (a late `/tf_static`, as a recorder started before
/// the robot's state publisher logs it), one logged later is not. The rule depends on log
/// times only, so the poses do not depend on how the input is chunked.
pub const MOUNT_WAIT_NS: u64 = 5_000_000_000;

/// The base frame when neither the command line nor the log names one.
pub(super) const DEFAULT_BASE_FRAME: &str = "base_link";
/// Frames of `/tf` kept for the messages that name what a log has (bounded: a log may name
/// thousands).
const MAX_FRAMES_KEPT: usize = 32;

/// The scans aligned without their laser's mount: the laser frame (of the first), how many,
/// and the first.
struct Unmounted {
    frame: String,
    scans: usize,
    first_scan: usize,
    first_log_time: u64,
}

/// The intake's state: the stream the scans line up in, and the static frame tree.
pub(super) struct Ingest {
    pub stream: Stream,
    /// The static frame tree (laser mount).
    tree: TfTree,
    /// Counts the edges the tree has taken: a cached mount holds while it is unchanged.
    tree_version: u64,
    /// The last mount looked up in the tree (every scan of a log asks for the same one).
    mount_cache: Option<MountLookup>,
    /// The scans aligned without their laser's mount.
    unmounted: Option<Unmounted>,
    tilt_warned: bool,
    /// The Foxglove pose channel used as odometry (the first with a pose in the odom frame).
    pub pose_channel: Option<(u16, String)>,
    /// The first topic with an odom→base transform.
    pub tf_odom_topic: Option<String>,
    /// The Foxglove truth and initial-pose channels warned of a pose outside the map frame.
    off_map_warned: HashSet<u16>,
    /// The first Odometry message's child frame: the base frame when none is given.
    odometry_child: Option<String>,
    /// The children of the odom frame on `/tf` (not static), in the order they came: without
    /// `--base-frame`, the first is the base frame of `/tf` odometry.
    tf_odom_children: Vec<String>,
    /// Every frame the transforms off `/tf_static` name (up to [`MAX_FRAMES_KEPT`]).
    tf_frames: BTreeSet<String>,
    /// The topics of the input that carry a map→odom of another publisher, each with the log
    /// time of its first.
    pub foreign_map_odom: Vec<(String, u64)>,
}

/// A mount found in the frame tree: planar, 3-D, and the log time since when it exists.
type MountFound = Result<(Pose2, nalgebra::Isometry3<f64>, u64), LookupError>;

/// A mount lookup kept for the next scan.
struct MountLookup {
    base: String,
    laser: String,
    version: u64,
    found: MountFound,
}

impl Ingest {
    pub(super) fn new(stream: Stream) -> Ingest {
        Ingest {
            stream,
            tree: TfTree::new(),
            tree_version: 0,
            mount_cache: None,
            unmounted: None,
            tilt_warned: false,
            pose_channel: None,
            tf_odom_topic: None,
            off_map_warned: HashSet::new(),
            odometry_child: None,
            tf_odom_children: Vec::new(),
            tf_frames: BTreeSet::new(),
            foreign_map_odom: Vec::new(),
        }
    }

    /// The robot's base frame: `--base-frame`, else the one the log names for the odometry
    /// used (the Odometry's child frame, or the first child of odom on `/tf`), else
    /// [`DEFAULT_BASE_FRAME`]. With wheel odometry it does not matter.
    pub(super) fn base_frame<'a>(&'a self, config: &'a RunConfig) -> &'a str {
        if let Some(base) = config.base_frame() {
            return base;
        }
        let from_log = match self.stream.odom_source() {
            Some(OdomSource::Poses) => self.odometry_child.as_deref(),
            Some(OdomSource::Tf) => self.tf_odom_children.first().map(String::as_str),
            _ => None,
        };
        from_log.unwrap_or(DEFAULT_BASE_FRAME)
    }

    /// What the log's `/tf` says of the odom frame, for the messages about missing frames:
    /// the children of `odom`, else the frames it does name.
    pub(super) fn tf_report(&self, config: &RunConfig) -> String {
        let odom = config.odom_frame();
        if !self.tf_odom_children.is_empty() {
            let to: Vec<String> = self
                .tf_odom_children
                .iter()
                .map(|c| format!("{odom}→{c}"))
                .collect();
            format!("the log's /tf has {}", quoted(&to))
        } else if self.tf_frames.is_empty() {
            "the log has no /tf transforms".into()
        } else {
            let frames: Vec<String> = self.tf_frames.iter().cloned().collect();
            format!("the log's /tf names no `{odom}` but {}", quoted(&frames))
        }
    }

    /// The odom frame's children on `/tf` beyond the one used as the base, for a warning.
    pub(super) fn other_odom_children(&self, config: &RunConfig) -> Vec<String> {
        let base = self.base_frame(config);
        self.tf_odom_children
            .iter()
            .filter(|c| c.as_str() != base)
            .cloned()
            .collect()
    }

    /// A scan, counted whether or not it decoded.
    pub(super) fn push_scan(
        &mut self,
        h: &MessageHeader,
        detected: Result<Detected, DecodeError>,
        summary: &mut Summary,
    ) {
        let ordinal = summary.scans;
        summary.scans += 1;
        match detected {
            Ok(d) => self.stream.push_scan(Observation {
                ordinal,
                log_time: h.log_time,
                publish_time: h.publish_time,
                stamp: d.stamp,
                frame_id: d.frame_id,
                frame_from_laser: d.frame_from_laser,
                cylinders: d.cylinders,
            }),
            Err(e) => summary.skip_record(
                Counter::BadScan,
                format!("scan {ordinal} at log time {}: {e}", seconds(h.log_time)),
            ),
        }
    }

    /// Feeds one decoded message of a channel posefix reads into the run, by the channel's role.
    /// `topic` is the channel's; `tracking` whether scans have been aligned already.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn push_decoded(
        &mut self,
        role: Role,
        h: &MessageHeader,
        topic: &str,
        decoded: Result<Decoded, DecodeError>,
        tracking: bool,
        config: &RunConfig,
        summary: &mut Summary,
    ) {
        let at = || seconds(h.log_time);
        let decoded = match decoded {
            Ok(d) => d,
            Err(e) => {
                let (counter, what) = match role {
                    Role::Odometry | Role::PoseOdometry => (Counter::BadOdometry, "odometry"),
                    Role::Wheels => (Counter::BadOdometry, "joint state"),
                    Role::Transforms { .. } => (Counter::BadOther, "transforms"),
                    Role::InitialPose => (Counter::BadOther, "initial pose"),
                    _ => (Counter::BadOther, "ground truth"),
                };
                summary.skip_record(counter, format!("{what} at log time {}: {e}", at()));
                return;
            }
        };
        match (role, decoded) {
            (Role::Odometry, Decoded::Odometry(o, child)) => {
                if self.odometry_child.is_none() && !child.is_empty() {
                    self.odometry_child = Some(child);
                }
                self.stream.push_odometry(o)
            }
            (Role::PoseOdometry, Decoded::Pose(p)) => {
                if p.frame_id != config.odom_frame() {
                    return; // a pose in another frame is not odometry
                }
                let id = h.channel_id;
                let (used, _) = self
                    .pose_channel
                    .get_or_insert_with(|| (id, topic.to_owned()));
                if *used == id {
                    self.stream.push_odometry(OdomSample {
                        stamp: p.stamp,
                        odom_from_child: p.pose,
                    });
                }
            }
            (Role::Wheels, Decoded::Wheels(w)) => self.stream.push_wheels(w),
            (
                Role::Transforms {
                    static_topic,
                    odometry,
                },
                Decoded::Transforms(ts),
            ) => {
                let (map, odom) = (config.map_frame(), config.odom_frame());
                for t in ts {
                    if !static_topic && self.tf_frames.len() < MAX_FRAMES_KEPT {
                        self.tf_frames.insert(t.parent.clone());
                        self.tf_frames.insert(t.child.clone());
                    }
                    if !static_topic
                        && t.parent == map
                        && t.child == odom
                        && !self.foreign_map_odom.iter().any(|(c, _)| c == topic)
                        && self.foreign_map_odom.len() < MAX_FRAMES_KEPT
                    {
                        self.foreign_map_odom.push((topic.to_owned(), h.log_time));
                    }
                    if !static_topic && t.parent == odom {
                        if !self.tf_odom_children.contains(&t.child)
                            && self.tf_odom_children.len() < MAX_FRAMES_KEPT
                        {
                            self.tf_odom_children.push(t.child.clone());
                        }
                        // odom→base is the odometry: the given base frame, else the first
                        // child of odom (REP-105: base_footprint or base_link)
                        let base = config
                            .base_frame()
                            .or(self.tf_odom_children.first().map(String::as_str));
                        if odometry && base == Some(t.child.as_str()) {
                            if self.tf_odom_topic.is_none() {
                                self.tf_odom_topic = Some(topic.to_owned());
                            }
                            self.stream.push_tf_odometry(OdomSample {
                                stamp: t.stamp,
                                odom_from_child: t.parent_from_child,
                            });
                        }
                    } else if static_topic
                        || ![map, odom].iter().any(|f| *f == t.parent || *f == t.child)
                    {
                        self.tree.insert_3d(
                            &t.parent,
                            &t.child,
                            t.parent_from_child,
                            t.parent_from_child_3d,
                            h.log_time,
                        );
                        self.tree_version += 1;
                    }
                }
            }
            (Role::InitialPose, Decoded::InitialPose(p)) => {
                self.initial_pose(p, h.log_time, tracking, summary)
            }
            (Role::Truth, Decoded::Truth(t)) => self.stream.push_truth(t),
            (Role::InitialPose | Role::Truth, Decoded::Pose(p)) => {
                if p.frame_id != config.map_frame() {
                    if self.off_map_warned.insert(h.channel_id) {
                        summary.warn(format!(
                            "{topic}: a pose in frame `{}`, not in the map frame `{}`, at log time {}: its poses in other frames are not used",
                            p.frame_id,
                            config.map_frame(),
                            at()
                        ));
                    }
                } else if role == Role::Truth {
                    self.stream.push_truth(TruthSample {
                        stamp: p.stamp,
                        position: p.pose.translation.vector.into(),
                    });
                } else {
                    let p = StampedPose {
                        stamp: p.stamp,
                        pose: p.pose,
                    };
                    self.initial_pose(p, h.log_time, tracking, summary);
                }
            }
            _ => {}
        }
    }

    fn initial_pose(
        &mut self,
        p: StampedPose,
        log_time: u64,
        tracking: bool,
        summary: &mut Summary,
    ) {
        if tracking && self.stream.initial_pose().is_none() {
            summary.warn(format!(
                "initial pose at log time {} came after the first scans were aligned: not used",
                seconds(log_time)
            ));
        }
        self.stream.push_initial_pose(p);
    }

    /// Whether the scan's pose in the base frame comes from the frame tree (not with wheel
    /// odometry, which tracks the scanner, nor for a scan without a frame).
    fn needs_mount(&self, o: &Observation) -> bool {
        !(matches!(self.stream.odom_source(), Some(OdomSource::Wheels) | None)
            || o.frame_id.is_empty())
    }

    /// Whether a scan can be aligned now as far as its mount goes: it needs none, the frame
    /// tree has it (logged in time), or the scan has waited [`MOUNT_WAIT_NS`] of log time.
    pub(super) fn mount_settled(&mut self, o: &Observation, config: &RunConfig) -> bool {
        let wait_until = o.log_time.saturating_add(MOUNT_WAIT_NS);
        !self.needs_mount(o)
            || self.stream.horizon() >= wait_until
            || self
                .lookup_mount(o, config)
                .is_ok_and(|(_, _, since)| since <= wait_until)
    }

    /// The base frame → laser frame chain of the tree ([`TfTree::lookup_both`]), cached while
    /// the tree and both frames stay the same.
    fn lookup_mount(&mut self, o: &Observation, config: &RunConfig) -> MountFound {
        let base = self.base_frame(config);
        if let Some(c) = &self.mount_cache {
            if c.version == self.tree_version && c.laser == o.frame_id && c.base == base {
                return c.found.clone();
            }
        }
        let found = self.tree.lookup_both(base, &o.frame_id);
        self.mount_cache = Some(MountLookup {
            base: base.to_owned(),
            laser: o.frame_id.clone(),
            version: self.tree_version,
            found: found.clone(),
        });
        found
    }

    /// Pose of the scan's origin in the odometry's child frame: the static mount from the frame
    /// tree (base frame → the scan's frame), then the scan's own origin in its frame. With wheel
    /// odometry the tracked frame is the scanner itself, as in the lecture. A mount that is not
    /// a rotation about z (upside down, tilted) comes with its [`Projection`], and the pose is
    /// then the projection's virtual laser (a tilt of more than [`TILT_WARNING`] is warned of).
    pub(super) fn mount(
        &mut self,
        o: &Observation,
        config: &RunConfig,
        summary: &mut Summary,
    ) -> (Pose2, Option<Projection>) {
        if !self.needs_mount(o) {
            return (o.frame_from_laser, None);
        }
        let found = self.lookup_mount(o, config);
        let wait_until = o.log_time.saturating_add(MOUNT_WAIT_NS);
        match found {
            Ok((_, _, since)) if since > wait_until => self.unmounted(o),
            Ok((base_from_frame, base_from_frame_3d, _)) => {
                // the scan's own origin (a foxglove.LaserScan's pose) as a turn in its plane
                let origin = o.frame_from_laser;
                let base_from_laser_3d = base_from_frame_3d
                    * nalgebra::Isometry3::new(
                        nalgebra::Vector3::new(origin.translation.x, origin.translation.y, 0.0),
                        nalgebra::Vector3::z() * origin.rotation.angle(),
                    );
                let Some(p) = Projection::of(&base_from_laser_3d) else {
                    // level and face up: the planar chain, as it always was
                    return (base_from_frame * o.frame_from_laser, None);
                };
                if p.tilt > TILT_WARNING && !self.tilt_warned {
                    self.tilt_warned = true;
                    summary.warn(format!(
                        "laser frame `{}`: its scan plane is tilted by {:.1}° from the x-y plane of the base frame `{}`: each beam is projected onto the plane, which holds for upright cylinders but not for the ground or a ramp the tilted beams may hit",
                        o.frame_id,
                        p.tilt.to_degrees(),
                        self.base_frame(config)
                    ));
                }
                (p.base_from_laser, Some(p))
            }
            Err(_) => self.unmounted(o),
        }
    }

    /// A scan aligned without its mount (none in time): the laser at the base frame, counted
    /// for [`Ingest::mount_warnings`].
    fn unmounted(&mut self, o: &Observation) -> (Pose2, Option<Projection>) {
        let u = self.unmounted.get_or_insert_with(|| Unmounted {
            frame: o.frame_id.clone(),
            first_scan: o.ordinal,
            first_log_time: o.log_time,
            scans: 0,
        });
        u.scans += 1;
        (o.frame_from_laser, None)
    }

    /// The warning for the scans aligned without their laser's mount, from the frame tree at
    /// the end of the log (so it does not depend on when in the run the scans were aligned):
    /// what the tree lacks and the frames it does name, or when the mount came.
    pub(super) fn mount_warnings(&self, config: &RunConfig, summary: &mut Summary) {
        let Some(u) = &self.unmounted else {
            return;
        };
        let base = self.base_frame(config);
        let what = match self.tree.lookup_both(base, &u.frame) {
            Ok((_, _, since)) => format!(
                "its mount was logged at log time {}, more than {} s after those scans",
                seconds(since),
                MOUNT_WAIT_NS / 1_000_000_000
            ),
            Err(e) => {
                let frames = self.tree.frames();
                let known = if frames.is_empty() {
                    "the log has no static transforms (/tf_static)".to_owned()
                } else {
                    format!("the static transforms name {}", quoted(&frames))
                };
                if self.tree.knows(&u.frame) {
                    format!("{e} ({known})")
                } else {
                    format!("no static transform names it ({known})")
                }
            }
        };
        summary.warn(format!(
            "laser frame `{}`: {what}; {} scans (the first scan {} at log time {}) were taken to sit at the base frame `{base}`, which can make the poses worse than the odometry's: give the laser's mount on /tf_static",
            u.frame,
            u.scans,
            u.first_scan,
            seconds(u.first_log_time),
        ));
    }
}

/// Frame names as a list for a message: `a`, `b`, `c`.
pub(super) fn quoted(frames: &[String]) -> String {
    frames
        .iter()
        .map(|f| format!("`{f}`"))
        .collect::<Vec<_>>()
        .join(", ")
}
