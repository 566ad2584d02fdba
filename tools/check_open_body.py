#!/usr/bin/env python3
"""Check ``assets/open_body.npz`` with a plain NumPy SMPL-X forward pass and draw it.

* SMPL-X linear blend skinning (Rodrigues, kinematic chain with J = J_regressor @ v_shaped,
  global transforms, LBS with ``weights``; no pose correctives, flat hand mean).
* Pose checks (printed): a rotation of -pi/2 about z of left_shoulder (joint 16) must bring the
  left arm down to the side, as in SMPL-X; elbows and knees bend the right way.
* Peer check: if PyPI ``body-models`` is installed, its NumPy SMPL-X class runs on a padded copy
  of the file (see ``padded_for_body_models``) and must agree with this forward pass.
* Writes ``docs/open_body.png``: rest pose and a random plausible pose, front and side views,
  with the 23 COCO-WholeBody body+foot keypoints.

    python tools/check_open_body.py [--model assets/open_body.npz] [--png docs/open_body.png]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
# COCO-WholeBody body (0-16) and foot (17-22) keypoints <- SMPL-X joints (55+ = vertex joints)
COCO23 = [55, 57, 56, 59, 58, 16, 17, 18, 19, 20, 21, 1, 2, 4, 5, 7, 8, 60, 61, 62, 63, 64, 65]
COCO_LIMBS = [(15, 13), (13, 11), (16, 14), (14, 12), (11, 12), (5, 11), (6, 12), (5, 6), (5, 7),
              (6, 8), (7, 9), (8, 10), (1, 2), (0, 1), (0, 2), (1, 3), (2, 4), (15, 17), (15, 18),
              (15, 19), (16, 20), (16, 21), (16, 22)]  # fmt: skip


def rodrigues(r: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (..., 3, 3) rotation matrices."""
    theta = np.linalg.norm(r, axis=-1, keepdims=True)
    k = r / np.where(theta < 1e-12, 1.0, theta)
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    zero = np.zeros_like(kx)
    K = np.stack([zero, -kz, ky, kz, zero, -kx, -ky, kx, zero], -1).reshape(*r.shape[:-1], 3, 3)
    s, c = np.sin(theta)[..., None], np.cos(theta)[..., None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def forward(model, betas=None, global_orient=None, body_pose=None, hand_pose=None, jaw_pose=None,
            eye_pose=None, transl=None):
    """SMPL-X forward pass. body_pose (21,3), hand_pose (30,3) left then right, eye_pose (2,3).

    Returns (vertices (V,3), joints (55 + 21, 3)): the 55 skeleton joints then the vertex joints.
    """
    v_template = model["v_template"].astype(np.float64)
    shapedirs = model["shapedirs"].astype(np.float64)
    parents = model["kintree_table"][0].astype(np.int64)
    betas = np.zeros(10) if betas is None else np.asarray(betas, np.float64)
    pose = np.zeros((55, 3))
    if global_orient is not None:
        pose[0] = global_orient
    if body_pose is not None:
        pose[1:22] = body_pose
    if jaw_pose is not None:
        pose[22] = jaw_pose
    if eye_pose is not None:
        pose[23:25] = eye_pose
    if hand_pose is not None:
        pose[25:55] = hand_pose
    v_shaped = v_template + shapedirs[:, :, : len(betas)] @ betas
    J = model["J_regressor"].astype(np.float64) @ v_shaped
    R = rodrigues(pose)
    G = np.zeros((55, 4, 4))
    for i in range(55):
        local = np.eye(4)
        local[:3, :3] = R[i]
        local[:3, 3] = J[i] - (J[parents[i]] if parents[i] >= 0 else 0.0)
        G[i] = local if parents[i] < 0 else G[parents[i]] @ local
    A = G.copy()
    A[:, :3, 3] -= np.einsum("jab,jb->ja", G[:, :3, :3], J)  # bind-relative transforms
    T = np.einsum("vj,jab->vab", model["weights"].astype(np.float64), A)
    verts = np.einsum("vab,vb->va", T[:, :3, :3], v_shaped) + T[:, :3, 3]
    joints = np.concatenate([G[:, :3, 3], verts[model["hsfm_vertex_joint_ids"]]])
    if transl is not None:
        verts, joints = verts + transl, joints + transl
    return verts, joints


def padded_for_body_models(model, path: Path) -> Path:
    """Write a copy of the model with the extra keys body_models.smplx needs to load it."""
    m = {k: model[k] for k in model.files}
    v, _, s = m["shapedirs"].shape
    m["shapedirs"] = np.concatenate([m["shapedirs"], np.zeros((v, 3, 400 - s), np.float32)], 2)
    m["posedirs"] = np.zeros((v, 3, 486), np.float32)
    m["hands_meanl"] = np.zeros(45, np.float32)
    m["hands_meanr"] = np.zeros(45, np.float32)
    names = ["pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
             "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
             "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
             "left_wrist", "right_wrist", "jaw", "left_eye_smplhf", "right_eye_smplhf"] + [
        f"{side}_{f}{k}" for side in ("left", "right")
        for f in ("index", "middle", "pinky", "ring", "thumb") for k in (1, 2, 3)]  # fmt: skip
    m["joint2num"] = np.array({n: i for i, n in enumerate(names)}, dtype=object)
    np.savez(path, **m)
    return path


def peer_check(model, model_path: Path, cases):
    try:
        from body_models.smplx.numpy import SMPLX
    except ImportError:
        print("peer check skipped: body-models is not installed")
        return
    with tempfile.TemporaryDirectory() as tmp:
        bm = SMPLX(model_path=padded_for_body_models(model, Path(tmp) / "open_body_padded.npz"),
                   flat_hand_mean=True)
        worst_v = worst_j = 0.0
        for c in cases:
            v_ours, j_ours = forward(model, **c)
            kw = dict(
                body_pose=c["body_pose"][None].astype(np.float32),
                head_pose=np.zeros((1, 3, 3), np.float32),
                hand_pose=np.zeros((1, 30, 3), np.float32),
                pelvis_rotation=c["global_orient"][None].astype(np.float32),
                shape=c["betas"][None].astype(np.float32),
                expression=np.zeros((1, 10), np.float32),
                global_translation=c["transl"][None].astype(np.float32),
            )
            v_bm = bm.forward_vertices(**kw)[0]
            j_bm = bm.forward_skeleton(**kw)[0][:, :3, 3]
            worst_v = max(worst_v, np.abs(v_bm - v_ours).max())
            worst_j = max(worst_j, np.abs(j_bm - j_ours[:55]).max())
        print(f"peer check vs body_models.smplx.numpy.SMPLX ({len(cases)} poses): max |dv| {worst_v * 1000:.3f} mm, "
              f"max |dJ| {worst_j * 1000:.3f} mm")
        assert worst_v < 1e-4 and worst_j < 1e-4


# --------------------------------------------------------------------------------------------
# drawing
# --------------------------------------------------------------------------------------------


def draw(ax, verts, faces, joints, view, title):
    from matplotlib.collections import LineCollection, PolyCollection

    if view == "front":  # camera on +z looking at -z: screen right = +x (the body's left)
        P, depth, vd = verts[:, [0, 1]], verts[:, 2], np.array([0.0, 0.0, 1.0])
        K = joints[:, [0, 1]]
    else:  # side: camera on +x (the body's left side) looking at -x: screen right = -z
        P, depth, vd = np.stack([-verts[:, 2], verts[:, 1]], 1), verts[:, 0], np.array([1.0, 0.0, 0.0])
        K = np.stack([-joints[:, 2], joints[:, 1]], 1)
    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    vis = np.nonzero(n @ vd > 0)[0]
    vis = vis[np.argsort(depth[faces[vis]].mean(1))]
    light = np.array([0.35, 0.5, 0.0]) + vd
    shade = np.clip(n[vis] @ (light / np.linalg.norm(light)), 0, 1)
    ax.add_collection(PolyCollection(P[faces[vis]], facecolors=np.repeat(0.2 + 0.7 * shade[:, None], 3, 1),
                                     edgecolors="none", antialiased=False))
    ax.add_collection(LineCollection(K[COCO_LIMBS], colors="tab:orange", linewidths=0.8))
    left = np.array([i for i in range(23) if i in (1, 3, 5, 7, 9, 11, 13, 15, 17, 18, 19)])
    right = np.array([i for i in range(23) if i not in left and i != 0])
    ax.scatter(*K[left].T, s=7, c="tab:blue", zorder=3)
    ax.scatter(*K[right].T, s=7, c="tab:red", zorder=3)
    ax.scatter(*K[[0]].T, s=7, c="tab:green", zorder=3)
    lo, hi = P.min(0), P.max(0)
    c, r = (lo + hi) / 2, (hi - lo).max() / 2 + 0.05
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=8)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", type=Path, default=REPO / "assets" / "open_body.npz")
    ap.add_argument("--png", type=Path, default=REPO / "docs" / "open_body.png")
    args = ap.parse_args()
    model = np.load(args.model)
    faces = model["f"]
    nb = model["shapedirs"].shape[2]
    print(f"{args.model}: V={len(model['v_template'])} F={len(faces)} betas={nb}")

    # rest pose reproduces the template; joints are the regressed ones
    v0, j0 = forward(model)
    assert np.allclose(v0, model["v_template"], atol=1e-6)
    assert np.allclose(j0[:55], model["J_regressor"] @ model["v_template"].astype(np.float64), atol=1e-6)

    # SMPL-X conventions: left_shoulder (16) -pi/2 about z: left arm down along the body
    bp = np.zeros((21, 3))
    bp[15] = [0, 0, -np.pi / 2]
    _, j = forward(model, body_pose=bp)
    lw, ls = j[20], j[16]
    print(f"left_shoulder -pi/2 about z: left wrist - shoulder = {np.round(lw - ls, 3)} (expect -y)")
    assert lw[1] < ls[1] - 0.4 and abs(lw[0] - ls[0]) < 0.1
    bp = np.zeros((21, 3))
    bp[16] = [0, 0, np.pi / 2]  # right_shoulder +pi/2 about z: right arm down
    _, j = forward(model, body_pose=bp)
    assert j[21][1] < j[17][1] - 0.4
    bp = np.zeros((21, 3))
    bp[17] = [0, -np.pi / 2, 0]  # left elbow -pi/2 about y: forearm points forward (+z)
    bp[3] = [np.pi / 2, 0, 0]  # left knee +pi/2 about x: shin points backward (-z)
    _, j = forward(model, body_pose=bp)
    print(f"left elbow -pi/2 about y: wrist - elbow = {np.round(j[20] - j[18], 3)} (expect +z); "
          f"left knee +pi/2 about x: ankle - knee = {np.round(j[7] - j[4], 3)} (expect -z)")
    assert j[20][2] - j[18][2] > 0.15 and j[7][2] - j[4][2] < -0.3

    # heights over the shape range
    for b0 in (-2, -1, 0, 1, 2):
        b = np.zeros(10)
        b[0] = b0
        v, _ = forward(model, betas=b)
        print(f"betas[0]={b0:+d}: height {v[:, 1].max() - v[:, 1].min():.3f} m")

    # a random plausible pose
    rng = np.random.default_rng(7)
    bp = np.zeros((21, 3))
    for i in (0, 1, 2, 5, 8, 11, 12, 14, 15, 16):  # hips, spine1-3, neck, collar, head, shoulders
        bp[i] = rng.normal(0.0, 0.3, 3) * (0.5 if i in (2, 5, 8, 11, 14) else 1.0)
    bp[15] += [0, 0, -1.0]  # left arm lowered
    bp[16] += [0, 0.3, 1.2]  # right arm lowered, a bit forward
    bp[17] = [0, -1.4, 0]  # left elbow bent
    bp[18] = [0, 0.6, 0]  # right elbow a bit bent
    bp[3] = [1.2, 0, 0]  # left knee bent
    bp[0] += [-0.6, 0, 0]  # left hip flexed
    betas = rng.normal(0, 1, 10)
    go = np.array([0.0, 0.4, 0.0])
    posed_v, posed_j = forward(model, betas=betas, body_pose=bp, global_orient=go)

    cases = [dict(betas=betas, body_pose=bp, global_orient=go, transl=np.array([0.1, -0.2, 0.3]))]
    for _ in range(3):
        cases.append(dict(betas=rng.normal(0, 1, 10), body_pose=rng.normal(0, 0.3, (21, 3)),
                          global_orient=rng.normal(0, 0.5, 3), transl=rng.normal(0, 1, 3)))
    peer_check(model, args.model, cases)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 5, figsize=(15, 9.4))
    bp_down = np.zeros((21, 3))
    bp_down[15] = [0, 0, -np.pi / 2]
    v_down, j_down = forward(model, body_pose=bp_down)
    draw(axs[0, 0], v0, faces, j0[COCO23], "front", "rest (T) pose, betas 0, front")
    draw(axs[0, 1], v0, faces, j0[COCO23], "side", "rest pose, left side")
    draw(axs[0, 2], v_down, faces, j_down[COCO23], "front", "left_shoulder (16) -pi/2 about z")
    draw(axs[0, 3], posed_v, faces, posed_j[COCO23], "front", "random pose + betas, front")
    draw(axs[0, 4], posed_v, faces, posed_j[COCO23], "side", "random pose + betas, left side")
    for col, (k, b) in enumerate([(0, -2), (0, 2), (1, -2), (1, 2), (2, 2)]):
        betas = np.zeros(10)
        betas[k] = b
        v, j = forward(model, betas=betas, body_pose=bp_down * 0.6)
        draw(axs[1, col], v, faces, j[COCO23], "front" if col < 4 else "side",
             f"betas[{k}] = {b:+d}: height {v[:, 1].max() - v[:, 1].min():.2f} m")
    lim = max(max(abs(a.get_xlim()[1] - a.get_xlim()[0]), abs(a.get_ylim()[1] - a.get_ylim()[0])) for a in axs[1])
    for a in axs[1]:  # same scale on the shape row
        cx, cy = np.mean(a.get_xlim()), np.mean(a.get_ylim())
        a.set_xlim(cx - lim / 2, cx + lim / 2)
        a.set_ylim(cy - lim / 2, cy + lim / 2)
    fig.suptitle("open body (Anny-derived, SMPL-X layout); COCO-WholeBody keypoints: blue = left, "
                 "red = right, green = nose", fontsize=9)
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=80)
    print(f"wrote {args.png} ({args.png.stat().st_size / 1e3:.0f} KB)")


if __name__ == "__main__":
    main()
