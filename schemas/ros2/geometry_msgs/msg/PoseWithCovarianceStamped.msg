# Stamped pose with covariance.
std_msgs/Header header
PoseWithCovariance pose
