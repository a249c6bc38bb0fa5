# Rigid transform between two frames.
Vector3 translation
Quaternion rotation
