# The estimated camera rig at one timestamp, with the solve's statistics. Topic: /hsfm/rig.

# stamp: the input exposure time this solution belongs to. frame_id: the world frame (the
# node's world_frame parameter, default hsfm_world).
std_msgs/Header header

# One entry per camera that has an estimate.
CameraEstimate[] cameras

# Scene scale alpha (unitless): metres per unit of the pointmaps' common frame; it multiplies
# the pair pointmaps and the up-to-scale camera translations to give metres.
float64 scale

# Solver mode that produced this estimate: "fast" or "reference".
string mode

# True when this timestamp ran the cold-start world initialisation (no warm start).
bool cold_start

# True when pointmaps took part in this solve (full joint problem); false for a keypoints-only
# timestamp solved with the scene and cameras of the last full solve.
bool used_pointmaps

# Solver iterations run in this solve.
uint32 iterations

# Wall-clock time of this solve, seconds.
float64 solve_time_s

# Final objective values (unitless, as defined in the design: L_Humans, L_Places and their
# weighted total).
float64 loss_humans
float64 loss_places
float64 loss_total
