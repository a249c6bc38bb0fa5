//! The static frame tree: where the laser sits on the robot.
//!
//! Edges come from `/tf_static` (or static Foxglove FrameTransforms): each child frame has one
//! parent and the pose of the child in it. [`TfTree::lookup`] composes the chain between any two
//! frames of one tree (up from both to their common ancestor), so a laser mounted through a
//! chain of frames (base → mount → laser) is found as well as a direct one. Frame names are
//! compared without a leading `/` (`/base_link` is `base_link`). Pure: no time, no I/O.
//!
//! Each edge keeps its planar part (x, y, yaw: what a scanner mounted level needs, composed in
//! 2-D exactly as before there were 3-D edges) and its whole 3-D transform, for a scanner
//! mounted upside down or tilted: [`Projection`] takes each beam's direction through the
//! mount's 3-D rotation onto the base's x-y plane.

use crate::core::detect::Cylinder;
use crate::core::geometry::{pose, Point, Pose2};
use nalgebra::{Isometry3, Matrix2, Vector2};
use std::collections::HashMap;

/// A frame id without its leading `/` (tf2 ignores it, old bags write it).
pub fn normalize_frame(frame: &str) -> &str {
    frame.trim_start_matches('/')
}

/// A tree of frames: for each child, its parent and `parent_from_child`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TfTree {
    /// child → (parent, planar parent_from_child, 3-D parent_from_child, since): `since` is
    /// the log time the child was first given this parent (a newer value keeps it)
    parent_of: HashMap<String, (String, Pose2, Isometry3<f64>, u64)>,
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

    /// Sets (or replaces: the newest wins, as in tf2) the pose of `child` in `parent`, a
    /// rotation about z. Returns false, and changes nothing, when the edge would close a loop
    /// (a frame would become its own ancestor) or names one frame twice.
    pub fn insert(&mut self, parent: &str, child: &str, parent_from_child: Pose2) -> bool {
        let t = parent_from_child.translation;
        let full = Isometry3::new(
            nalgebra::Vector3::new(t.x, t.y, 0.0),
            nalgebra::Vector3::z() * parent_from_child.rotation.angle(),
        );
        self.insert_3d(parent, child, parent_from_child, full, 0)
    }

    /// [`TfTree::insert`] with the whole 3-D transform too (`planar` is its x, y and yaw),
    /// logged at `log_time`.
    pub fn insert_3d(
        &mut self,
        parent: &str,
        child: &str,
        planar: Pose2,
        full: Isometry3<f64>,
        log_time: u64,
    ) -> bool {
        let (parent, child) = (normalize_frame(parent), normalize_frame(child));
        if parent == child || parent.is_empty() || child.is_empty() {
            return false;
        }
        if self.ancestors(parent).iter().any(|(f, ..)| f == child) {
            return false;
        }
        let since = match self.parent_of.get(child) {
            Some((p, _, _, since)) if p == parent => (*since).min(log_time),
            _ => log_time,
        };
        self.parent_of
            .insert(child.to_owned(), (parent.to_owned(), planar, full, since));
        true
    }

    /// Every frame of the tree, sorted.
    pub fn frames(&self) -> Vec<String> {
        let mut frames: Vec<String> = self
            .parent_of
            .iter()
            .flat_map(|(child, (parent, ..))| [child.clone(), parent.clone()])
            .collect();
        frames.sort();
        frames.dedup();
        frames
    }

    /// Whether an edge names the frame (as parent or child).
    pub fn knows(&self, frame: &str) -> bool {
        let frame = normalize_frame(frame);
        self.parent_of.contains_key(frame) || self.parent_of.values().any(|(p, ..)| p == frame)
    }

    /// The frame and its ancestors up to the root, each with the pose of `frame` in it (planar
    /// and 3-D) and since when the chain up to it exists; the first entry is (frame, identity,
    /// identity, 0).
    fn ancestors(&self, frame: &str) -> Vec<(String, Pose2, Isometry3<f64>, u64)> {
        let mut out = vec![(
            frame.to_owned(),
            Pose2::identity(),
            Isometry3::identity(),
            0,
        )];
        let mut current = frame.to_owned();
        let mut ancestor_from_frame = Pose2::identity();
        let mut ancestor_from_frame_3d = Isometry3::identity();
        let mut chain_since = 0;
        while let Some((parent, planar, full, since)) = self.parent_of.get(&current) {
            ancestor_from_frame = planar * ancestor_from_frame;
            ancestor_from_frame_3d = full * ancestor_from_frame_3d;
            chain_since = chain_since.max(*since);
            current = parent.clone();
            out.push((
                current.clone(),
                ancestor_from_frame,
                ancestor_from_frame_3d,
                chain_since,
            ));
            if out.len() > self.parent_of.len() + 1 {
                break; // cannot happen: insert refuses loops
            }
        }
        out
    }

    /// `target_from_source`: the pose of frame `source` in frame `target`, from the edges'
    /// planar parts (x, y, yaw).
    pub fn lookup(&self, target: &str, source: &str) -> Result<Pose2, LookupError> {
        self.lookup_both(target, source).map(|(planar, ..)| planar)
    }

    /// [`TfTree::lookup`], planar and 3-D (the chain composed both ways), and the log time
    /// since when the chain exists (the latest of its edges' first `log_time`).
    pub fn lookup_both(
        &self,
        target: &str,
        source: &str,
    ) -> Result<(Pose2, Isometry3<f64>, u64), LookupError> {
        let (target, source) = (normalize_frame(target), normalize_frame(source));
        if target == source {
            return Ok((Pose2::identity(), Isometry3::identity(), 0));
        }
        for f in [target, source] {
            if !self.knows(f) {
                return Err(LookupError::UnknownFrame(f.to_owned()));
            }
        }
        let up_source = self.ancestors(source);
        let up_target = self.ancestors(target);
        for (name, ancestor_from_source, full_source, since_source) in &up_source {
            if let Some((_, ancestor_from_target, full_target, since_target)) =
                up_target.iter().find(|(n, ..)| n == name)
            {
                return Ok((
                    ancestor_from_target.inverse() * ancestor_from_source,
                    full_target.inverse() * full_source,
                    (*since_source).max(*since_target),
                ));
            }
        }
        Err(LookupError::NotConnected {
            target: target.to_owned(),
            source: source.to_owned(),
        })
    }
}

