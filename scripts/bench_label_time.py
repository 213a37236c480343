#!/usr/bin/env python3
"""Time-to-label benchmark (README "Time to label"): runs `tourlabel label-time` on
  1. the ScanNet cloud in ../shared (NYU40 ground truth), with a method's prediction on its points
     if --scannet-prediction is given (e.g. results/csail-bp/csail-bp.ply of the posed ScanNet
     tour that scripts/bench_scannet.py makes), and
  2. a synthetic room of --room-points points (`tourlabel synth --surface-points`), whose
     "prediction" is its ground truth with 15% of the points relabelled in spatial blobs (patches
     of 0.1-0.4 m given a wrong label, as a segmenter's mistakes look),
then draws the accuracy-vs-minutes curve with scripts/plot_label_time.py.
Both clouds are copied into --work (the superpoint cache is written beside the cloud, never into
../shared).

Usage: bench_label_time.py --work DIR [--scannet-prediction PLY] [--room-points 1000000]
       [--bin target/release/tourlabel]
"""
import argparse
import os
import shutil
import subprocess
import sys

import numpy as np
from plyfile import PlyData, PlyElement
from scipy.spatial import cKDTree

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SCANNET = os.path.join(ROOT, "..", "shared", "data", "scannet-scene0000_00", "scene0000_00_nyu40.ply")


def blob_prediction(src, dst, share=0.15, seed=7):
    ply = PlyData.read(src)
    v = ply["vertex"].data
    xyz = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)
    labels = np.array(v["label"], dtype=np.uint32)
    pred = labels.copy()
    rng = np.random.default_rng(seed)
    tree = cKDTree(xyz)
    flipped = np.zeros(len(labels), dtype=bool)
    classes = np.unique(labels[labels > 0])
    while flipped.mean() < share:
        centre = xyz[rng.integers(len(xyz))]
        idx = tree.query_ball_point(centre, rng.uniform(0.1, 0.4))
        wrong = rng.choice(classes)
        pred[idx] = wrong
        flipped[idx] = True
    out = v.copy()
    out["label"] = pred
    PlyData([PlyElement.describe(out, "vertex")], text=False).write(dst)
    print(f"{dst}: {100 * (pred != labels).mean():.1f}% of the points relabelled in blobs")


def run(cmd):
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--work", required=True)
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "tourlabel"))
    ap.add_argument("--scannet-prediction")
    ap.add_argument("--room-points", type=int, default=1_000_000)
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    panels = []
    scannet = os.path.join(args.work, "scannet.ply")
    shutil.copyfile(SCANNET, scannet)
    cmd = [args.bin, "label-time", scannet, "--gt-mapping", "nyu40", "--out", os.path.join(args.work, "scannet")]
    if args.scannet_prediction:
        cmd += ["--prediction", args.scannet_prediction]
    run(cmd)
    panels.append(f"ScanNet scene0000_00 (81,369 points)={args.work}/scannet/label_time.csv")
    room = os.path.join(args.work, "room")
    run([args.bin, "synth", "--surface-points", str(args.room_points), "--out", room])
    blob_prediction(os.path.join(room, "surface.ply"), os.path.join(room, "prediction.ply"))
    run([args.bin, "label-time", os.path.join(room, "surface.ply"), "--prediction",
         os.path.join(room, "prediction.ply"), "--out", os.path.join(args.work, "room-result")])
    panels.append(f"synthetic room ({args.room_points:,} points)={args.work}/room-result/label_time.csv")
    run([sys.executable, os.path.join(HERE, "plot_label_time.py"), os.path.join(args.work, "label_time.png")] + panels)


if __name__ == "__main__":
    main()
