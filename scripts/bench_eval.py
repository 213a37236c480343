#!/usr/bin/env python3
"""Paper-mode IoU (tourlabel eval --mode paper) with scipy's cKDTree, on the data that
`cargo bench --bench eval` writes to target/bench-eval/, to compare speed and check the counts.

Same procedure as src/eval/paper.rs: for each label c >= 1, a ground-truth point g of class c and a
predicted point p of class c intersect when |g - p| <= r and cos(colour g, colour p) > 0.9;
TP = ground-truth points with a partner, FN = the rest of G_c, FP = predicted points of class c
without a partner, IoU = TP / (TP + FP + FN).

usage: scripts/bench_eval.py [DIR] [--repeat N]
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree


def load(d, name):
    pos = np.fromfile(d / f"{name}_positions.f32", dtype="<f4").reshape(-1, 3)
    col = np.fromfile(d / f"{name}_colors.u8", dtype=np.uint8).reshape(-1, 3)
    lab = np.fromfile(d / f"{name}_labels.u32", dtype="<u4")
    return pos, col, lab


def paper_iou(gt, pred, num_labels, radius, min_cosine):
    gpos, gcol, glab = gt
    ppos, pcol, plab = pred
    gcol = gcol.astype(np.float64)
    pcol = pcol.astype(np.float64)
    classes = []
    for c in range(1, num_labels):
        gi = np.flatnonzero(glab == c)
        pi = np.flatnonzero(plab == c)
        if len(gi) == 0 or len(pi) == 0:
            tp, fp, fn = 0, len(pi), len(gi)
        else:
            tg = cKDTree(gpos[gi])
            tpred = cKDTree(ppos[pi])
            pairs = tg.sparse_distance_matrix(tpred, radius, output_type="ndarray")
            a = gcol[gi[pairs["i"]]]
            b = pcol[pi[pairs["j"]]]
            na = np.linalg.norm(a, axis=1)
            nb = np.linalg.norm(b, axis=1)
            denom = na * nb
            cos = np.divide((a * b).sum(axis=1), denom, out=np.zeros_like(denom), where=denom > 0)
            ok = cos > min_cosine
            tp = len(np.unique(pairs["i"][ok]))
            matched = len(np.unique(pairs["j"][ok]))
            fp, fn = len(pi) - matched, len(gi) - tp
        d = tp + fp + fn
        classes.append({"id": c, "tp": tp, "fp": fp, "fn": fn, "iou": tp / d if d else None})
    ious = [x["iou"] for x in classes if x["iou"] is not None]
    return classes, (sum(ious) / len(ious) if ious else None)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", nargs="?", type=Path,
                        default=Path(__file__).resolve().parent.parent / "target" / "bench-eval")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    d, repeat = args.dir, args.repeat
    rust = json.loads((d / "rust_scores.json").read_text())
    gt, pred = load(d, "gt"), load(d, "pred")
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        classes, miou = paper_iou(gt, pred, rust["num_labels"], rust["radius"], rust["min_cosine"])
        times.append(time.perf_counter() - t0)
    diff = 0
    for ours, theirs in zip(classes, rust["classes"]):
        diff += sum(abs(ours[k] - theirs[k]) for k in ("tp", "fp", "fn"))
    print(f"scipy cKDTree paper IoU, {len(gt[0])} vs {len(pred[0])} points: "
          f"best {min(times):.3f} s, median {sorted(times)[len(times) // 2]:.3f} s over {repeat} runs")
    print(f"mIoU scipy {miou:.6f} vs rust {rust['miou']:.6f}; "
          f"total |difference| of TP/FP/FN counts: {diff} (f64 vs f32 distances at the boundary)")


if __name__ == "__main__":
    main()
