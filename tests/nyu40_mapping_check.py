#!/usr/bin/env python3
"""Independent NYU40 -> final label mapping for tests/eval.rs: parses the label table's
[label] and [nyu40] sections itself (tomllib) and the ScanNet PLY with plyfile, maps with numpy
(NYU40 ids not listed -> 0) and prints JSON: points, unannotated (final 0), background (the label
marked background = true), per_label {final id: count} for every label id of the table, and
nyu40 {nyu40 id: count} of the cloud.

usage: nyu40_mapping_check.py LABELS_TOML PLY
"""
import json
import sys
import tomllib

import numpy as np
from plyfile import PlyData


def main():
    with open(sys.argv[1], "rb") as f:
        table = tomllib.load(f)
    ids = {l["name"]: int(l["id"]) for l in table["label"]}
    background = [int(l["id"]) for l in table["label"] if l.get("background", False)]
    if len(background) != 1:
        sys.exit(f"expected exactly one background label, found {background}")
    lookup = np.zeros(256, dtype=np.int64)
    for nyu, name in table["nyu40"].items():
        lookup[int(nyu)] = ids[name]
    labels = np.asarray(PlyData.read(sys.argv[2])["vertex"]["label"], dtype=np.int64)
    if labels.max() >= 256:
        sys.exit(f"NYU40 label {labels.max()} out of range")
    final = lookup[labels]
    nyu_ids, nyu_counts = np.unique(labels, return_counts=True)
    out = {
        "points": int(final.size),
        "unannotated": int(np.sum(final == 0)),
        "background": int(np.sum(final == background[0])),
        "per_label": {str(i): int(np.sum(final == i)) for i in sorted(ids.values())},
        "nyu40": {str(int(k)): int(v) for k, v in zip(nyu_ids, nyu_counts)},
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
