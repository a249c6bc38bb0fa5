//! The static frame tree: where the laser sits on the robot.
//!
//! Edges come from `/tf_static` (or static Foxglove FrameTransforms): each child frame has one
//! parent and the pose of the child in it. [`TfTree::lookup`] composes the chain between any two
//! frames of one tree (up from both to their common ancestor), so a laser mounted through a
//! chain of frames (base → mount → laser) is found as well as a direct one. Frame names are
//! compared without a leading `/` (`/base_link` is `base_link`). Pure: no time, no I/O.

use crate::core::geometry::Pose2;
use std::collections::HashMap;

/// A frame id without its leading `/` (tf2 ignores it, old bags write it).
pub fn normalize_frame(frame: &str) -> &str {
    frame.trim_start_matches('/')
}

/// A tree of frames: for each child, its parent and `parent_from_child`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TfTree {
    parent_of: HashMap<String, (String, Pose2)>,
}

/// Why a lookup found no transform.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LookupError {
    /// A frame the tree has never seen.
    UnknownFrame(String),
    /// Both frames are known, but in trees that do not connect.
    NotConnected { target: String, source: String },
}

impl std::fmt::Display for LookupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LookupError::UnknownFrame(frame) => {
                write!(f, "no static transform names frame `{frame}`")
            }
            LookupError::NotConnected { target, source } => {
                write!(
                    f,
                    "the static transforms do not connect `{source}` to `{target}`"
                )
            }
        }
    }
}

impl TfTree {
    pub fn new() -> Self {
        Self::default()
    }

    /// No edges at all.
    pub fn is_empty(&self) -> bool {
        self.parent_of.is_empty()
    }

    /// Sets (or replaces: the newest wins, as in tf2) the pose of `child` in `parent`.
    /// Returns false, and changes nothing, when the edge would close a loop (a frame would
    /// become its own ancestor) or names one frame twice.
    pub fn insert(&mut self, parent: &str, child: &str, parent_from_child: Pose2) -> bool {
        let (parent, child) = (normalize_frame(parent), normalize_frame(child));
        if parent == child || parent.is_empty() || child.is_empty() {
            return false;
        }
        if self.ancestors(parent).iter().any(|(f, _)| f == child) {
            return false;
        }
        self.parent_of
            .insert(child.to_owned(), (parent.to_owned(), parent_from_child));
        true
    }

    /// Every frame of the tree, sorted.
    pub fn frames(&self) -> Vec<String> {
        let mut frames: Vec<String> = self
            .parent_of
            .iter()
            .flat_map(|(child, (parent, _))| [child.clone(), parent.clone()])
            .collect();
        frames.sort();
        frames.dedup();
        frames
    }

    /// Whether an edge names the frame (as parent or child).
    pub fn knows(&self, frame: &str) -> bool {
        let frame = normalize_frame(frame);
        self.parent_of.contains_key(frame) || self.parent_of.values().any(|(p, _)| p == frame)
    }

    /// The frame and its ancestors up to the root, each with the pose of `frame` in it; the
    /// first entry is (frame, identity).
    fn ancestors(&self, frame: &str) -> Vec<(String, Pose2)> {
        let mut out = vec![(frame.to_owned(), Pose2::identity())];
        let mut current = frame.to_owned();
        let mut ancestor_from_frame = Pose2::identity();
        while let Some((parent, parent_from_current)) = self.parent_of.get(&current) {
            ancestor_from_frame = parent_from_current * ancestor_from_frame;
            current = parent.clone();
            out.push((current.clone(), ancestor_from_frame));
            if out.len() > self.parent_of.len() + 1 {
                break; // cannot happen: insert refuses loops
            }
        }
        out
    }

