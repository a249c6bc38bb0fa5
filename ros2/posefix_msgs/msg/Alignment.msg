# Per-scan result of posefix's landmark alignment.
# status: what became of the scan.
# Landmarks were paired and the pose corrected with them.
uint8 STATUS_CORRECTED=0
# The lecture's method: fewer than two pairs; the pose is the prediction.
uint8 STATUS_TOO_FEW_PAIRS=1
# The lecture's method: the pairs did not determine a transform; the pose is the prediction.
uint8 STATUS_DEGENERATE=2
# The robust method: no usable landmark; the pose is the odometry's prediction.
uint8 STATUS_PREDICTED=3
# The robust method: the track is lost; the pose is dead reckoning, its covariance says how little is known.
uint8 STATUS_LOST=4
# The robust method: tracking (re)started at this scan from a consensus or a global search.
uint8 STATUS_RELOCALIZED=5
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
# Pairs used in the estimate (the pairs above; 0 in logs of a posefix before these fields).
uint32 inliers
# Detections near a landmark whose pairing was rejected as inconsistent (0 for the lecture's method).
uint32 outliers
# Per detection, in the order of /posefix/detections, the landmark it was paired with: its index in
# the map as /posefix/landmarks draws it (the CYLINDER marker with that id), -1 where it was not
# paired (empty in logs of a posefix before this field).
int32[] landmarks
