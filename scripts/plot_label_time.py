#!/usr/bin/env python3
"""Draw the time-to-label curve (accuracy vs simulated minutes, one line per toolset) from the
label_time.csv files that `tourlabel label-time --out DIR` writes. Pillow only.

Usage: plot_label_time.py OUT.png TITLE=DIR/label_time.csv [TITLE=DIR2/label_time.csv ...]
"""
import csv
import sys

from PIL import Image, ImageDraw

COLOURS = [(220, 60, 60), (60, 120, 220), (40, 170, 90), (200, 140, 30), (140, 70, 200), (90, 90, 90)]


def load(path):
    runs = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            runs.setdefault(row["toolset"], []).append((float(row["seconds"]) / 60.0, float(row["accuracy"])))
    return runs


def main():
    out, panels = sys.argv[1], [a.split("=", 1) for a in sys.argv[2:]]
    w, h, pad = 640, 420, 60
    img = Image.new("RGB", (w * len(panels), h), "white")
    draw = ImageDraw.Draw(img)
    for k, (title, path) in enumerate(panels):
        runs = load(path)
        x0 = k * w
        max_min = max((pts[-1][0] for pts in runs.values() if pts), default=1.0) or 1.0
        def to_px(m, a):
            return (x0 + pad + (w - 2 * pad) * m / max_min, h - pad - (h - 2 * pad) * a)
        draw.line([to_px(0, 0), to_px(max_min, 0)], fill="black")
        draw.line([to_px(0, 0), to_px(0, 1)], fill="black")
        for a in (0.25, 0.5, 0.75, 0.95, 1.0):
            y = to_px(0, a)[1]
            draw.line([(x0 + pad, y), (x0 + w - pad, y)], fill=(225, 225, 225))
            draw.text((x0 + 8, y - 6), f"{100 * a:.0f}%", fill="black")
        for t in range(0, 6):
            m = max_min * t / 5
            x = to_px(m, 0)[0]
            draw.text((x - 10, h - pad + 6), f"{m:.0f}", fill="black")
        draw.text((x0 + w // 2 - 60, h - 22), "simulated minutes", fill="black")
        draw.text((x0 + pad, 12), title, fill="black")
        for j, (name, pts) in enumerate(sorted(runs.items())):
            colour = COLOURS[j % len(COLOURS)]
            line = [to_px(0, 0)] + [to_px(m, a) for m, a in pts]
            draw.line(line, fill=colour, width=2)
            draw.text((x0 + pad + 10, 30 + 14 * j), name, fill=colour)
    img.save(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
