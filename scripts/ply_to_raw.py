#!/usr/bin/env python3
"""A binary little-endian PLY's vertices moved by inv(A) (ScanNet's axis_align_matrix.txt: aligned =
A * raw), written as binary PLY with the same properties; or, with --diagonal-fraction D, print
D metres as a fraction of the cloud's bounding-box diagonal (for `tourlabel eval --transfer`).

    ply_to_raw.py GT.ply axis_align_matrix.txt OUT.ply
    ply_to_raw.py --diagonal-fraction 0.05 CLOUD.ply

Standard library only (the benchmark scripts run without the test venv)."""

import math
import struct
import sys

TYPES = {"float": "f", "float32": "f", "double": "d", "float64": "d", "uchar": "B", "uint8": "B",
         "char": "b", "int8": "b", "ushort": "H", "uint16": "H", "short": "h", "int16": "h",
         "uint": "I", "uint32": "I", "int": "i", "int32": "i"}


def read(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        sys.exit(f"{path}: only binary little-endian PLY is supported here")
    n, props, in_vertex = 0, [], False
    for line in header:
        w = line.split()
        if w[:2] == ["element", "vertex"]:
            n, in_vertex = int(w[2]), True
        elif w and w[0] == "element":
            in_vertex = False
        elif w and w[0] == "property" and in_vertex:
            if w[1] == "list":
                sys.exit(f"{path}: list properties in vertices are not supported here")
            props.append((w[2], TYPES[w[1]]))
    fmt = "<" + "".join(t for _, t in props)
    size = struct.calcsize(fmt)
    rows = [list(struct.unpack_from(fmt, data, end + i * size)) for i in range(n)]
    return header, props, fmt, rows, data[end + n * size:]


def main():
    if sys.argv[1] == "--diagonal-fraction":
        metres, path = float(sys.argv[2]), sys.argv[3]
        _, props, _, rows, _ = read(path)
        names = [p for p, _ in props]
        xyz = [names.index(a) for a in "xyz"]
        lo = [min(r[k] for r in rows) for k in xyz]
        hi = [max(r[k] for r in rows) for k in xyz]
        print(f"{metres / math.dist(lo, hi):.6f}")
        return
    src, align, out = sys.argv[1:4]
    a = [float(v) for v in open(align).read().split("=")[-1].split()]
    m = [a[0:4], a[4:8], a[8:12]]
    # inv of a rigid [R t]: [R^T, -R^T t]
    r = [[m[i][j] for j in range(3)] for i in range(3)]
    t = [m[i][3] for i in range(3)]
    rt = [[r[j][i] for j in range(3)] for i in range(3)]
    header, props, fmt, rows, rest = read(src)
    names = [p for p, _ in props]
    xi, yi, zi = (names.index(c) for c in "xyz")
    with open(out, "wb") as f:
        f.write(("\n".join(header) + "\n").encode("ascii"))
        for row in rows:
            p = [row[xi] - t[0], row[yi] - t[1], row[zi] - t[2]]
            q = [sum(rt[i][j] * p[j] for j in range(3)) for i in range(3)]
            row[xi], row[yi], row[zi] = q
            f.write(struct.pack(fmt, *row))
        f.write(rest)


if __name__ == "__main__":
    main()
