# One person detected in one camera image: box, 2D keypoints and an optional HMR-style body
# initialisation. Part of hsfm_msgs/HumanObservations, which carries the camera and the stamp.
#
# Image pixels: the full camera image of the enclosing HumanObservations (width x height), origin
# at the top-left corner of the top-left pixel, u to the right, v down; the centre of the
# top-left pixel is (0.5, 0.5).

# Values of keypoint_format.
# COCO-WholeBody: 133 keypoints (17 body, 6 feet, 68 face, 21 left hand, 21 right hand).
string KEYPOINT_FORMAT_COCO_WHOLEBODY_133=coco_wholebody_133
# COCO: the 17 body keypoints only.
string KEYPOINT_FORMAT_COCO_17=coco_17

# Identity of this person across cameras and timestamps (re-identification is upstream's job).
uint32 person_id

# Bounding box (x1, y1, x2, y2), image pixels; x1 <= x2, y1 <= y2, finite, each corner at most
# 10 image sizes outside the image (u in [-10 width, 11 width], v likewise). Otherwise the
# person is dropped (counted as repaired on /diagnostics).
float32[4] bbox

# Detection score in [0, 1] (e.g. the mean confidence of the 23 body and foot keypoints).
# Outside [0, 1] it is clamped (repaired); a non-finite score drops the person.
float32 score

# Keypoint layout of `keypoints`: one of the KEYPOINT_FORMAT_* values above.
string keypoint_format

# K x 3 row-major (u, v, confidence): u, v in image pixels, confidence in [0, 1] (0 = not
# detected). K = 133 for coco_wholebody_133, 17 for coco_17. Must be finite. A keypoint that is
# not finite, has a confidence outside [0, 1], or (confidence > 0) lies more than 10 image
# sizes outside the image gets confidence 0 (repaired).
float32[] keypoints

# True when the fields below carry an HMR-style SMPL-X body initialisation; when false they are
# ignored (global_orient all zero, the arrays empty).
bool has_body_init

# Pelvis orientation in the camera's optical frame (x right, y down, z forward), axis-angle
# (rotation vector), radians; norm at most 4 pi (two turns). Any body-initialisation field out
# of its range (or not finite, or of the wrong length) drops the body initialisation
# (repaired: the person is kept, initialised from the keypoints).
float32[3] global_orient

# 21 x 3 row-major axis-angle (radians) of the SMPL-X body joints 1..21, each relative to its
# parent joint; each joint's norm at most 4 pi.
float32[] body_pose

# 30 x 3 row-major axis-angle (radians) of the finger joints, left hand (15 joints) then right
# hand (15 joints), relative to the flat hand; empty when the regressor gives no hands. Each
# joint's norm at most 4 pi.
float32[] hand_pose

# SMPL-X shape coefficients (usually 10; unitless, in standard deviations of the shape space):
# 1 to 300 of them, each in [-10, 10].
float32[] betas
