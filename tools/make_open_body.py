#!/usr/bin/env python3
"""Build ``assets/open_body.npz``: an open body model in the SMPL-X ``.npz`` layout.

The model is derived from Anny (NAVER; code Apache-2.0, MakeHuman assets CC0), read with
NumPy only through PyPI ``body-models`` (``body_models.anny.numpy.ANNY``), with the assets of
the PyPI ``anny`` wheel (installed with ``--no-deps``, so torch is not needed).

What it does, deterministically (fixed seed, pinned package versions):

1. Samples adult Anny phenotypes from Anny's own calibrated shape distribution
   (``data/shape_calibration/{boys,girls}.pth``, the same Beta laws as
   ``anny.shape_distribution.SimpleShapeDistribution``) restricted to morphological ages 18-64.
2. Poses every sample in the same T-pose (Anny ``t_pose`` body preset, ``flat`` hands), moves
   it to SMPL-X axes (y up, facing +z, body's left at +x, metres; Anny's root at the origin).
3. PCA over the posed vertices: the mean is ``v_template``; ``shapedirs[..., k]`` is the k-th
   principal direction times its standard deviation, so betas ~ N(0, 1) as in SMPL-X.
4. Re-rigs the 163-bone MakeHuman skeleton onto the 55 SMPL-X joints: each SMPL-X joint is the
   head of one Anny bone (``JOINT_PIVOTS``); ``J_regressor`` is fitted per joint as a sparse
   convex combination of nearby vertices (non-negative least squares over all samples);
   ``weights`` sums each Anny bone's skinning weight into the SMPL-X joint it maps to (bones
   without a counterpart go to their nearest mapped ancestor).
5. Picks the 21 SMPL-X "vertex joints" (nose, eyes, ears, feet, fingertips) on the mesh.

Run (from the repository root, in the tools venv):

    python -m venv .venv-tools && . .venv-tools/bin/activate
    pip install body-models==0.26.2 matplotlib && pip install --no-deps anny==0.6.2
    python tools/make_open_body.py            # writes assets/open_body.npz
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

ANNY_VERSION = "0.6.2"
BODY_MODELS_VERSION = "0.26.2"
SEED = 20250611
NUM_SAMPLES = 2000
TRAIN_FRACTION = 0.8  # the J_regressor is fitted on the first 80 % of samples, checked on the rest
NUM_BETAS = 16
MORPH_AGE_RANGE = (18.0, 64.0)

# Anny (z up, facing -y, left at +x) -> SMPL-X (y up, facing +z, left at +x): (x, y, z) -> (x, z, -y).
ANNY_TO_SMPLX = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

SMPLX_JOINT_NAMES = [
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
    "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist", "jaw", "left_eye_smplhf", "right_eye_smplhf",
    "left_index1", "left_index2", "left_index3", "left_middle1", "left_middle2", "left_middle3",
    "left_pinky1", "left_pinky2", "left_pinky3", "left_ring1", "left_ring2", "left_ring3",
    "left_thumb1", "left_thumb2", "left_thumb3",
    "right_index1", "right_index2", "right_index3", "right_middle1", "right_middle2",
    "right_middle3", "right_pinky1", "right_pinky2", "right_pinky3", "right_ring1", "right_ring2",
    "right_ring3", "right_thumb1", "right_thumb2", "right_thumb3",
]  # fmt: skip
SMPLX_PARENTS = [
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15,
    20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38,
    21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50, 21, 52, 53,
]  # fmt: skip
VERTEX_JOINT_NAMES = [
    "nose", "right_eye", "left_eye", "right_ear", "left_ear", "left_big_toe", "left_small_toe",
    "left_heel", "right_big_toe", "right_small_toe", "right_heel", "left_thumb", "left_index",
    "left_middle", "left_ring", "left_pinky", "right_thumb", "right_index", "right_middle",
    "right_ring", "right_pinky",
]  # fmt: skip
FINGERS = {"thumb": 1, "index": 2, "middle": 3, "ring": 4, "pinky": 5}  # MakeHuman fingerN


def _joint_pivots() -> dict[str, list[str]]:
    """SMPL-X joint -> Anny bone(s) whose head is the joint (several bones: their mean)."""
    pivots = {
        "pelvis": ["spine05"],  # pelvis centre; Anny's `root` head lies 7 cm behind it
        "spine1": ["spine04"],
        "spine2": ["spine02"],
        "spine3": ["spine01"],
        "neck": ["neck01"],
        "head": ["head"],
        "jaw": ["jaw"],
    }
    for side, s in (("left", "L"), ("right", "R")):
        pivots.update(
            {
                f"{side}_hip": [f"upperleg01.{s}"],
                f"{side}_knee": [f"lowerleg01.{s}"],
                f"{side}_ankle": [f"foot.{s}"],
                f"{side}_foot": [f"toe{t}-1.{s}" for t in range(1, 6)],  # ball of the foot
                f"{side}_collar": [f"clavicle.{s}"],
                f"{side}_shoulder": [f"upperarm01.{s}"],
                f"{side}_elbow": [f"lowerarm01.{s}"],
                f"{side}_wrist": [f"wrist.{s}"],
                f"{side}_eye_smplhf": [f"eye.{s}"],
            }
        )
        for finger, n in FINGERS.items():
            for k in (1, 2, 3):
                pivots[f"{side}_{finger}{k}"] = [f"finger{n}-{k}.{s}"]
    return {name: pivots[name] for name in SMPLX_JOINT_NAMES}


JOINT_PIVOTS = _joint_pivots()
# Bones skinned to a joint besides its pivot bones; every other bone goes to its nearest
# mapped ancestor (twist bones, metacarpals, toe segments, face bones, tongue, breasts...).
EXTRA_SKIN_BONES = {"pelvis": ["root"]}


def log(*args):
    print(*args, flush=True)


def check_versions():
    for name, want in (("anny", ANNY_VERSION), ("body-models", BODY_MODELS_VERSION)):
        have = importlib.metadata.version(name)
        if have != want:
            sys.exit(f"{name}=={want} is required (found {have}); see the module docstring")


def anny_dir() -> Path:
    # `import anny` needs torch; only the wheel's files are used.
    spec = importlib.util.find_spec("anny")
    if spec is None or not spec.submodule_search_locations:
        sys.exit("anny is not installed: pip install --no-deps anny==" + ANNY_VERSION)
    return Path(list(spec.submodule_search_locations)[0])


def load_pth(path: Path) -> dict:
    import ptloader  # a body-models dependency: reads torch files without torch

    return ptloader.load(str(path), weights_only=True)


# --------------------------------------------------------------------------------------------
# Phenotype sampling (Anny's calibrated distribution, adults only)
# --------------------------------------------------------------------------------------------


def _interp_coeffs(x, anchors, extrapolate):
    """anny.utils.interpolation.linear_interpolation_coefficients in NumPy."""
    anchors = np.asarray(anchors, dtype=np.float64)
    if not extrapolate:
        x = np.clip(x, anchors[0], anchors[-1])
    idx = np.clip(np.searchsorted(anchors, x, side="left"), 1, len(anchors) - 1)
    alpha = (x - anchors[idx - 1]) / (anchors[idx] - anchors[idx - 1])
    w = np.zeros((len(x), len(anchors)))
    w[np.arange(len(x)), idx - 1] = 1.0 - alpha
    w[np.arange(len(x)), idx] = alpha
    return w


def sample_phenotypes(root: Path, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 6) controls [gender, age, muscle, weight, height, proportions] in [0, 1]."""
    cal = {g: load_pth(root / "data" / "shape_calibration" / f"{g}.pth") for g in ("boys", "girls")}
    amap = {k: np.asarray(v, np.float64) for k, v in cal["boys"]["morphological_age_mapping"].items()}
    morph_age = rng.uniform(*MORPH_AGE_RANGE, n)
    age = _interp_coeffs(morph_age, amap["morphological_age_anchors"], True) @ amap["anny_age_anchors"]
    gender = rng.uniform(0.0, 1.0, n)
    out = {"gender": gender, "age": age}
    for key in ("height", "weight", "muscle", "proportions"):
        values = []
        for g in ("boys", "girls"):
            d = {k: np.asarray(v, np.float64) for k, v in cal[g][f"conditional_{key}_distribution"].items()}
            c = _interp_coeffs(age, d["age_anchors"], False)
            values.append(rng.beta(c @ d["alpha_anchors"], c @ d["beta_anchors"]))
        out[key] = np.where(gender <= 0.5, values[0], values[1])
    cols = ["gender", "age", "muscle", "weight", "height", "proportions"]
    return np.stack([out[c] for c in cols], axis=1)


