"""The ROS 2 message definitions (`ros2msg` text, dependencies after `=` separators) that the
independent writers of tests/python register with `mcap-ros2-support`: LaserScan, Odometry,
PoseStamped, PoseWithCovarianceStamped and TFMessage, as `ros2 bag record` stores them; and
`write`, which writes a log of them."""

from mcap_ros2.writer import Writer as Ros2Writer

SEP = "=" * 80 + "\n"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
QUAT = "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
VEC3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
POSE = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
TWIST = "MSG: geometry_msgs/Twist\nVector3 linear\nVector3 angular\n"
DEFS = {
    "sensor_msgs/msg/LaserScan": (
        "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n"
        "float32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\n"
        "float32[] ranges\nfloat32[] intensities\n" + SEP + HEADER + SEP + TIME
    ),
    "nav_msgs/msg/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
        "geometry_msgs/TwistWithCovariance twist\n" + SEP + HEADER + SEP + TIME + SEP
        + "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n"
        + SEP + POSE + SEP + POINT + SEP + QUAT + SEP
        + "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n"
        + SEP + TWIST + SEP + VEC3
    ),
    "geometry_msgs/msg/PoseStamped": (
        "std_msgs/Header header\nPose pose\n" + SEP + HEADER + SEP + TIME + SEP + POSE + SEP
        + POINT + SEP + QUAT
    ),
    "geometry_msgs/msg/PoseWithCovarianceStamped": (
        "std_msgs/Header header\nPoseWithCovariance pose\n" + SEP + HEADER + SEP + TIME + SEP
        + "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n"
        + SEP + POSE + SEP + POINT + SEP + QUAT
    ),
    "tf2_msgs/msg/TFMessage": (
        "geometry_msgs/TransformStamped[] transforms\n" + SEP
        + "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
        "Transform transform\n" + SEP + HEADER + SEP + TIME + SEP
        + "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n"
        + SEP + VEC3 + SEP + QUAT
    ),
}


def write(out, messages, landmarks_json, t0, **writer_options):
    """Writes `messages` ((log_time, order, topic, schema name, message dict), sorted) to the
    file `out` with the map as the attachment landmarks.json at `t0`, each topic's messages
    numbered from 1."""
    with open(out, "wb") as f:
        w = Ros2Writer(f, **writer_options)
        schemas = {name: w.register_msgdef(name, text) for name, text in DEFS.items()}
        w.add_attachment(t0, t0, "landmarks.json", "application/json", landmarks_json.encode())
        seq = {}
        for log_time, _, topic, schema, msg in messages:
            seq[topic] = seq.get(topic, 0) + 1
            w.write_message(topic, schemas[schema], msg, log_time, log_time, seq[topic])
        w.finish()
