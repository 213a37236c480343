#!/usr/bin/env python3
"""How the viewer's colour-blind-safe label palette (src/labels/scheme.rs, `ACCESSIBLE`) was chosen.

Eleven colours (the object labels) are picked from an sRGB grid to maximise the smallest
CIEDE2000 difference between any two of them, and between each of them and three fixed colours:
the viewer's neutral grey for unlabelled points, the light neutral of the background label
(walls and floor, most of a room, so objects stand out) and the dark view background,
in normal vision and in simulated protanopia, deuteranopia and tritanopia (Machado, Oliveira
and Fernandes 2009, severity 1, applied to linear sRGB). Greedy farthest-point start, then
coordinate ascent one colour at a time, and the same from 20 seeded random starts; the best wins. Colours darker than L* 35 or lighter than L* 92 are left
out, so every label is visible on the dark background and none is near white, and so are
colours of chroma C* under 30, so every label reads as a colour, not a grey.

The Rust test labels::scheme::tests::accessible_palette_stays_distinct_for_colour_blind_viewers
computes the same figure (its own CIEDE2000 and simulation) and asserts a floor under it.
Only numpy is needed. Usage: scripts/choose_palette.py [--grid 18]
"""
import argparse

import numpy as np

MACHADO = {
    "protan": [[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216], [-0.003882, -0.048116, 1.051998]],
    "deutan": [[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413], [-0.011820, 0.042940, 0.968881]],
    "tritan": [[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602], [0.004733, 0.691367, 0.303900]],
}
UNLABELLED_GREY = (150, 150, 150)
# The background label (walls, floor: most of a room) is a fixed light neutral, so objects stand out.
BACKGROUND_LABEL = (222, 222, 222)
VIEW_BACKGROUND = (15, 15, 20)


def to_linear(c):
    c = np.asarray(c, dtype=float) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def lab(lin):
    m = np.array([[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750], [0.0193339, 0.1191920, 0.9503041]])
    xyz = lin @ m.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], -1)


def de2000(a, b):
    L1, a1, b1 = a[..., 0], a[..., 1], a[..., 2]
    L2, a2, b2 = b[..., 0], b[..., 1], b[..., 2]
    C1, C2 = np.hypot(a1, b1), np.hypot(a2, b2)
    Cm = (C1 + C2) / 2
    G = 0.5 * (1 - np.sqrt(Cm**7 / (Cm**7 + 25.0**7)))
    a1p, a2p = (1 + G) * a1, (1 + G) * a2
    C1p, C2p = np.hypot(a1p, b1), np.hypot(a2p, b2)
    h1p = np.degrees(np.arctan2(b1, a1p)) % 360
    h2p = np.degrees(np.arctan2(b2, a2p)) % 360
    dLp, dCp = L2 - L1, C2p - C1p
    dh = h2p - h1p
    dh = np.where(dh > 180, dh - 360, np.where(dh < -180, dh + 360, dh))
    dh = np.where(C1p * C2p == 0, 0, dh)
    dHp = 2 * np.sqrt(C1p * C2p) * np.sin(np.radians(dh / 2))
    Lm, Cmp = (L1 + L2) / 2, (C1p + C2p) / 2
    hs = h1p + h2p
    hm = np.where(np.abs(h1p - h2p) > 180, np.where(hs < 360, (hs + 360) / 2, (hs - 360) / 2), hs / 2)
    hm = np.where(C1p * C2p == 0, hs, hm)
    T = 1 - 0.17 * np.cos(np.radians(hm - 30)) + 0.24 * np.cos(np.radians(2 * hm)) + 0.32 * np.cos(np.radians(3 * hm + 6)) - 0.20 * np.cos(np.radians(4 * hm - 63))
    dtheta = 30 * np.exp(-(((hm - 275) / 25) ** 2))
    Rc = 2 * np.sqrt(Cmp**7 / (Cmp**7 + 25.0**7))
    Sl = 1 + 0.015 * (Lm - 50) ** 2 / np.sqrt(20 + (Lm - 50) ** 2)
    Sc, Sh = 1 + 0.045 * Cmp, 1 + 0.015 * Cmp * T
    Rt = -np.sin(np.radians(2 * dtheta)) * Rc
    return np.sqrt((dLp / Sl) ** 2 + (dCp / Sc) ** 2 + (dHp / Sh) ** 2 + Rt * (dCp / Sc) * (dHp / Sh))


