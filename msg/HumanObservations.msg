# Everything one camera's 2D human detector saw at one exposure: one message per camera image.
# Topic: /<camera>/keypoints.

# stamp: the image's exposure time (the rig's synchronised trigger time), used to group the
# cameras of one timestamp. frame_id: the camera's optical frame (x right, y down, z forward).
std_msgs/Header header

# Camera identifier; the same string names this camera in PairPointmap and RigEstimate. Not
# empty. (Every string of an input message must be valid CDR: UTF-8, its only NUL the
# terminator; a message with a string whose length is wrong is refused as undecodable.)
string camera_id

# Size of the camera image the keypoints and boxes refer to, pixels; both > 0 (else the
# message is refused).
uint32 width
uint32 height

# The people detected in this image (may be empty).
PersonObservation[] people
