//! ROS 2 message codec: owns the embedded `.msg` definitions (`schemas/ros2/`), the `ros2msg`
//! full-text definitions written to MCAP Schema records, the CDR encoder and bounded decoder,
//! the message structs, and the QoS channel metadata rosbag2 expects.
//!
//! ```text
//! schema  definitions, type names, standard-definition checks
//! cdr     CdrWriter / CdrReader, Encode / Decode, DecodeError
//! msgs    Time, Header, LaserScan, Odometry, TfMessage, Alignment, ... (trait Message)
//! qos     offered_qos_profiles YAML for channel metadata
//! ```

mod cdr;
mod msgs;
mod qos;
mod schema;
mod viz;

pub use cdr::{
    CdrReader, CdrWriter, Decode, DecodeError, DecodeErrorKind, Encode, CDR_BE_HEADER,
    CDR_LE_HEADER,
};
pub use msgs::{
    Alignment, Header, JointState, LaserScan, Message, Odometry, Point, PointStamped, Pose,
    PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, TfMessage, Time,
    Transform, TransformStamped, Twist, TwistWithCovariance, Vector3,
};
pub use qos::{qos_profiles_yaml, ros2_channel_metadata, ros2_channel_metadata_with};
pub use schema::{
    check_standard, check_standard_or_older, definition, fields_of_root, known_types, msg_text,
    normalize_type_name, ALIGNMENT, ALIGNMENT_FIELDS_BEFORE_COUNTS,
    ALIGNMENT_FIELDS_BEFORE_LANDMARKS, ALIGNMENT_OLDER_FIELDS, HEADER, JOINT_STATE, LASER_SCAN,
    MESSAGE_ENCODING, ODOMETRY, POINT, POINT_STAMPED, POSE, POSE_STAMPED, POSE_WITH_COVARIANCE,
    POSE_WITH_COVARIANCE_STAMPED, QUATERNION, SCHEMA_ENCODING, TF_MESSAGE, TIME, TRANSFORM,
    TRANSFORM_STAMPED, TWIST, TWIST_WITH_COVARIANCE, VECTOR3,
};
pub use schema::{COLOR_RGBA, DURATION, MARKER, MARKER_ARRAY};
pub use viz::*;