# --------------------------------------------------------------------------------------------
# Anny access
# --------------------------------------------------------------------------------------------


class Anny:
    def __init__(self, root: Path):
        from body_models.anny import _io
        from body_models.anny.numpy import ANNY

        self.model = ANNY(model_path=root)
        a = self.model._assets
        self.bones = list(self.model.joint_names)
        self.parents = list(self.model.parents)
        self.weights = np.asarray(a.lbs_weights, np.float64)  # (V, 163)
        self.triangles = np.asarray(a.triangles, np.int64)
        # Indices into MakeHuman's base.obj (19158 vertices) of the model's vertices, as
        # body_models.anny._io.load_model_data_numpy selects them (for coco.pth).
        data = _io._load_data_numpy(
            root, _io.get_cache_dir() / "anny" / "preprocessed", rig="default", eyes=True, tongue=True
        )
        faces, _ = _io._edit_mesh_faces(data["faces"], data["face_uvs"])
        self.base_index = np.unique(faces.reshape(-1))
        if not np.array_equal(np.asarray(data["template_vertices"])[self.base_index], a.template_vertices):
            sys.exit("cannot map Anny vertices to base.obj vertices")
        tp = self.model.get_tpose(hands="flat")
        self.tpose = {k: np.asarray(tp[k], np.float32) for k in ("body_pose", "head_pose", "hand_pose")}

    def posed(self, shape: np.ndarray, batch: int = 100):
        """T-posed vertices (B, V, 3) and bone heads (B, 163, 3) in SMPL-X axes (float64)."""
        verts, heads = [], []
        for i in range(0, len(shape), batch):
            s = shape[i : i + batch].astype(np.float32)
            pose = {k: np.broadcast_to(v, (len(s), *v.shape)) for k, v in self.tpose.items()}
            v = self.model.forward_vertices(pose["body_pose"], pose["head_pose"], pose["hand_pose"], shape=s)
            t = self.model.forward_skeleton(pose["body_pose"], pose["head_pose"], pose["hand_pose"], shape=s)
            verts.append(np.asarray(v, np.float64) @ ANNY_TO_SMPLX.T)
            heads.append(np.asarray(t[..., :3, 3], np.float64) @ ANNY_TO_SMPLX.T)
        return np.concatenate(verts), np.concatenate(heads)


