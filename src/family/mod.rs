//! Message families: how the values of [`crate::model`] are found in, decoded from and encoded
//! into the channels of one family of robot logs. ROS 2 (`cdr` + `ros2msg`) is the first.

pub mod ros2;

/// The message types posefix reads or writes, by meaning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MessageKind {
    LaserScan,
    Odometry,
    JointState,
    PoseWithCovarianceStamped,
    PointStamped,
    PoseStamped,
    TfMessage,
}
