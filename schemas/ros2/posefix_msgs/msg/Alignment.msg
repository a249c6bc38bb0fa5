# Per-scan result of posefix's landmark alignment.
uint8 STATUS_CORRECTED=0
uint8 STATUS_TOO_FEW_PAIRS=1
uint8 STATUS_DEGENERATE=2
std_msgs/Header header
uint8 status
uint32 detections
uint32 pairs
bool has_transform
float64 scale
float64 cos
float64 sin
float64 tx
float64 ty
float64 residual_rms