def views(rgb):
    """Lab of each colour in normal vision and the three simulations: shape (4, n, 3)."""
    lin = to_linear(rgb)
    out = [lab(lin)]
    for m in MACHADO.values():
        out.append(lab(np.clip(lin @ np.array(m).T, 0, 1)))
    return np.stack(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=18)
    ap.add_argument("--count", type=int, default=11)
    ap.add_argument("--restarts", type=int, default=20, help="seeded random starts beside the greedy one")
    ap.add_argument("--min-chroma", type=float, default=30.0, help="C* floor: labels read as colours, not greys")
    a = ap.parse_args()
    levels = np.linspace(0, 255, a.grid).round()
    grid = np.array(np.meshgrid(levels, levels, levels, indexing="ij")).reshape(3, -1).T
    gv = views(grid)
    chroma = np.hypot(gv[0, :, 1], gv[0, :, 2])
    keep = (gv[0, :, 0] >= 35) & (gv[0, :, 0] <= 92) & (chroma >= a.min_chroma)
    grid, gv = grid[keep], gv[:, keep]
    fixed = views(np.array([UNLABELLED_GREY, BACKGROUND_LABEL, VIEW_BACKGROUND], dtype=float))

    def dist_to(sel_views):
        # smallest difference, over the four visions, from every grid colour to each colour in sel
        return np.min(de2000(gv[:, :, None, :], sel_views[:, None, :, :]), axis=0)

    def score(idx):
        v = np.concatenate([gv[:, idx], fixed], axis=1)
        dd = np.min(de2000(v[:, :, None, :], v[:, None, :, :]), axis=0)
        n = len(idx)
        dd[np.arange(n + 3), np.arange(n + 3)] = np.inf
        dd[n:, n:] = np.inf  # the fixed colours are not ours to move
        return dd.min()

    def ascend(chosen):
        best = score(chosen)
        for _ in range(8):
            improved = False
            for j in range(len(chosen)):
                others = chosen[:j] + chosen[j + 1:]
                ov = np.concatenate([gv[:, others], fixed], axis=1)
                k = int(np.argmax(dist_to(ov).min(axis=1)))
                trial = others[:j] + [k] + others[j:]
                s = score(trial)
                if s > best + 1e-9:
                    chosen, best, improved = trial, s, True
            if not improved:
                break
        return chosen, best

    # start 0: greedy farthest point from the fixed colours; then seeded random starts
    chosen = []
    d = dist_to(fixed).min(axis=1)
    for _ in range(a.count):
        k = int(np.argmax(d))
        chosen.append(k)
        d = np.minimum(d, dist_to(gv[:, [k]]).min(axis=1))
    chosen, best = ascend(chosen)
    rng = np.random.default_rng(7)
    for _ in range(a.restarts):
        c, b = ascend([int(i) for i in rng.choice(len(grid), a.count, replace=False)])
        if b > best:
            chosen, best = c, b
    # order: by hue, for a legend that reads as a colour wheel
    rgb = grid[chosen].astype(int)
    lv = views(rgb)[0]
    objects = list(range(len(rgb)))
    objects.sort(key=lambda i: np.degrees(np.arctan2(lv[i, 2], lv[i, 1])) % 360)
    print(f"smallest CIEDE2000 difference in any vision: {best:.2f}")
    for i in objects:
        print(f"    [{rgb[i][0]}, {rgb[i][1]}, {rgb[i][2]}],")


if __name__ == "__main__":
    main()