def mesh_components(tris: np.ndarray, nv: int) -> np.ndarray:
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    g = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(nv, nv))
    return connected_components(g, directed=False)[1]


# --------------------------------------------------------------------------------------------
# Building blocks
# --------------------------------------------------------------------------------------------


def bone_to_joint(bones: list[str], parents: list[int]) -> np.ndarray:
    """Anny bone index -> SMPL-X joint index (pivots + extras; others: nearest mapped ancestor)."""
    index = {b: i for i, b in enumerate(bones)}
    mapped = np.full(len(bones), -1)
    for j, name in enumerate(SMPLX_JOINT_NAMES):
        for b in JOINT_PIVOTS[name] + EXTRA_SKIN_BONES.get(name, []):
            mapped[index[b]] = j
    out = mapped.copy()
    for b in range(len(bones)):  # parents precede children in the Anny tree
        if out[b] < 0:
            if parents[b] < 0:
                sys.exit(f"bone {bones[b]} has no mapped ancestor")
            out[b] = out[parents[b]]
    # The SMPL-X tree must agree with the Anny tree: each joint's pivot bone hangs below the
    # parent joint's bones.
    for j, name in enumerate(SMPLX_JOINT_NAMES):
        if SMPLX_PARENTS[j] >= 0:
            b = index[JOINT_PIVOTS[name][0]]
            if out[parents[b]] != SMPLX_PARENTS[j]:
                sys.exit(f"{name}: Anny parent {bones[parents[b]]} maps to "
                         f"{SMPLX_JOINT_NAMES[out[parents[b]]]}, not the SMPL-X parent")
    return out


