#!/usr/bin/env python3
"""Peer for the body forward pass: PyPI body-models' own NumPy SMPL-X (body_models.smplx.numpy).

Input: a JSON file
  {
    "model": "PATH.npz",                      # an SMPL-X-layout file, or instead
    "make_synthetic": {"path": P, "V": 800, "seed": 1,      # first write a random
                       "without_posedirs_path": Q},         #   SMPL-X-layout file at P (the model)
                                                            #   and, if given, a copy without
                                                            #   posedirs at Q
    "pad": false,                             # optional: load a padded temporary copy of the
                                              #   model (see padded_copy), for files such as
                                              #   assets/open_body.npz that lack keys body-models
                                              #   requires
    "sets": [{"betas": [10], "expression": [E] (optional), "global_orient": [3],
              "body_pose": [21][3], "jaw_pose": [3], "leye_pose": [3], "reye_pose": [3],
              "hand_pose": [30][3] (left hand first), "transl": [3]}, ...]
  }
Output on stdout: one JSON object
  {"num_vertices": V, "sets": [{"vertices": [V][3], "joints": [55][3]}, ...]}
where vertices = SMPLX.forward_vertices(...) and joints = SMPLX.forward_skeleton(...)[:, :3, 3],
with pelvis_rotation = global_orient, head_pose = (jaw, left eye, right eye), hand_pose = left
then right, global_translation = transl, flat_hand_mean=True. Inputs are float64, so body-models
computes in float64 (its assets are float32, as in the file).

Usage: body_models_forward.py REQUEST.json
"""

import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from body_models.smplx.numpy import SMPLX

# SMPL-X's kinematic tree (DESIGN 5.5) and joint names.
PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15,
           20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38, 21, 40, 41, 21, 43, 44, 21,
           46, 47, 21, 49, 50, 21, 52, 53]  # fmt: skip
JOINT_NAMES = [
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
    "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist", "jaw", "left_eye_smplhf", "right_eye_smplhf",
] + [f"{side}_{finger}{k}" for side in ("left", "right")
     for finger in ("index", "middle", "pinky", "ring", "thumb") for k in (1, 2, 3)]  # fmt: skip
NUM_JOINTS = 55
NUM_POSE_FEATURES = (NUM_JOINTS - 1) * 9


def joint2num() -> np.ndarray:
    """SMPL-X's `joint2num` key: a name -> index dict, stored as a pickled 0-d object array."""
    return np.array({name: i for i, name in enumerate(JOINT_NAMES)}, dtype=object)


def make_synthetic(path: Path, num_vertices: int, seed: int) -> dict:
    """A random but sane SMPL-X-layout file (float32, kintree uint32 with 2^32-1 at the root).

    Vertices scatter around a random skeleton on SMPL-X's tree; each vertex is skinned to its
    home joint, that joint's parent and up to two random joints (rows normalised); each joint
    regresses from its home vertex and three random vertices (rows normalised); 300 shape and 100
    expression directions; non-zero pose correctives.
    """
    rng = np.random.default_rng(seed)
    v = max(num_vertices, NUM_JOINTS)
    joints = np.zeros((NUM_JOINTS, 3))
    for j in range(1, NUM_JOINTS):
        joints[j] = joints[PARENTS[j]] + rng.uniform([-0.2, -0.2, -0.05], [0.2, 0.2, 0.05])
    joints[:, 1] += 1.0  # pelvis about 1 m up, as a standing body
    home = np.concatenate([np.arange(NUM_JOINTS), rng.integers(0, NUM_JOINTS, v - NUM_JOINTS)])
    v_template = joints[home] + rng.uniform(-0.05, 0.05, (v, 3))
    weights = np.zeros((v, NUM_JOINTS))
    for i in range(v):
        influences = [home[i]]
        if PARENTS[home[i]] >= 0:
            influences.append(PARENTS[home[i]])
        influences += list(rng.integers(0, NUM_JOINTS, rng.integers(0, 3)))
        for j in influences:
            weights[i, j] += rng.uniform(0.1, 1.0)
    weights /= weights.sum(1, keepdims=True)
    j_regressor = np.zeros((NUM_JOINTS, v))
    for j in range(NUM_JOINTS):
        for m in [j, *rng.integers(0, v, 3)]:
            j_regressor[j, m] += rng.uniform(0.1, 1.0)
    j_regressor /= j_regressor.sum(1, keepdims=True)
    shapedirs = rng.uniform(-0.01, 0.01, (v, 3, 400))
    posedirs = rng.uniform(-2e-3, 2e-3, (v, 3, NUM_POSE_FEATURES))
    faces = np.stack([rng.choice(v, 3, replace=False) for _ in range(2 * v)])
    kintree = np.stack([np.array(PARENTS, np.int64), np.arange(NUM_JOINTS)])
    kintree = np.where(kintree < 0, 2**32 - 1, kintree).astype(np.uint32)
    arrays = {
        "v_template": v_template.astype(np.float32),
        "f": faces.astype(np.uint32),
        "weights": weights.astype(np.float32),
        "J_regressor": j_regressor.astype(np.float32),
        "kintree_table": kintree,
        "shapedirs": shapedirs.astype(np.float32),
        "posedirs": posedirs.astype(np.float32),
        "hands_meanl": rng.uniform(-0.3, 0.3, 45).astype(np.float32),  # unused: flat hands
        "hands_meanr": rng.uniform(-0.3, 0.3, 45).astype(np.float32),
        "joint2num": joint2num(),
    }
    np.savez(path, **arrays)
    return arrays