/// A scan plane tilted by more than this from the base's x-y plane is warned of, radians (3°).
pub const TILT_WARNING: f64 = 3.0 * std::f64::consts::PI / 180.0;

/// How the beams of a laser whose mount is not a rotation about z (upside down, tilted) land
/// in the base's x-y plane: each beam's direction goes through the mount's 3-D rotation and is
/// projected onto the plane. The cylinders are then re-expressed in a planar "virtual laser"
/// at [`Projection::base_from_laser`] (the laser's position, heading along its projected x
/// axis), so the rest of the run works in 2-D as for a level scanner. Upside down (roll π)
/// mirrors the scan: a bearing `a` becomes `-a`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// The top-left 2×2 of the mount's rotation: a laser-frame direction in the plane onto the
    /// base's x-y plane.
    linear: Matrix2<f64>,
    /// The virtual laser's pose in the base frame.
    pub base_from_laser: Pose2,
    /// Angle between the scan plane and the base's x-y plane, radians (0 upside down).
    pub tilt: f64,
}

impl Projection {
    /// The projection of a mount, or `None` when the mount is a rotation about z (the scan
    /// plane is the base's, face up): then its planar pose is the mount, as before.
    pub fn of(base_from_laser: &Isometry3<f64>) -> Option<Projection> {
        let r = base_from_laser.rotation.to_rotation_matrix();
        let r = r.matrix();
        if r[(0, 2)] == 0.0 && r[(1, 2)] == 0.0 && r[(2, 2)] > 0.0 {
            return None;
        }
        let t = base_from_laser.translation.vector;
        let linear = Matrix2::new(r[(0, 0)], r[(0, 1)], r[(1, 0)], r[(1, 1)]);
        Some(Projection {
            linear,
            base_from_laser: pose(t.x, t.y, r[(1, 0)].atan2(r[(0, 0)])),
            tilt: r[(2, 2)].abs().min(1.0).acos(),
        })
    }

