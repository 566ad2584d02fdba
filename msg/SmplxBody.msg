# One reconstructed person as an SMPL-X body in the world frame of the enclosing
# hsfm_msgs/SmplxBodies (metres, radians). Expression, jaw and eyes are zero; hands are not PCA
# (flat hand mean).

# Identity across timestamps (the person_id of the input PersonObservation messages).
uint32 person_id

# SMPL-X shape coefficients (usually 10; unitless).
float32[] betas

# Pelvis orientation in the world frame, axis-angle (rotation vector), radians.
float32[3] global_orient

# 21 x 3 row-major axis-angle (radians) of the SMPL-X body joints 1..21, relative to their parents.
float32[] body_pose

# 30 x 3 row-major axis-angle (radians) of the finger joints, left hand then right hand; may be
# empty.
float32[] hand_pose

# Root translation of the SMPL-X model in the world frame, metres (SMPL-X `transl`: the pelvis
# is at J_0(betas) + transl with zero pose).
float32[3] transl

# J x 3 row-major joint positions in the world frame, metres (the model's joints after posing;
# J = 55 for SMPL-X).
float32[] joints

# Standing height of the body with these betas, metres.
float32 height_m
