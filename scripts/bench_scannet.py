#!/usr/bin/env python3
"""The real-data back-projection benchmark: ScanNet scene0000_00's posed frames in ../shared.

Builds a tour the way a user with known poses would (`tourlabel posed`: a COLMAP-format model
whose points are the ground-truth cloud's and whose tracks come from a depth test, plus a
narration SRT), segments the frames with the real ADE20K model (`tourlabel run` does it once,
cached), runs `tourlabel run --method csail-bp` with each vote setting, scores every result with
`tourlabel eval` (background counted, and ScanNet's rule) and prints a Markdown table.

    scripts/bench_scannet.py                      # all 150 frames
    scripts/bench_scannet.py --first 20 --quick   # the CI subset, a few settings
    scripts/bench_scannet.py --skip 75 --first 75 # the second half alone
    scripts/bench_scannet.py --cross-validate     # every setting on frames 0-74 and 75-149:
                                                  # the best on one half reported on the other
    TOURLABEL_BIN=target/release/tourlabel scripts/bench_scannet.py --work /tmp/scannet-bench

Only the Python standard library is used; the tourlabel binary does all the work.
"""

import argparse
import json
import os
import shutil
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
# Segment-level votes (issue 27): the defaults' shares pooled over the model points'
# superpoints at a level, where one label holds a share of the segment's votes.
for level, share in [("0", "0.6"), ("0", "0.8"), ("1", "0.6"), ("1", "0.8"), ("2", "0.6"),
                     ("2", "0.8")]:
    SETTINGS.append((f"defaults + segment votes, level {level}, share {share}", "csail",
                     ["--segment-pool", level, "--segment-share", share]))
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
    ap.add_argument("--skip", type=int, help="skip the first N frames (before --first)")
    ap.add_argument("--masks-from", help="a tour's masks/ folder of the same frames and model "
                                         "to start the segmentation cache from")
    ap.add_argument("--json", help="write the rows as JSON here")
    ap.add_argument("--cross-validate", action="store_true",
                    help="run every setting on frames 0-74 and on 75-149, choose on each half "
                         "and report on the other")
    a = ap.parse_args()
    if a.cross_validate:
        return cross_validate(a)
    masks = Path(a.masks_from) if a.masks_from else None
    rows, seg_times = bench(a, Path(a.work), a.skip, a.first, a.every, masks_from=masks)
    print_table(rows, seg_times)
    if a.json:
        Path(a.json).write_text(json.dumps({"segmentation_seconds": seg_times, "rows": rows},
                                           indent=1))


def bench(a, work, skip, first, every, masks_from=None):
    """Every setting on one frame range; returns the rows and the segmentation times."""
    binary = os.environ.get("TOURLABEL_BIN", str(ROOT / "target" / "release" / "tourlabel"))
    for p in [POSED, GT, MODEL, Path(binary)]:
        if not p.exists():
            sys.exit(f"missing {p}")
    work.mkdir(parents=True, exist_ok=True)
    subset = []
    if skip:
        subset += ["--skip", str(skip)]
    if first:
        subset += ["--first", str(first)]
    elif every:
        subset += ["--every", str(every)]
    model_dir, srt, tour = work / "model", work / "narration.srt", work / "tour"
    if not (model_dir / "points3D.bin").exists():
        out, t = run([binary, "posed", POSED, "--cloud", GT, "--out", model_dir, "--srt", srt,
                      *subset])
        print(out.strip(), f"\n(posed model: {t:.1f} s)", file=sys.stderr)
    if not (tour / "tour.toml").exists():
        run([binary, "new", POSED, "--colmap", model_dir, "--srt", srt, "--out", tour])
    if masks_from and not (tour / "masks").exists():
        # The same frames, model and settings: the other half's masks are this tour's cache.
        shutil.copytree(masks_from, tour / "masks")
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
    return rows, seg_times


def print_table(rows, seg_times):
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


def cross_validate(a):
    """Every setting on each half; the setting with the best mIoU (background counted) on one
    half is reported on the other, both ways, so no figure is chosen on the frames it reports."""
    work = Path(a.work)
    halves = {"0-74": (None, 75), "75-149": (75, 75)}
    results = {}
    masks = Path(a.masks_from) if a.masks_from else None
    for name, (skip, first) in halves.items():
        print(f"\n== frames {name}", file=sys.stderr)
        rows, _ = bench(a, work / f"frames-{name}", skip, first, None, masks_from=masks)
        masks = work / f"frames-{name}" / "tour" / "masks"
        results[name] = {r["setting"]: r for r in rows}
    names = list(halves)
    print("\n| setting | mIoU (bg) on 0-74 | mIoU (bg) on 75-149 | ScanNet rule 0-74 / 75-149 |")
    print("|---|---|---|---|")
    for setting in results[names[0]]:
        a0, a1 = results[names[0]][setting], results[names[1]].get(setting, {})
        print(f"| {setting} | {fmt(a0.get('miou_background'))} | {fmt(a1.get('miou_background'))} "
              f"| {fmt(a0.get('miou_scannet'))} / {fmt(a1.get('miou_scannet'))} |")
    print("\n| chosen on | setting chosen | reported on | mIoU (bg) there | paper rules there | ratio |")
    print("|---|---|---|---|---|---|")
    out = []
    paper = "paper: argmax, frame filter"
    for chosen_on, reported_on in [(names[0], names[1]), (names[1], names[0])]:
        best = max(results[chosen_on].values(), key=lambda r: r["miou_background"] or 0)
        there = results[reported_on][best["setting"]]
        base = results[reported_on][paper]["miou_background"] or 0
        ratio = (there["miou_background"] or 0) / base if base else float("nan")
        print(f"| {chosen_on} | {best['setting']} | {reported_on} | {fmt(there['miou_background'])} "
              f"| {fmt(base)} | {ratio:.2f}x |")
        out.append({"chosen_on": chosen_on, "setting": best["setting"], "reported_on": reported_on,
                    "miou_background": there["miou_background"], "paper_rules": base})
    if a.json:
        Path(a.json).write_text(json.dumps({"halves": results, "cross_validated": out}, indent=1))


def fmt(v):
    return "-" if v is None else f"{100 * v:.1f}"


if __name__ == "__main__":
    main()
