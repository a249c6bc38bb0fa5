# Velocity with its 6x6 row-major covariance.
Twist twist
float64[36] covariance
