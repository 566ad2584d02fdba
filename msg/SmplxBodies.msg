# All people reconstructed at one timestamp. Topic: /hsfm/bodies.

# stamp: the input exposure time this solution belongs to. frame_id: the world frame (the
# node's world_frame parameter, default hsfm_world).
std_msgs/Header header

# Body model the parameters refer to, e.g. "smplx_neutral" or "hsfm_open_body".
string model

# One entry per person.
SmplxBody[] bodies
