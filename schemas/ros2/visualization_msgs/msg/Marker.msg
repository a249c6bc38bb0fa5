# One shape for RViz and Foxglove's 3D panel (the Humble definition of visualization_msgs/Marker).

# Shapes (field type)
int32 ARROW=0
int32 CUBE=1
int32 SPHERE=2
int32 CYLINDER=3
int32 LINE_STRIP=4
int32 LINE_LIST=5
int32 CUBE_LIST=6
int32 SPHERE_LIST=7
int32 POINTS=8
int32 TEXT_VIEW_FACING=9
int32 MESH_RESOURCE=10
int32 TRIANGLE_LIST=11

# Actions (field action)
int32 ADD=0
int32 MODIFY=0
int32 DELETE=2
int32 DELETEALL=3

# Stamp and frame of the pose.
std_msgs/Header header
# Namespace; with id it names the marker for later changes.
string ns
# Id within the namespace.
int32 id
# One of the shapes above.
int32 type
# One of the actions above.
int32 action
# Pose in the header's frame.
geometry_msgs/Pose pose
# Size along each axis (1, 1, 1: one metre).
geometry_msgs/Vector3 scale
# Colour, each component from 0 to 1.
std_msgs/ColorRGBA color
# Time until the marker disappears; 0 keeps it until it is replaced or deleted.
builtin_interfaces/Duration lifetime
# Whether the marker follows its frame when that frame moves.
bool frame_locked

# Points of the list shapes (LINE_STRIP, LINE_LIST, CUBE_LIST, SPHERE_LIST, POINTS, TRIANGLE_LIST).
geometry_msgs/Point[] points
# Per-point colours: none, or one for each point.
std_msgs/ColorRGBA[] colors

# Text of TEXT_VIEW_FACING markers.
string text

# Mesh of MESH_RESOURCE markers.
string mesh_resource
bool mesh_use_embedded_materials
