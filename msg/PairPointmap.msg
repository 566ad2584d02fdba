# A DUSt3R-style pointmap pair for the directed camera pair (i, j) at one timestamp: both views'
# 3D points expressed in camera i's optical frame (x right, y down, z forward), at an unknown
# common scale, at network resolution. Topic: /<camera_i>/pointmaps (pointmaps are rare: every
# few seconds or once at start-up).

# stamp: the exposure time of the two images. frame_id: camera i's optical frame.
std_msgs/Header header

# The two cameras (as in HumanObservations.camera_id); camera_i != camera_j.
string camera_i
string camera_j

# Pointmap (network) resolution in pixels, e.g. 512 x 288; the same for both views. Each side
# 1..8192. A pts_i whose rows fit the other order (width and height swapped) is refused.
uint32 width
uint32 height

# (sx, sy, ox, oy): maps an image pixel (u, v) of either camera to this pointmap's pixel frame:
# u' = sx * u - ox, v' = sy * v - oy (scale unitless, offsets in pointmap pixels).
# sx, sy in [0.001, 1000]; ox, oy in [-1e6, 1e6]; otherwise the message is refused.
float32[4] crop

# height x width x 3 row-major (x, y, z): view i's points in camera i's frame, up to scale.
# Each coordinate finite and within [-1e6, 1e6]; a pixel that is not gets weight 0 (repaired).
float32[] pts_i

# height x width x 3 row-major (x, y, z): view j's points in camera i's frame, same scale.
float32[] pts_j

# height x width row-major confidences of views i and j (DUSt3R confidences, >= 1): below 1
# raised to 1, above 1e4 lowered to 1e4, not finite: the pixel gets weight 0 (all repaired).
float32[] conf_i
float32[] conf_j
