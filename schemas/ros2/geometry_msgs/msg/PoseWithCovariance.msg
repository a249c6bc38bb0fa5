# Pose with its 6x6 row-major covariance (x, y, z, roll, pitch, yaw).
Pose pose
float64[36] covariance
