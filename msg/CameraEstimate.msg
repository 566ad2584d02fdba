# One camera's estimated pose and intrinsics; part of hsfm_msgs/RigEstimate.

# Camera identifier (as in HumanObservations.camera_id).
string camera_id

# Camera-to-world pose: position of the camera's optical centre in the world frame, metres, and
# the rotation from the camera's optical frame (x right, y down, z forward) to the world frame.
geometry_msgs/Pose camera_to_world

# Pinhole intrinsics in pixels of the full camera image (width x height below): focal lengths
# and principal point.
float64 fx
float64 fy
float64 cx
float64 cy

# Size of the camera image the intrinsics refer to, pixels.
uint32 width
uint32 height
