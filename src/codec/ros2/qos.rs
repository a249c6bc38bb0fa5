//! MCAP channel metadata for ROS 2 channels: the `offered_qos_profiles` YAML that rosbag2
//! (Humble and later) stores per topic, so that `ros2 bag play` republishes with the right QoS.

use std::collections::BTreeMap;

/// The rosbag2 `offered_qos_profiles` YAML for one publisher: reliable, keep_last, with
/// infinite deadline / lifespan / lease and automatic liveliness. `transient_local` selects the
/// latched profile of `/tf_static` (durability transient_local, depth 1); otherwise the default
/// publisher profile (durability volatile, depth 10).
///
/// Enum values are rosbag2's integers: history 1 = keep_last, reliability 1 = reliable,
/// durability 1 = transient_local / 2 = volatile, liveliness 1 = automatic; infinite durations
/// are `{sec: 2147483647, nsec: 4294967295}`. Like rosbag2's emitter, no trailing newline.
pub fn qos_profiles_yaml(transient_local: bool) -> String {
    let (depth, durability) = if transient_local { (1, 1) } else { (10, 2) };
    let infinite = "\n    sec: 2147483647\n    nsec: 4294967295";
    format!(
        "- history: 1\n  depth: {depth}\n  reliability: 1\n  durability: {durability}\n  \
         deadline:{infinite}\n  lifespan:{infinite}\n  liveliness: 1\n  \
         liveliness_lease_duration:{infinite}\n  avoid_ros_namespace_conventions: false"
    )
}

/// Channel metadata for a ROS 2 topic written by posefix (volatile profile).
pub fn ros2_channel_metadata() -> BTreeMap<String, String> {
    ros2_channel_metadata_with(false)
}

/// Channel metadata with the volatile or, for `/tf_static`, the transient-local profile.
pub fn ros2_channel_metadata_with(transient_local: bool) -> BTreeMap<String, String> {
    BTreeMap::from([(
        "offered_qos_profiles".to_string(),
        qos_profiles_yaml(transient_local),
    )])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn volatile_profile_text() {
        let expected = "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false";
        assert_eq!(qos_profiles_yaml(false), expected);
        let meta = ros2_channel_metadata();
        assert_eq!(meta.len(), 1);
        assert_eq!(meta["offered_qos_profiles"], expected);
    }

    #[test]
    fn transient_local_profile() {
        let y = qos_profiles_yaml(true);
        assert!(
            y.contains("  depth: 1\n  reliability: 1\n  durability: 1\n"),
            "{y}"
        );
        assert_eq!(y.lines().count(), qos_profiles_yaml(false).lines().count());
        assert_eq!(ros2_channel_metadata_with(true)["offered_qos_profiles"], y);
    }
}