def padded_copy(src: Path, dst: Path) -> Path:
    """A copy of `src` with what body-models requires and the file may lack: shapedirs padded
    with zero columns to 400 (300 shape + 100 expression), zero posedirs, zero hand means,
    joint2num. The added values are all zeros, so the model it describes is unchanged."""
    with np.load(src, allow_pickle=False) as data:
        m = {k: data[k] for k in data.files}
    v, _, s = m["shapedirs"].shape
    if s > 300:
        raise SystemExit(f"{src}: padding a file with expression columns ({s}) is not supported")
    m["shapedirs"] = np.concatenate(
        [m["shapedirs"], np.zeros((v, 3, 400 - s), m["shapedirs"].dtype)], axis=2
    )
    m.setdefault("posedirs", np.zeros((v, 3, NUM_POSE_FEATURES), np.float32))
    m.setdefault("hands_meanl", np.zeros(45, np.float32))
    m.setdefault("hands_meanr", np.zeros(45, np.float32))
    m.setdefault("joint2num", joint2num())
    np.savez(dst, **m)
    return dst


def vec(x, n: int) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64).reshape(-1)
    if a.size != n:
        raise SystemExit(f"expected {n} values, got {a.size}")
    return a


def run(model: SMPLX, s: dict) -> dict:
    expression = s.get("expression") or [0.0]  # body-models requires E >= 1
    kw = dict(
        body_pose=vec(s["body_pose"], 63).reshape(1, 21, 3),
        head_pose=np.stack(
            [vec(s["jaw_pose"], 3), vec(s["leye_pose"], 3), vec(s["reye_pose"], 3)]
        )[None],
        hand_pose=vec(s["hand_pose"], 90).reshape(1, 30, 3),
        pelvis_rotation=vec(s["global_orient"], 3)[None],
        shape=np.asarray(s["betas"], np.float64)[None],
        expression=np.asarray(expression, np.float64)[None],
        global_translation=vec(s["transl"], 3)[None],
    )
    vertices = np.asarray(model.forward_vertices(**kw))[0]
    joints = np.asarray(model.forward_skeleton(**kw))[0, :, :3, 3]
    if vertices.dtype != np.float64 or joints.dtype != np.float64:
        raise SystemExit(f"body-models computed in {vertices.dtype}/{joints.dtype}, not float64")
    return {"vertices": vertices.tolist(), "joints": joints.tolist()}


def main() -> int:
    if len(sys.argv) != 2:
        print("usage: body_models_forward.py REQUEST.json", file=sys.stderr)
        return 2
    with open(sys.argv[1], encoding="utf-8") as f:
        req = json.load(f)
    if "make_synthetic" in req:
        syn = req["make_synthetic"]
        model_path = Path(syn["path"])
        arrays = make_synthetic(model_path, int(syn["V"]), int(syn["seed"]))
        if syn.get("without_posedirs_path"):
            rest = {k: a for k, a in arrays.items() if k != "posedirs"}
            np.savez(syn["without_posedirs_path"], **rest)
    else:
        model_path = Path(req["model"])
    with tempfile.TemporaryDirectory() as tmp:
        load_path = model_path
        if req.get("pad"):
            load_path = padded_copy(model_path, Path(tmp) / "padded.npz")
        model = SMPLX(model_path=load_path, flat_hand_mean=True)
        if model.joint_names != JOINT_NAMES:
            raise SystemExit(f"unexpected joint names {model.joint_names}")
        sets = [run(model, s) for s in req["sets"]]
    out = {"num_vertices": len(sets[0]["vertices"]) if sets else 0, "sets": sets}
    # json.dumps writes floats with repr(): shortest round-trip form, no precision lost.
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
