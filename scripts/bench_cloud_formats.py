"""Make the 10M-point LAS, LAZ and PCD files for tests/benches/cloud_formats.rs and time laspy
(with the lazrs backend for LAZ) reading the LAS/LAZ ones, scaled x y z included.

  .venv/bin/python3 scripts/bench_cloud_formats.py DIR [N]
then
  TOURLABEL_BENCH_LAS=DIR/bench.las TOURLABEL_BENCH_LAZ=DIR/bench.laz \
  TOURLABEL_BENCH_PCD=DIR/bench.pcd cargo bench --no-default-features --bench cloud_formats
"""

import os
import sys
import time

import laspy
import numpy as np


def make(dirname, n):
    rng = np.random.default_rng(1)
    las_path, laz_path, pcd_path = (os.path.join(dirname, f"bench.{e}") for e in ("las", "laz", "pcd"))
    if not os.path.exists(las_path):
        header = laspy.LasHeader(point_format=7, version="1.4")
        header.scales = np.array([0.001, 0.001, 0.001])
        header.offsets = np.array([500000.0, 4000000.0, 0.0])
        las = laspy.LasData(header)
        las.x = 500000.0 + rng.uniform(0, 1000, n)
        las.y = 4000000.0 + rng.uniform(0, 1000, n)
        las.z = rng.uniform(90, 140, n)
        las.classification = rng.integers(0, 13, n, dtype=np.uint8)
        las.red = rng.integers(0, 65535, n, dtype=np.uint16)
        las.green = rng.integers(0, 65535, n, dtype=np.uint16)
        las.blue = rng.integers(0, 65535, n, dtype=np.uint16)
        las.write(las_path)
        las.write(laz_path, laz_backend=laspy.LazBackend.LazrsParallel)
    if not os.path.exists(pcd_path):
        rec = np.zeros(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<u4"),
                                 ("label", "<u4")])
        rec["x"], rec["y"], rec["z"] = (rng.uniform(0, 10, n) for _ in range(3))
        rec["rgb"] = rng.integers(0, 1 << 24, n)
        rec["label"] = rng.integers(0, 13, n)
        with open(pcd_path, "wb") as f:
            f.write(("VERSION 0.7\nFIELDS x y z rgb label\nSIZE 4 4 4 4 4\nTYPE F F F U U\n"
                     f"COUNT 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
                     f"POINTS {n}\nDATA binary\n").encode())
            f.write(rec.tobytes())
    return las_path, laz_path


def best(name, f, reps=3):
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    print(f"{name:<44} best wall {min(times):6.2f} s")


def laspy_read(path, backend=None):
    las = laspy.read(path, laz_backend=backend) if backend else laspy.read(path)
    return np.asarray(las.x), np.asarray(las.y), np.asarray(las.z), np.asarray(las.classification)


if __name__ == "__main__":
    d = sys.argv[1]
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 10_000_000
    os.makedirs(d, exist_ok=True)
    las_path, laz_path = make(d, n)
    best("laspy bench.las", lambda: laspy_read(las_path))
    best("laspy bench.laz (lazrs, one thread)", lambda: laspy_read(laz_path, laspy.LazBackend.Lazrs))
    best("laspy bench.laz (lazrs parallel)",
         lambda: laspy_read(laz_path, laspy.LazBackend.LazrsParallel))
