#!/usr/bin/env python3
"""Straightforward NumPy back-projection, the baseline of tests/benches/backproject.rs.

Reads the synthetic model the bench wrote (DIR/*.npy), back-projects with the same rules as
tourlabel::backproject (default settings: unlabeled pixels vote, ties -> smallest label id,
no subtitle filter), prints one JSON line of timings and writes DIR/labels_python.npy.

Two implementations:
  loop       a per-point Python loop over the track with NumPy arrays (how one would write it
             first; the figure the README compares against)
  vectorised the same with NumPy array operations only (gather, bincount, argmax)
"""
import json
import sys
import time

import numpy as np


def load(d):
    return {k: np.load(f"{d}/{k}.npy") for k in
            ("maps", "cam_wh", "kp_offsets", "kp_xy", "point_offsets", "obs_image", "obs_p2d")}


def loop(a, limit=None):
    maps, cam_wh, kp_off, kp_xy = a["maps"], a["cam_wh"], a["kp_offsets"], a["kp_xy"]
    poff, oimg, op2d = a["point_offsets"], a["obs_image"], a["obs_p2d"]
    n_img, mh, mw = maps.shape
    n = len(poff) - 1 if limit is None else min(limit, len(poff) - 1)
    out = np.zeros(n, dtype=np.uint32)
    for p in range(n):
        votes = {}
        for o in range(poff[p], poff[p + 1]):
            i = oimg[o]
            x, y = kp_xy[kp_off[i] + op2d[o]]
            col = int(np.floor(x * mw / cam_wh[0]))
            row = int(np.floor(y * mh / cam_wh[1]))
            if 0 <= col < mw and 0 <= row < mh:
                lab = int(maps[i, row, col])
                votes[lab] = votes.get(lab, 0) + 1
        if votes:
            best = max(votes.values())
            out[p] = min(l for l, c in votes.items() if c == best)
    return out


def vectorised(a):
    maps, cam_wh, kp_off, kp_xy = a["maps"], a["cam_wh"], a["kp_offsets"], a["kp_xy"]
    poff, oimg, op2d = a["point_offsets"], a["obs_image"], a["obs_p2d"]
    n_img, mh, mw = maps.shape
    n = len(poff) - 1
    xy = kp_xy[kp_off[oimg] + op2d]
    col = np.floor(xy[:, 0] * mw / cam_wh[0]).astype(np.int64)
    row = np.floor(xy[:, 1] * mh / cam_wh[1]).astype(np.int64)
    ok = (col >= 0) & (col < mw) & (row >= 0) & (row < mh)
    point = np.repeat(np.arange(n), np.diff(poff))
    lab = maps[oimg[ok], row[ok], col[ok]].astype(np.int64)
    k = int(maps.max()) + 1
    counts = np.bincount(point[ok] * k + lab, minlength=n * k).reshape(n, k)
    out = counts.argmax(axis=1).astype(np.uint32)  # argmax takes the first = smallest id on ties
    out[counts.max(axis=1) == 0] = 0
    return out


def main():
    d = sys.argv[1]
    limit = int(sys.argv[2]) if len(sys.argv) > 2 else None
    a = load(d)
    t = time.perf_counter()
    lv = vectorised(a)
    t_vec = time.perf_counter() - t
    t = time.perf_counter()
    ll = loop(a, limit)
    t_loop = time.perf_counter() - t
    n = len(a["point_offsets"]) - 1
    done = len(ll)
    assert (ll == lv[:done]).all(), "loop and vectorised disagree"
    np.save(f"{d}/labels_python.npy", lv)
    print(json.dumps({"points": n, "loop_points": done, "loop_s": t_loop, "loop_s_per_1m": t_loop * 1e6 / done,
                      "vectorised_s": t_vec}))


if __name__ == "__main__":
    main()