    /// `target_from_source`: the pose of frame `source` in frame `target`.
    pub fn lookup(&self, target: &str, source: &str) -> Result<Pose2, LookupError> {
        let (target, source) = (normalize_frame(target), normalize_frame(source));
        if target == source {
            return Ok(Pose2::identity());
        }
        for f in [target, source] {
            if !self.knows(f) {
                return Err(LookupError::UnknownFrame(f.to_owned()));
            }
        }
        let up_source = self.ancestors(source);
        let up_target = self.ancestors(target);
        for (name, ancestor_from_source) in &up_source {
            if let Some((_, ancestor_from_target)) = up_target.iter().find(|(n, _)| n == name) {
                return Ok(ancestor_from_target.inverse() * ancestor_from_source);
            }
        }
        Err(LookupError::NotConnected {
            target: target.to_owned(),
            source: source.to_owned(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::geometry::{pose, yaw, Point};

    fn close(a: &Pose2, b: &Pose2) -> bool {
        (a.translation.vector - b.translation.vector).norm() < 1e-12
            && (yaw(a) - yaw(b)).abs() < 1e-12
    }

    #[test]
    fn a_direct_edge_and_its_inverse() {
        let mut t = TfTree::new();
        let base_from_laser = pose(0.2, -0.1, 0.5);
        assert!(t.insert("base_link", "laser", base_from_laser));
        assert!(close(
            &t.lookup("base_link", "laser").unwrap(),
            &base_from_laser
        ));
        assert!(close(
            &t.lookup("laser", "base_link").unwrap(),
            &base_from_laser.inverse()
        ));
        assert_eq!(t.lookup("laser", "laser"), Ok(Pose2::identity()));
    }

    #[test]
    fn a_chain_is_composed() {
        let mut t = TfTree::new();
        let base_from_mount = pose(0.3, 0.0, 0.25);
        let mount_from_laser = pose(0.0, 0.1, -1.0);
        t.insert("base_link", "mount", base_from_mount);
        t.insert("mount", "laser", mount_from_laser);
        let got = t.lookup("base_link", "laser").unwrap();
        assert!(close(&got, &(base_from_mount * mount_from_laser)));
        // a point in the laser frame lands where the chain puts it
        let p = Point::new(1.0, 2.0);
        let expected = base_from_mount * (mount_from_laser * p);
        assert!(((got * p) - expected).norm() < 1e-12);
    }

    #[test]
    fn siblings_meet_at_their_common_parent() {
        let mut t = TfTree::new();
        t.insert("base_link", "laser", pose(0.2, 0.0, 0.0));
        t.insert("base_link", "camera", pose(0.0, 0.3, 1.0));
        let camera_from_laser = t.lookup("camera", "laser").unwrap();
        let expected = pose(0.0, 0.3, 1.0).inverse() * pose(0.2, 0.0, 0.0);
        assert!(close(&camera_from_laser, &expected));
    }

    #[test]
    fn leading_slashes_are_ignored() {
        let mut t = TfTree::new();
        t.insert("/base_link", "/laser", pose(0.1, 0.0, 0.0));
        assert!(t.lookup("base_link", "laser").is_ok());
        assert!(t.lookup("/base_link", "laser").is_ok());
        assert_eq!(normalize_frame("//a/b"), "a/b");
    }

    #[test]
    fn missing_links_are_reported() {
        let mut t = TfTree::new();
        assert!(t.is_empty());
        t.insert("base_link", "laser", pose(0.1, 0.0, 0.0));
        t.insert("robot2", "laser2", pose(0.1, 0.0, 0.0));
        assert_eq!(
            t.lookup("base_link", "sonar"),
            Err(LookupError::UnknownFrame("sonar".into()))
        );
        assert!(matches!(
            t.lookup("base_link", "laser2"),
            Err(LookupError::NotConnected { .. })
        ));
    }

    #[test]
    fn the_frames_it_knows_for_messages() {
        let mut t = TfTree::new();
        assert!(t.frames().is_empty());
        t.insert("base_footprint", "base_link", Pose2::identity());
        t.insert("base_link", "/base_scan", Pose2::identity());
        assert_eq!(t.frames(), ["base_footprint", "base_link", "base_scan"]);
        assert!(t.knows("/base_scan") && t.knows("base_footprint") && !t.knows("laser"));
    }

    #[test]
    fn loops_are_refused_and_newest_wins() {
        let mut t = TfTree::new();
        assert!(t.insert("a", "b", pose(1.0, 0.0, 0.0)));
        assert!(t.insert("b", "c", pose(1.0, 0.0, 0.0)));
        assert!(!t.insert("c", "a", pose(1.0, 0.0, 0.0)));
        assert!(!t.insert("a", "a", Pose2::identity()));
        assert!(t.insert("a", "b", pose(2.0, 0.0, 0.0)));
        assert!((t.lookup("a", "c").unwrap().translation.x - 3.0).abs() < 1e-12);
    }
}
