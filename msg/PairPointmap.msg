# A DUSt3R-style pointmap pair for the directed camera pair (i, j) at one timestamp: both views'
# 3D points expressed in camera i's optical frame (x right, y down, z forward), at an unknown
# common scale, at network resolution. Topic: /<camera_i>/pointmaps (pointmaps are rare: every
# few seconds or once at start-up).

# stamp: the exposure time of the two images. frame_id: camera i's optical frame.
std_msgs/Header header

# The two cameras (as in HumanObservations.camera_id); camera_i != camera_j.
string camera_i
string camera_j

# Pointmap (network) resolution in pixels, e.g. 512 x 288; the same for both views.
uint32 width
uint32 height

# (sx, sy, ox, oy): maps an image pixel (u, v) of either camera to this pointmap's pixel frame:
# u' = sx * u - ox, v' = sy * v - oy (scale unitless, offsets in pointmap pixels).
float32[4] crop

# height x width x 3 row-major (x, y, z): view i's points in camera i's frame, up to scale.
float32[] pts_i

# height x width x 3 row-major (x, y, z): view j's points in camera i's frame, same scale.
float32[] pts_j

# height x width row-major confidences of views i and j (DUSt3R confidences, >= 1).
float32[] conf_i
float32[] conf_j
