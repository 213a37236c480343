#!/usr/bin/env python3
"""How far a tour's COLMAP cameras are from the true ones: an independent check (numpy only).

    real_walk_error.py TOUR POSED_DIR CLIP_FPS FIRST_FRAME [--model DIR] [--json OUT]

TOUR is a tour folder (frames.json, colmap/original/reconstruct.json); POSED_DIR holds the walk's
true camera-to-world poses (NNNNN.txt, ScanNet layout); the tour's video was made from the posed
frames FIRST_FRAME, FIRST_FRAME+1, ... at CLIP_FPS, so a tour frame at time t is posed frame
FIRST_FRAME + round(t * CLIP_FPS). Prints one JSON object: registered share, models, points, and
the camera centres' error after the least-squares Sim(3) (Umeyama) of the model's centres to the
true ones: median, mean, and the share within 5 and 10 cm; also the median after a robust fit
(the Sim(3) of the best 3-camera sample, then refitted on its cameras within 10 cm), which shows
a model that is right in part. --model checks that model folder instead of the tour's kept one.
"""
import json
import struct
import sys
from pathlib import Path

import numpy as np


def read_images_bin(path):
    """name -> camera centre (world), from COLMAP's images.bin."""
    centres = {}
    with open(path, "rb") as f:
        (n,) = struct.unpack("<Q", f.read(8))
        for _ in range(n):
            _id, qw, qx, qy, qz, tx, ty, tz, _cam = struct.unpack("<idddddddi", f.read(64))
            name = b""
            while (c := f.read(1)) != b"\0":
                name += c
            (npts,) = struct.unpack("<Q", f.read(8))
            f.seek(24 * npts, 1)
            centres[name.decode()] = centre(qw, qx, qy, qz, tx, ty, tz)
    return centres


def read_images_txt(path):
    centres = {}
    lines = [l for l in open(path) if not l.startswith("#")]
    for line in lines[0::2]:
        p = line.split()
        if len(p) < 10:
            continue
        qw, qx, qy, qz, tx, ty, tz = map(float, p[1:8])
        centres[p[9]] = centre(qw, qx, qy, qz, tx, ty, tz)
    return centres


def centre(qw, qx, qy, qz, tx, ty, tz):
    r = np.array(
        [
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
            [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
            [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)],
        ]
    )
    return -r.T @ np.array([tx, ty, tz])


def umeyama(src, dst):
    """s, R, t with dst ~ s R src + t (least squares)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    u, d, vt = np.linalg.svd(cov)
    sign = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sign[2, 2] = -1
    r = u @ sign @ vt
    var = (xs**2).sum() / len(src)
    s = np.trace(np.diag(d) @ sign) / var if var > 0 else 0.0
    return s, r, mu_d - s * r @ mu_s


def residuals(src, dst, fit):
    s, r, t = fit
    return np.linalg.norm((s * (r @ src.T)).T + t - dst, axis=1)


def robust(src, dst, rng, tries=500, inlier=0.10):
    best = None
    n = len(src)
    if n < 3:
        return None
    for _ in range(tries):
        idx = rng.choice(n, 3, replace=False)
        fit = umeyama(src[idx], dst[idx])
        inl = residuals(src, dst, fit) < inlier
        if best is None or inl.sum() > best.sum():
            best = inl
    if best.sum() < 3:
        return None
    return umeyama(src[best], dst[best])


def kept_model(tour):
    """The tour's reconstruct.json and the folder of the model it kept."""
    rec = json.load(open(tour / "colmap/original/reconstruct.json"))
    model = Path(rec["model_dir"])
    if not model.is_absolute() and not model.exists():
        model = tour / "colmap/original" / model
    return rec, model


def paired_cameras(tour, posed, clip_fps, first, model=None):
    """The tour's frames, its reconstruct.json (a stub for `model`), the model's camera centres
    by image name, and the centres paired with the true ones: (frames, rec, centres, src, dst,
    [(posed index, camera-to-world pose)]). Tour frame at time t is posed frame
    first + round(t * clip_fps); invalid (non-finite) true poses are left out."""
    frames = json.load(open(tour / "frames.json"))["frames"]
    if model is not None:
        rec = {"registered_images": None, "model_dir": str(model)}
    else:
        rec, model = kept_model(tour)
    centres = (
        read_images_bin(model / "images.bin")
        if (model / "images.bin").exists()
        else read_images_txt(model / "images.txt")
    )
    src, dst, poses = [], [], []
    for f in frames:
        stem = Path(f["file"]).stem
        name = next((n for n in centres if Path(n).stem == stem), None)
        if name is None:
            continue
        k = first + int(round(f["timestamp"] * clip_fps))
        pose = np.loadtxt(posed / f"{k:05d}.txt")
        if not np.all(np.isfinite(pose)):
            continue
        src.append(centres[name])
        dst.append(pose[:3, 3])
        poses.append((k, pose))
    return frames, rec, centres, np.array(src), np.array(dst), poses


def main():
    args = sys.argv[1:]
    out = None
    model_arg = None
    if "--model" in args:
        i = args.index("--model")
        model_arg = Path(args[i + 1])
        del args[i : i + 2]
    if "--json" in args:
        i = args.index("--json")
        out = args[i + 1]
        del args[i : i + 2]
    tour, posed, clip_fps, first = Path(args[0]), Path(args[1]), float(args[2]), int(args[3])
    frames, rec, centres, src, dst, _ = paired_cameras(tour, posed, clip_fps, first, model_arg)
    if rec["registered_images"] is None:
        rec["registered_images"] = len(centres)
    result = {
        "frames": len(frames),
        "registered": int(rec["registered_images"]),
        "share": rec["registered_images"] / max(1, len(frames)),
        "models": rec.get("models"),
        "points": rec.get("points"),
        "strategy": rec.get("strategy"),
        "seconds": round(sum(t["seconds"] for t in rec.get("timings", [])), 1),
        "compared": len(src),
    }
    if len(src) >= 3:
        fit = umeyama(src, dst)
        e = residuals(src, dst, fit)
        result.update(
            scale=float(fit[0]),
            median_error_m=float(np.median(e)),
            mean_error_m=float(e.mean()),
            within_5cm=float((e < 0.05).mean()),
            within_10cm=float((e < 0.10).mean()),
        )
        rfit = robust(src, dst, np.random.default_rng(0))
        if rfit is not None:
            er = residuals(src, dst, rfit)
            result.update(
                robust_median_error_m=float(np.median(er)),
                robust_within_10cm=float((er < 0.10).mean()),
            )
    text = json.dumps(result)
    print(text)
    if out:
        Path(out).write_text(text + "\n")


if __name__ == "__main__":
    main()