    /// A cylinder of the laser frame re-expressed in the virtual laser's: the bearing of its
    /// beam through the rotation onto the plane, its depth the reading's horizontal extent, the
    /// centre `offset` further along that bearing. `None` for a beam that points straight up or
    /// down (nothing of it lies in the plane).
    pub fn cylinder(&self, c: &Cylinder, offset: f64) -> Option<Cylinder> {
        let in_base = self.linear * Vector2::new(c.bearing.cos(), c.bearing.sin());
        let h = in_base.norm();
        if h < 1e-6 {
            return None;
        }
        let v = self.base_from_laser.rotation.inverse() * in_base;
        let bearing = v.y.atan2(v.x);
        let depth = c.depth * h;
        let dist = depth + offset;
        Some(Cylinder {
            beam: c.beam,
            bearing,
            depth,
            cyl_laser: Point::new(dist * bearing.cos(), dist * bearing.sin()),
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

    fn cylinder(bearing: f64, depth: f64) -> Cylinder {
        Cylinder {
            beam: 7.0,
            bearing,
            depth,
            cyl_laser: Point::new((depth + 0.1) * bearing.cos(), (depth + 0.1) * bearing.sin()),
        }
    }

    #[test]
    fn a_level_mount_has_no_projection_and_upside_down_mirrors_the_scan() {
        let level = Isometry3::new(
            nalgebra::Vector3::new(0.1, 0.2, 0.3),
            nalgebra::Vector3::z() * 2.0,
        );
        assert_eq!(Projection::of(&level), None);
        // roll π, then yaw 0.5 (R = Rz Rx): a beam at bearing a points at 0.5 - a in the base
        let upside_down = Isometry3::from_parts(
            nalgebra::Translation3::new(0.1, 0.2, 0.3),
            nalgebra::UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.5),
        );
        let p = Projection::of(&upside_down).unwrap();
        assert!(
            p.tilt.abs() < 1e-7,
            "upside down, the plane is level: {}",
            p.tilt
        );
        assert!((p.base_from_laser.translation.vector - Vector2::new(0.1, 0.2)).norm() < 1e-12);
        let c = p.cylinder(&cylinder(0.3, 2.0), 0.1).unwrap();
        assert!((c.bearing + 0.3).abs() < 1e-12, "{c:?}");
        assert!((c.depth - 2.0).abs() < 1e-12);
        // the centre lands where the 3-D mount puts the beam's point, 2.1 m out
        let base = p.base_from_laser * c.cyl_laser;
        let expected =
            upside_down * nalgebra::Point3::new(2.1 * 0.3f64.cos(), 2.1 * 0.3f64.sin(), 0.0);
        assert!(
            (base - Point::new(expected.x, expected.y)).norm() < 1e-12,
            "{base} {expected}"
        );
    }

    #[test]
    fn a_tilted_mount_foreshortens_the_beams_onto_the_plane() {
        // pitched down by 0.2 rad: a beam straight ahead reaches cos(0.2) of its range in the
        // plane, a beam to the side all of it
        let pitched = Isometry3::from_parts(
            nalgebra::Translation3::identity(),
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.2, 0.0),
        );
        let p = Projection::of(&pitched).unwrap();
        assert!((p.tilt - 0.2).abs() < 1e-12);
        let ahead = p.cylinder(&cylinder(0.0, 3.0), 0.0).unwrap();
        assert!((ahead.depth - 3.0 * 0.2f64.cos()).abs() < 1e-12 && ahead.bearing.abs() < 1e-12);
        let side = p
            .cylinder(&cylinder(std::f64::consts::FRAC_PI_2, 3.0), 0.0)
            .unwrap();
        assert!((side.depth - 3.0).abs() < 1e-12);
        assert!((side.bearing - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn a_chain_exists_since_its_latest_edge_first_came() {
        let mut t = TfTree::new();
        let (i2, i3) = (Pose2::identity(), Isometry3::identity());
        t.insert_3d("base", "mount", i2, i3, 5);
        t.insert_3d("mount", "laser", i2, i3, 9);
        // the same edge again, later (a /tf_static republished): the chain is as old as before
        t.insert_3d("base", "mount", pose(0.1, 0.0, 0.0), i3, 20);
        assert_eq!(t.lookup_both("base", "laser").unwrap().2, 9);
        assert_eq!(t.lookup_both("laser", "mount").unwrap().2, 9);
        assert_eq!(t.lookup_both("base", "mount").unwrap().2, 5);
        // another parent: a new edge
        t.insert_3d("other", "mount", i2, i3, 30);
        assert_eq!(t.lookup_both("other", "laser").unwrap().2, 30);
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