def fit_regressor(verts, target, candidates, ks=(32, 64, 128, 256, 512), tol=5e-4, mu=1e-4):
    """Non-negative weights (summing to 1) over the k nearest candidates that reproduce target.

    verts (S, V, 3), target (S, 3), candidates sorted by distance. Solves the non-negative
    least squares problem over all samples, with a small ridge (mu) that spreads the weights
    over more vertices; k grows until the rms error is below tol, or stops improving.
    Returns (idx, w, rms).
    """
    from scipy.optimize import nnls

    s = len(target)
    fits = []
    for k in ks:
        idx = candidates[:k]
        k = len(idx)
        a = verts[:, idx, :].transpose(0, 2, 1).reshape(s * 3, k)
        lam = 10.0 * np.sqrt(s)
        a = np.vstack([a, lam * np.ones((1, k)), np.sqrt(mu * s) * np.eye(k)])
        b = np.concatenate([target.reshape(s * 3), [lam], np.zeros(k)])
        w, _ = nnls(a, b, maxiter=100 * k)
        keep = w > 1e-4 * w.max()
        idx, w = idx[keep], w[keep] / w[keep].sum()
        rms = np.sqrt(np.mean(np.sum((np.einsum("svd,v->sd", verts[:, idx], w) - target) ** 2, -1)))
        fits.append((idx, w, rms))
        if rms < tol or k >= len(candidates):
            break
    best = min(f[2] for f in fits)
    return next(f for f in fits if f[2] <= 1.1 * best + 2e-4)


def pca(x: np.ndarray, n: int):
    mean = x.mean(0)
    xc = x - mean
    gram = xc @ xc.T
    evals, evecs = np.linalg.eigh(gram)
    order = np.argsort(evals)[::-1][:n]
    evals, evecs = np.clip(evals[order], 0, None), evecs[:, order]
    comps = (evecs.T @ xc) / np.sqrt(evals)[:, None]  # unit directions (n, D)
    std = np.sqrt(evals / (len(x) - 1))
    total = np.trace(gram) / (len(x) - 1)
    for k in range(n):  # deterministic sign: largest-magnitude entry positive
        if comps[k, np.argmax(np.abs(comps[k]))] < 0:
            comps[k] *= -1
    return mean, comps, std, total


def height(v: np.ndarray) -> np.ndarray:
    return v[..., 1].max(-1) - v[..., 1].min(-1)


