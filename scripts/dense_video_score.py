#!/usr/bin/env python3
"""A video tour's dense cloud (multi-view stereo on its own COLMAP model) against the walk's
ground-truth vertices: an independent check (numpy + scipy, the test venv).

    dense_video_score.py TOUR POSED_DIR CLIP_FPS FIRST_FRAME GT.ply [--json OUT]

The tour's cameras (colmap/original) are fitted to the true ones (posed frames FIRST_FRAME + round(t *
CLIP_FPS), least-squares Sim(3) as in real_walk_error.py); the dense cloud
(TOUR/dense/original/dense.ply) is moved by that similarity into the poses' raw frame; the
ground-truth vertices (axis-aligned ScanNet PLY) are moved into the raw frame by
inv(axis_align_matrix.txt). Precision: share of dense points within 5 cm of a vertex. Recall:
share of the vertices the tour's frames see (in a frame's view, in front of it, and within 5 cm
of that frame's sensor depth) that have a dense point within 5 cm. Prints one JSON object.
"""
import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).parent))
from real_walk_error import paired_cameras, residuals, umeyama  # noqa: E402

TYPES = {"float": "f4", "float32": "f4", "double": "f8", "float64": "f8", "uchar": "u1",
         "uint8": "u1", "char": "i1", "int8": "i1", "ushort": "u2", "uint16": "u2",
         "short": "i2", "int16": "i2", "uint": "u4", "uint32": "u4", "int": "i4", "int32": "i4"}


def read_ply_xyz(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    if not any(l.startswith("format binary_little_endian") for l in header):
        sys.exit(f"{path}: only binary little-endian PLY is read here")
    n, props, in_vertex = 0, [], False
    for line in header:
        w = line.split()
        if w[:2] == ["element", "vertex"]:
            n, in_vertex = int(w[2]), True
        elif w and w[0] == "element":
            in_vertex = False
        elif w and w[0] == "property" and in_vertex:
            props.append((w[2], "<" + TYPES[w[1]]))
    rows = np.frombuffer(data, dtype=np.dtype(props), count=n, offset=end)
    return np.stack([rows["x"], rows["y"], rows["z"]], axis=1).astype(np.float64)


def main():
    args = sys.argv[1:]
    out = None
    if "--json" in args:
        i = args.index("--json")
        out = args[i + 1]
        del args[i : i + 2]
    tour, posed = Path(args[0]), Path(args[1])
    clip_fps, first, gt_path = float(args[2]), int(args[3]), Path(args[4])
    frames, _, centres, src, dst, poses = paired_cameras(tour, posed, clip_fps, first)
    fit = umeyama(src, dst)
    s, r, t = fit
    camera_error = float(np.median(residuals(src, dst, fit)))

    dense = read_ply_xyz(tour / "dense/original/dense.ply")
    dense_raw = (s * (r @ dense.T)).T + t
    align = np.loadtxt(posed / "axis_align_matrix.txt")
    gt = read_ply_xyz(gt_path)
    gt_h = np.hstack([gt, np.ones((len(gt), 1))])
    gt_raw = (np.linalg.inv(align) @ gt_h.T).T[:, :3]

    # The vertices the frames see: in view, in front, and at the sensor's depth (5 cm).
    k_color = np.loadtxt(posed / "intrinsic_color.txt")[:3, :3]
    seen = np.zeros(len(gt_raw), dtype=bool)
    for k, pose in poses:
        depth = np.asarray(Image.open(posed / f"{k:05d}.png"), dtype=np.float64) / 1000.0
        h, w = depth.shape
        colour_w, colour_h = Image.open(posed / f"{k:05d}.jpg").size
        cam = np.linalg.inv(pose)
        pc = (cam[:3, :3] @ gt_raw.T).T + cam[:3, 3]
        z = pc[:, 2]
        front = z > 0.1
        uv = (k_color @ pc[front].T).T
        u = uv[:, 0] / uv[:, 2] * w / colour_w
        v = uv[:, 1] / uv[:, 2] * h / colour_h
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        idx = np.flatnonzero(front)[inside]
        d = depth[v[inside].astype(int), u[inside].astype(int)]
        ok = (d > 0) & (np.abs(d - z[idx]) < 0.05)
        seen[idx[ok]] = True

    tol = 0.05
    gt_tree = cKDTree(gt_raw)
    precision = float((gt_tree.query(dense_raw)[0] <= tol).mean()) if len(dense_raw) else 0.0
    dense_tree = cKDTree(dense_raw)
    recall = float((dense_tree.query(gt_raw[seen])[0] <= tol).mean()) if seen.any() else 0.0
    f = 2 * precision * recall / max(precision + recall, 1e-12)
    summary = json.load(open(tour / "dense/original/dense.json"))
    result = {
        "tour": str(tour),
        "frames": len(frames),
        "registered": len(centres),
        "camera_error_m": camera_error,
        "scale": float(s),
        "dense_points": int(len(dense)),
        "gt_vertices_seen": int(seen.sum()),
        "precision_5cm": precision,
        "recall_5cm": recall,
        "f_5cm": f,
        "summary": summary,
    }
    text = json.dumps(result)
    print(text)
    if out:
        Path(out).write_text(text + "\n")


if __name__ == "__main__":
    main()
