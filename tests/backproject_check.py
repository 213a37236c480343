#!/usr/bin/env python3
"""Independent back-projection for tests/backproject_colmap.rs: COLMAP's text export
(cameras.txt, images.txt, points3D.txt) + label-map PNGs (8-bit grey, <image stem>.png),
the documented default rules (pixel = floor(x * map_w / cam_w); unlabeled pixels vote; no
subtitle filter; majority, ties noted). Prints JSON {point3D_id: [label, tied, n_votes]}.
"""
import json
import math
import os
import sys

import numpy as np
from PIL import Image


def main():
    model, masks = sys.argv[1], sys.argv[2]
    cams = {}
    for line in open(os.path.join(model, "cameras.txt")):
        if line.startswith("#") or not line.strip():
            continue
        f = line.split()
        cams[int(f[0])] = (int(f[2]), int(f[3]))
    images = {}
    lines = [l for l in open(os.path.join(model, "images.txt")) if not l.startswith("#")]
    for i in range(0, len(lines) - 1, 2):
        head = lines[i].split()
        if not head:
            continue
        image_id, cam_id, name = int(head[0]), int(head[8]), head[9]
        pts = lines[i + 1].split()
        xy = [(float(pts[k]), float(pts[k + 1])) for k in range(0, len(pts), 3)]
        path = os.path.join(masks, os.path.splitext(name)[0] + ".png")
        lab = np.array(Image.open(path)) if os.path.exists(path) else None
        images[image_id] = (cams[cam_id], xy, lab)
    out = {}
    for line in open(os.path.join(model, "points3D.txt")):
        if line.startswith("#") or not line.strip():
            continue
        f = line.split()
        pid = int(f[0])
        track = f[8:]
        votes = {}
        for k in range(0, len(track), 2):
            (cw, ch), xy, lab = images[int(track[k])]
            if lab is None:
                continue
            x, y = xy[int(track[k + 1])]
            mh, mw = lab.shape
            col, row = math.floor(x * mw / cw), math.floor(y * mh / ch)
            if 0 <= col < mw and 0 <= row < mh:
                l = int(lab[row, col])
                votes[l] = votes.get(l, 0) + 1
        if not votes:
            out[pid] = [0, False, 0]
            continue
        best = max(votes.values())
        winners = sorted(l for l, c in votes.items() if c == best)
        out[pid] = [winners[0], len(winners) > 1, sum(votes.values())]
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