# --------------------------------------------------------------------------------------------


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "assets" / "open_body.npz")
    ap.add_argument("--samples", type=int, default=NUM_SAMPLES)
    args = ap.parse_args()
    t0 = time.time()
    check_versions()
    root = anny_dir()
    anny = Anny(root)
    bones, bidx = anny.bones, {b: i for i, b in enumerate(anny.bones)}
    log(f"Anny {ANNY_VERSION} via body-models {BODY_MODELS_VERSION}: {anny.weights.shape[0]} vertices, "
        f"{len(anny.triangles)} triangles, {len(bones)} bones")

    # ---- mesh: drop the tongue (a separate closed component inside the mouth) -------------
    nv0 = anny.weights.shape[0]
    comp = mesh_components(anny.triangles, nv0)
    tongue_bones = [i for i, b in enumerate(bones) if b.startswith("tongue")]
    comp_ids = np.unique(comp)
    tongue_w = np.array([anny.weights[comp == c][:, tongue_bones].sum(1).mean() for c in comp_ids])
    keep_v = ~np.isin(comp, comp_ids[tongue_w > 0.5])
    new_index = np.cumsum(keep_v) - 1
    tris = anny.triangles[keep_v[anny.triangles].all(1)]
    faces = new_index[tris]
    weights163 = anny.weights[keep_v]
    comp = comp[keep_v]
    base_index = anny.base_index[keep_v]
    nv = int(keep_v.sum())
    log(f"dropped tongue: {nv0 - nv} vertices; kept V={nv}, F={len(faces)} (quads split in two)")

    # ---- samples ----------------------------------------------------------------------------
    rng = np.random.default_rng(SEED)
    phen = sample_phenotypes(root, args.samples, rng)
    verts, heads = anny.posed(phen)
    verts = verts[:, keep_v]
    h = height(verts)
    log(f"sampled {len(phen)} adult phenotypes (seed {SEED}) in {time.time() - t0:.0f}s; "
        f"T-pose heights {h.min():.3f}..{h.max():.3f} m (mean {h.mean():.3f}, sd {h.std():.3f})")
    names6 = ["gender", "age", "muscle", "weight", "height", "proportions"]
    for i, nm in enumerate(names6):
        log(f"  {nm:11s} min {phen[:, i].min():.3f} p5 {np.percentile(phen[:, i], 5):.3f} "
            f"mean {phen[:, i].mean():.3f} p95 {np.percentile(phen[:, i], 95):.3f} max {phen[:, i].max():.3f}")

    # ---- PCA ---------------------------------------------------------------------------------
    x = verts.reshape(len(verts), -1)
    mean, comps, std, total = pca(x, NUM_BETAS)
    v_template = mean.reshape(nv, 3)
    shapedirs = (comps * std[:, None]).T.reshape(nv, 3, NUM_BETAS)
    # betas[0] > 0 makes the body taller
    if height(v_template + shapedirs[:, :, 0]) < height(v_template - shapedirs[:, :, 0]):
        shapedirs[:, :, 0] *= -1
    expl = np.cumsum(std**2) / total
    log("PCA cumulative explained variance: " + " ".join(f"{k + 1}:{e:.4f}" for k, e in enumerate(expl)))
    log(f"  sd per component (mm, rms over vertices): "
        + " ".join(f"{s * 1000 / np.sqrt(nv):.1f}" for s in std))
    recon_err = []
    for nb in (6, 10, NUM_BETAS):
        d = shapedirs[:, :, :nb].reshape(-1, nb)
        beta = np.linalg.lstsq(d, (x - mean).T, rcond=None)[0]
        r = (x - mean) - (d @ beta).T
        recon_err.append((nb, np.sqrt((r.reshape(len(x), nv, 3) ** 2).sum(-1)).max(1)))
    for nb, e in recon_err:
        log(f"  reconstruction with {nb:2d} betas: per-sample max vertex error mean {e.mean() * 1000:.1f} mm, "
            f"worst {e.max() * 1000:.1f} mm")

    # ---- joints and J_regressor ----------------------------------------------------------
    joints = np.stack([heads[:, [bidx[b] for b in JOINT_PIVOTS[n]]].mean(1) for n in SMPLX_JOINT_NAMES], 1)
    jmean = joints.mean(0)
    eye_comp = {s: np.bincount(comp[weights163[:, bidx[f"eye.{s}"]] > 0.5]).argmax() for s in "LR"}
    body_comp = np.bincount(comp).argmax()
    J_regressor = np.zeros((55, nv))
    ntrain = int(TRAIN_FRACTION * len(verts))
    train, test = slice(0, ntrain), slice(ntrain, None)
    fit_rows = []
    for j, name in enumerate(SMPLX_JOINT_NAMES):
        if name.endswith("eye_smplhf"):
            cand = np.nonzero(comp == eye_comp[name[0].upper()])[0]
        else:
            cand = np.nonzero(comp == body_comp)[0]
        cand = cand[np.argsort(np.linalg.norm(v_template[cand] - jmean[j], axis=1))]
        idx, w, rms = fit_regressor(verts[train], joints[train, j], cand)
        J_regressor[j, idx] = w
        err = np.linalg.norm(np.einsum("svd,v->sd", verts[test][:, idx], w) - joints[test, j], axis=-1)
        fit_rows.append((len(idx), rms, err.mean(), err.max()))
    jt = J_regressor @ v_template

    # ---- skinning weights ----------------------------------------------------------------
    b2j = bone_to_joint(bones, anny.parents)
    weights = np.zeros((nv, 55))
    np.add.at(weights.T, b2j, weights163.T)
    weights /= weights.sum(1, keepdims=True)
    log("\nskinning: SMPL-X joint <- Anny bones whose weights it takes (pivot bone first); #vertices it dominates")
    dom_j = np.bincount(weights.argmax(1), minlength=55)
    for j, name in enumerate(SMPLX_JOINT_NAMES):
        if name.startswith("right_") or any(name.startswith(f"left_{f}") for f in FINGERS):
            continue  # right side mirrors the left; fingers are one bone each
        members = [bones[b] for b in np.nonzero(b2j == j)[0]]
        members = JOINT_PIVOTS[name] + [b for b in members if b not in JOINT_PIVOTS[name]]
        shown = ", ".join(members[:8]) + (f", ... ({len(members)} bones)" if len(members) > 8 else "")
        log(f"  {name:16s} {dom_j[j]:5d}  {shown}")
    log("  fingers: <side>_<finger><k> <- finger<n>-<k> (thumb n=1, index 2, middle 3, ring 4, pinky 5); "
        "right side: the .R bones")

    # ---- joint table -----------------------------------------------------------------------
    # distance from the joint to the nearest surface vertex and whether it is inside the mesh
    # (ray casting along +x through the closed body mesh, for body joints).
    tri_v = v_template[faces]
    def inside(p):
        # count crossings of the ray p + t*(1,0,0), t>0, with the triangles
        a, b, c = tri_v[:, 0], tri_v[:, 1], tri_v[:, 2]
        d = np.array([1.0, 0.0, 0.0])
        e1, e2 = b - a, c - a
        pv = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, pv)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tv = p - a
        u = np.einsum("ij,ij->i", tv, pv) * inv
        qv = np.cross(tv, e1)
        v = (qv @ d) * inv
        t = np.einsum("ij,ij->i", e2, qv) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        return hit.sum() % 2 == 1
    log("\nSMPL-X joint <- Anny bone head (T-pose mean body, SMPL-X axes, metres); regressor: "
        "#vertices, train rms / test mean / test max error (mm); nearest surface vertex (mm); inside mesh")
    for j, name in enumerate(SMPLX_JOINT_NAMES):
        n_idx, rms, emean, emax = fit_rows[j]
        dsurf = np.linalg.norm(v_template - jt[j], axis=1).min()
        log(f"{j:2d} {name:17s} <- {'+'.join(JOINT_PIVOTS[name]) if len(JOINT_PIVOTS[name]) == 1 else 'mean(toe1..5-1)':15s} "
            f"[{jt[j, 0]:+.3f} {jt[j, 1]:+.3f} {jt[j, 2]:+.3f}] reg {n_idx:3d} {rms * 1000:4.1f}/{emean * 1000:4.1f}/"
            f"{emax * 1000:4.1f}  surf {dsurf * 1000:5.1f}  {'in' if inside(jt[j]) else 'OUT'}")

    # geometric sanity checks
    J = {n: jt[i] for i, n in enumerate(SMPLX_JOINT_NAMES)}
    problems = []
    for side, sgn in (("left", 1), ("right", -1)):
        for n in ("hip", "knee", "ankle", "foot", "collar", "shoulder", "elbow", "wrist", "eye_smplhf",
                  "index1", "thumb1", "pinky3"):
            if np.sign(J[f"{side}_{n}"][0]) != sgn:
                problems.append(f"{side}_{n} on the wrong side")
        if not J[f"{side}_hip"][1] > J[f"{side}_knee"][1] > J[f"{side}_ankle"][1]:
            problems.append(f"{side} leg not ordered hip>knee>ankle in y")
        if not sgn * J[f"{side}_collar"][0] < sgn * J[f"{side}_shoulder"][0] < sgn * J[f"{side}_elbow"][0] < sgn * J[f"{side}_wrist"][0]:
            problems.append(f"{side} arm not ordered along x")
        if not J[f"{side}_foot"][2] > J[f"{side}_ankle"][2]:
            problems.append(f"{side}_foot not in front of the ankle")
        # T-pose hand, palm down: thumb in front (+z), then index, middle, ring, pinky backwards
        zs = [J[f"{side}_{f}1"][2] for f in ("thumb", "index", "middle", "ring", "pinky")]
        if not all(zs[i] > zs[i + 1] for i in range(4)):
            problems.append(f"{side} fingers not ordered thumb..pinky front to back: {np.round(zs, 3)}")
    if not J["pelvis"][1] < J["spine1"][1] < J["spine2"][1] < J["spine3"][1] < J["neck"][1] < J["head"][1]:
        problems.append("spine not ordered")
    log("geometry checks: " + ("OK" if not problems else "; ".join(problems)))

    # ---- vertex joints ----------------------------------------------------------------------
    coco = load_pth(root / "data" / "keypoints" / "coco.pth")
    dom = weights163.argmax(1)

    def coco_point(label):
        w = np.asarray(coco[label], np.float64)[base_index]
        return w @ v_template / w.sum()

    def bone_verts(*names):
        return np.nonzero(np.isin(dom, [bidx[n] for n in names if n in bidx]))[0]

    body = np.nonzero(comp == body_comp)[0]
    vj = {}
    # nose tip: most anterior vertex near the midline above the mouth
    head_ = body[(np.abs(v_template[body, 0]) < 0.004) & (v_template[body, 1] > J["head"][1])]
    vj["nose"] = head_[np.argmax(v_template[head_, 2])]
    for side, s in (("left", "L"), ("right", "R")):
        # eye: pupil = most anterior eyeball vertex
        eye = np.nonzero(comp == eye_comp[s])[0]
        vj[f"{side}_eye"] = eye[np.argmax(v_template[eye, 2])]
        # ear: the surface vertex nearest to Anny's COCO ear keypoint
        vj[f"{side}_ear"] = body[np.argmin(np.linalg.norm(v_template[body] - coco_point(f"{side}_ear"), axis=1))]
        foot = bone_verts(f"foot.{s}", *[f"toe{t}-{k}.{s}" for t in range(1, 6) for k in (1, 2, 3)])
        sole = v_template[foot, 1].min()
        # toe tips: most anterior vertex of the big (toe1) / little (toe5) toe
        big = bone_verts(f"toe1-1.{s}", f"toe1-2.{s}")
        vj[f"{side}_big_toe"] = big[np.argmax(v_template[big, 2])]
        small = bone_verts(f"toe5-1.{s}", f"toe5-2.{s}", f"toe5-3.{s}")
        vj[f"{side}_small_toe"] = small[np.argmax(v_template[small, 2])]
        # heel: most posterior vertex within 3 cm of the sole
        low = foot[v_template[foot, 1] < sole + 0.03]
        vj[f"{side}_heel"] = low[np.argmin(v_template[low, 2])]
        # fingertips: farthest vertex of the distal segment along the segment direction
        for finger, n in FINGERS.items():
            tip = bone_verts(f"finger{n}-3.{s}")
            d = heads[:, bidx[f"finger{n}-3.{s}"]].mean(0) - heads[:, bidx[f"finger{n}-2.{s}"]].mean(0)
            vj[f"{side}_{finger}"] = tip[np.argmax(v_template[tip] @ (d / np.linalg.norm(d)))]
    vertex_joint_ids = np.array([vj[n] for n in VERTEX_JOINT_NAMES], np.int64)
    coco_names = {"nose": "nose", "left_eye": "left_eye", "right_eye": "right_eye", "left_ear": "left_ear",
                  "right_ear": "right_ear", "left_big_toe": "left_big_toe", "right_big_toe": "right_big_toe",
                  "left_small_toe": "left_small_toe", "right_small_toe": "right_small_toe",
                  "left_heel": "left_heel", "right_heel": "right_heel"}
    log("\nvertex joints (index 55+i): vertex id, position; distance to Anny's COCO keypoint regressor (mm)")
    for i, n in enumerate(VERTEX_JOINT_NAMES):
        p = v_template[vj[n]]
        extra = f"  coco {np.linalg.norm(p - coco_point(coco_names[n])) * 1000:5.1f}" if n in coco_names else ""
        side_ok = (p[0] > 0) == n.startswith("left") if not n == "nose" else abs(p[0]) < 0.005
        log(f"{55 + i:2d} {n:16s} v{vj[n]:5d} [{p[0]:+.3f} {p[1]:+.3f} {p[2]:+.3f}]{extra}  {'ok' if side_ok else 'WRONG SIDE'}")

    # ---- heights ----------------------------------------------------------------------------
    log("\nheight (max y - min y, T-pose) vs betas[0] (other betas 0):")
    for b0 in (-3, -2, -1, 0, 1, 2, 3):
        log(f"  betas[0]={b0:+d}: {height(v_template + b0 * shapedirs[:, :, 0]):.3f} m")
    hb = []
    for k in range(3):
        log(f"  betas[{k}] = -2/+2: {height(v_template - 2 * shapedirs[:, :, k]):.3f} / "
            f"{height(v_template + 2 * shapedirs[:, :, k]):.3f} m")
    rb = np.random.default_rng(SEED + 1).standard_normal((1000, 10))
    for b in rb:
        hb.append(height(v_template + shapedirs[:, :, :10] @ b))
    hb = np.array(hb)
    log(f"  1000 random betas ~ N(0,1)^10: min {hb.min():.3f} p2.5 {np.percentile(hb, 2.5):.3f} "
        f"median {np.median(hb):.3f} p97.5 {np.percentile(hb, 97.5):.3f} max {hb.max():.3f} m")

    # ---- save -----------------------------------------------------------------------------------
    kintree = np.stack([np.array(SMPLX_PARENTS, np.int64), np.arange(55, dtype=np.int64)])
    out = {
        "v_template": v_template.astype(np.float32),
        "f": faces.astype(np.int64),
        "shapedirs": shapedirs.astype(np.float32),
        "J_regressor": J_regressor.astype(np.float32),
        "weights": weights.astype(np.float32),
        "kintree_table": kintree,
        "hsfm_vertex_joint_ids": vertex_joint_ids,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **out)

    # ---- round trip -----------------------------------------------------------------------------
    back = np.load(args.out)
    log(f"\nwrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB, sha256 "
        f"{hashlib.sha256(args.out.read_bytes()).hexdigest()[:16]}) in {time.time() - t0:.0f}s")
    for k in back.files:
        log(f"  {k:22s} {str(back[k].shape):16s} {back[k].dtype}")
    assert set(back.files) == set(out)
    assert back["v_template"].shape == (nv, 3) and back["f"].shape == (len(faces), 3)
    assert back["shapedirs"].shape == (nv, 3, NUM_BETAS) and back["J_regressor"].shape == (55, nv)
    assert back["weights"].shape == (nv, 55) and back["kintree_table"].shape == (2, 55)
    jr = back["J_regressor"].astype(np.float64)
    sw = back["weights"].astype(np.float64)
    log(f"  J_regressor rows sum to 1 within {np.abs(jr.sum(1) - 1).max():.1e}, min {jr.min():.1e}, "
        f"{(jr > 0).sum(1).min()}..{(jr > 0).sum(1).max()} vertices per joint")
    log(f"  weights rows sum to 1 within {np.abs(sw.sum(1) - 1).max():.1e}, min {sw.min():.1e}")
    assert np.abs(jr.sum(1) - 1).max() < 1e-5 and np.abs(sw.sum(1) - 1).max() < 1e-5
    assert jr.min() >= 0 and sw.min() >= 0
    assert back["f"].min() == 0 and back["f"].max() == nv - 1
    tv = back["v_template"][back["f"]].astype(np.float64)
    vol = np.einsum("ij,ij->i", tv[:, 0], np.cross(tv[:, 1], tv[:, 2])).sum() / 6
    log(f"  signed volume of the mesh {vol * 1000:.1f} L (> 0: outward winding)")
    assert vol > 0
    if problems:
        sys.exit("geometry checks failed")


if __name__ == "__main__":
    main()
