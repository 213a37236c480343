#!/usr/bin/env python3
"""The real-data back-projection benchmark: ScanNet scene0000_00's posed frames in ../shared.

Builds a tour the way a user with known poses would (`tourlabel posed`: a COLMAP-format model
whose points are the ground-truth cloud's and whose tracks come from a depth test, plus a
narration SRT), segments the frames with the real ADE20K model (`tourlabel run` does it once,
cached), runs `tourlabel run --method csail-bp` with each vote setting, scores every result with
`tourlabel eval` (background counted, and ScanNet's rule) and prints a Markdown table.

    scripts/bench_scannet.py                      # all 150 frames
    scripts/bench_scannet.py --first 20 --quick   # the CI subset, a few settings
    TOURLABEL_BIN=target/release/tourlabel scripts/bench_scannet.py --work /tmp/scannet-bench

Only the Python standard library is used; the tourlabel binary does all the work.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
SCENE = SHARED / "data" / "scannet-scene0000_00"
POSED = SCENE / "posed"
GT = SCENE / "scene0000_00_nyu40.ply"
MODEL = SHARED / "models" / "ade20k-deeplabv3-mnv2" / "model.onnx"
LABELS = ["bed", "shelf", "table", "chair", "cabinet", "lamp", "screen", "cloth", "painting",
          "clock", "rug"]

# (name, masks folder, `tourlabel run` flags). "paper" is the paper's rules: argmax votes and
# the per-frame subtitle filter. The defaults row runs with no vote flags at all.
PAPER = ["--paper-rules"]
PROB = PAPER + ["--vote", "probability"]
SETTINGS = [
    ("paper: argmax, frame filter", "csail", PAPER + ["--filter", "frame"]),
    ("argmax, video filter", "csail", PAPER + ["--filter", "video"]),
    ("argmax, no filter", "csail", PAPER + ["--filter", "none"]),
]
for w in ["1.0", "0.5", "0.25", "0.1", "0.05"]:
    SETTINGS.append((f"probability, frame filter, unlabeled weight {w}", "csail",
                     PROB + ["--filter", "frame", "--unlabeled-weight", w]))
SETTINGS.append(("probability, video filter, unlabeled weight 0.1", "csail",
                 PROB + ["--filter", "video", "--unlabeled-weight", "0.1"]))
for w, k, sw in [("0.1", "16", "0.5"), ("0.1", "32", "0.5"), ("0.1", "32", "0.7"),
                 ("0.05", "32", "0.5")]:
    SETTINGS.append((f"probability, frame, weight {w}, smooth {k} x {sw}", "csail",
                     PROB + ["--filter", "frame", "--unlabeled-weight", w, "--smooth", k,
                             "--smooth-weight", sw]))
SETTINGS.append(("flip TTA, paper rules", "csail-flip", PAPER + ["--filter", "frame"]))
SETTINGS.append(("flip TTA, defaults", "csail-flip", []))
SETTINGS.append(("defaults (no vote flags)", "csail", []))
QUICK = {"paper: argmax, frame filter", "defaults (no vote flags)"}


def run(cmd, **kw):
    t = time.monotonic()
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if r.returncode != 0:
        sys.exit(f"failed ({r.returncode}): {' '.join(map(str, cmd))}\n{r.stdout}\n{r.stderr}")
    return r.stdout, time.monotonic() - t


def score(binary, pred, extra):
    out, _ = run([binary, "eval", pred, GT, "--gt-mapping", "nyu40", "--format", "json", *extra])
    return json.loads(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", default="/tmp/tourlabel-bench-scannet")
    ap.add_argument("--first", type=int, help="only the first N frames")
    ap.add_argument("--every", type=int, help="every K-th frame")
    ap.add_argument("--quick", action="store_true", help="only a few settings")
    ap.add_argument("--no-flip", action="store_true", help="skip the flip TTA segmentation")
    ap.add_argument("--json", help="write the rows as JSON here")
    a = ap.parse_args()
    binary = os.environ.get("TOURLABEL_BIN", str(ROOT / "target" / "release" / "tourlabel"))
    for p in [POSED, GT, MODEL, Path(binary)]:
        if not p.exists():
            sys.exit(f"missing {p}")
    work = Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    subset = []
    if a.first:
        subset = ["--first", str(a.first)]
    elif a.every:
        subset = ["--every", str(a.every)]
    model_dir, srt, tour = work / "model", work / "narration.srt", work / "tour"
    if not (model_dir / "points3D.bin").exists():
        out, t = run([binary, "posed", POSED, "--cloud", GT, "--out", model_dir, "--srt", srt,
                      *subset])
        print(out.strip(), f"\n(posed model: {t:.1f} s)", file=sys.stderr)
    if not (tour / "tour.toml").exists():
        run([binary, "new", POSED, "--colmap", model_dir, "--srt", srt, "--out", tour])
    # Segment once per masks folder (cached by the tour; the first run of each pays for it).
    seg_times = {}
    for folder, flip in [("csail", False), ("csail-flip", True)]:
        if a.no_flip and flip:
            continue
        if a.quick and flip:
            continue
        cmd = [binary, "run", tour, "--method", "csail-bp", "--model", MODEL,
               "--csail-segmenter", folder, "--paper-rules", "--filter", "none"]
        if flip:
            cmd.append("--flip")
        _, t = run(cmd)
        seg_times[folder] = t
    rows = []
    for name, folder, flags in SETTINGS:
        if a.quick and name not in QUICK:
            continue
        if folder not in seg_times:
            continue
        _, t = run([binary, "run", tour, "--method", "csail-bp", "--csail-segmenter", folder,
                    *flags])
        pred = tour / "results" / "csail-bp" / "csail-bp.ply"
        summary = json.loads((tour / "results" / "csail-bp" / "summary.json").read_text())
        counted = score(binary, pred, [])
        labelled = sum(n for k, n in summary["label_counts"].items() if k != "unlabeled")
        rows.append({
            "setting": name,
            "flags": " ".join(flags),
            "miou_background": counted.get("miou"),
            "miou_scannet": counted.get("miou_scannet"),
            "accuracy": counted.get("accuracy"),
            "classes": {c["name"]: c.get("iou") for c in counted["classes"]},
            "labelled_share": labelled / max(summary["points"], 1),
            "seconds": t,
        })
        r = rows[-1]
        print(f"{name:<60} mIoU {fmt(r['miou_background'])} (ScanNet rule "
              f"{fmt(r['miou_scannet'])}) labelled {100 * r['labelled_share']:.1f}% {t:.1f} s",
              file=sys.stderr)
    print(f"\nsegmentation (first run, ADE20K on every frame): "
          + ", ".join(f"{k} {v:.0f} s" for k, v in seg_times.items()))
    head = ["setting", "mIoU (bg)", "mIoU (ScanNet)", "labelled"] + LABELS + ["time"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        cells = [r["setting"], fmt(r["miou_background"]), fmt(r["miou_scannet"]),
                 f"{100 * r['labelled_share']:.1f}%"]
        cells += [fmt(r["classes"].get(l)) for l in LABELS]
        cells.append(f"{r['seconds']:.1f} s")
        print("| " + " | ".join(cells) + " |")
    if a.json:
        Path(a.json).write_text(json.dumps({"segmentation_seconds": seg_times, "rows": rows},
                                           indent=1))


def fmt(v):
    return "-" if v is None else f"{100 * v:.1f}"


if __name__ == "__main__":
    main()
