#!/usr/bin/env python3
"""Peer for the TE / s-TE metrics: camera-centre errors after evo's own Umeyama fit.

Input: a JSON file {"pred": [[x, y, z], ...], "truth": [[x, y, z], ...]} (metres).
Output on stdout: one JSON object {"te_m": ..., "s_te_m": ..., "n": ...}, where
  TE   = mean_i || truth_i - (R pred_i + t) ||     after the SE(3) fit (with_scale=False),
  s-TE = mean_i || truth_i - (c R pred_i + t) ||   after the Sim(3) fit (with_scale=True),
and (R, t, c) come from evo.core.geometry.umeyama_alignment(x, y, with_scale), which takes
3xN arrays and fits y ~ c R x + t (the layout evo's PosePath3D.align uses).

Usage: evo_align.py INPUT.json
"""

import json
import sys

import numpy as np
from evo.core import geometry


def mean_error(pred: np.ndarray, truth: np.ndarray, with_scale: bool) -> float:
    r, t, c = geometry.umeyama_alignment(pred, truth, with_scale)
    aligned = c * (r @ pred) + t[:, np.newaxis]
    return float(np.mean(np.linalg.norm(truth - aligned, axis=0)))


def main() -> int:
    if len(sys.argv) != 2:
        print("usage: evo_align.py INPUT.json", file=sys.stderr)
        return 2
    with open(sys.argv[1], encoding="utf-8") as f:
        data = json.load(f)
    pred = np.asarray(data["pred"], dtype=np.float64).T
    truth = np.asarray(data["truth"], dtype=np.float64).T
    if pred.shape != truth.shape or pred.ndim != 2 or pred.shape[0] != 3:
        print(
            f"evo_align.py: pred {pred.shape} and truth {truth.shape} must both be N x 3",
            file=sys.stderr,
        )
        return 2
    out = {
        "te_m": mean_error(pred, truth, with_scale=False),
        "s_te_m": mean_error(pred, truth, with_scale=True),
        "n": int(pred.shape[1]),
    }
    # json.dumps writes floats with repr(): shortest round-trip form, no precision lost.
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
