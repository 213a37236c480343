"""Independent writers and checkers for tests/cloud_formats.rs: LAS/LAZ through laspy (+lazrs),
PCD through a small numpy reader/writer (ascii, binary, binary_compressed with its own LZF).

Reference dumps ("ref" files) are little-endian: u64 n, then x y z as f64[n], r g b as u16[n],
label/classification as u32[n].

  las-write OUT VERSION FORMAT N SEED REF   survey-scale LAS/LAZ (extra bytes), dump laspy's read
  las-dump IN REF                           laspy's reading of IN
  las-compare ORIG EXPORTED CLASSES         EXPORTED == ORIG but for classification == CLASSES
  pcd-write OUT ENCODING N SEED REF         x y z rgb label object, numpy
  pcd-compare ORIG EXPORTED CLASSES         every field kept, label == CLASSES
"""

import struct
import sys

import numpy as np


def write_ref(path, x, y, z, r, g, b, label):
    n = len(x)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", n))
        for a, t in ((x, "<f8"), (y, "<f8"), (z, "<f8"), (r, "<u2"), (g, "<u2"), (b, "<u2"),
                     (label, "<u4")):
            f.write(np.asarray(a).astype(t).tobytes())


def read_u32_list(path):
    return np.fromfile(path, dtype="<u4")


# ---------------------------------------------------------------- LAS


def las_write(out, version, fmt, n, seed, ref):
    import laspy

    rng = np.random.default_rng(int(seed))
    n, fmt = int(n), int(fmt)
    header = laspy.LasHeader(point_format=fmt, version=version)
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.array([500000.0, 4000000.0, 0.0])
    header.system_identifier = "tourlabel test"
    header.generating_software = "laspy"
    header.add_extra_dim(laspy.ExtraBytesParams(name="temperature", type=np.float32))
    las = laspy.LasData(header)
    las.x = 500123.0 + rng.uniform(0, 800, n).round(3)
    las.y = 4000456.0 + rng.uniform(0, 600, n).round(3)
    las.z = 95.0 + rng.uniform(0, 40, n).round(3)
    las.intensity = rng.integers(0, 65535, n, dtype=np.uint16)
    las.return_number = np.ones(n, dtype=np.uint8)
    las.number_of_returns = np.ones(n, dtype=np.uint8)
    max_class = 31 if fmt < 6 else 255
    las.classification = rng.integers(0, min(max_class, 20) + 1, n, dtype=np.uint8)
    las.user_data = rng.integers(0, 255, n, dtype=np.uint8)
    las.point_source_id = rng.integers(0, 1000, n, dtype=np.uint16)
    if "gps_time" in las.point_format.dimension_names:
        las.gps_time = rng.uniform(0, 1e6, n)
    if "red" in las.point_format.dimension_names:
        las.red = rng.integers(0, 65535, n, dtype=np.uint16)
        las.green = rng.integers(0, 65535, n, dtype=np.uint16)
        las.blue = rng.integers(0, 65535, n, dtype=np.uint16)
    las.temperature = rng.uniform(-20, 40, n).astype(np.float32)
    las.write(out)
    las_dump(out, ref)


def las_dump(path, ref):
    import laspy

    las = laspy.read(path)
    n = len(las.points)
    names = las.point_format.dimension_names
    zeros = np.zeros(n, dtype=np.uint16)
    r, g, b = ((las.red, las.green, las.blue) if "red" in names else (zeros, zeros, zeros))
    write_ref(ref, np.asarray(las.x), np.asarray(las.y), np.asarray(las.z), r, g, b,
              np.asarray(las.classification))


def fail(msg):
    print(msg, file=sys.stderr)
    sys.exit(1)


def las_compare(orig, exported, classes):
    import laspy

    a, b = laspy.read(orig), laspy.read(exported)
    want = read_u32_list(classes)
    for k in ("version", "point_format", "scales", "offsets", "system_identifier",
              "generating_software", "point_count"):
        va, vb = getattr(a.header, k), getattr(b.header, k)
        if k == "point_format":
            va, vb = va.id, vb.id
        if not np.all(np.asarray(va == vb)):
            fail(f"header {k}: {va} != {vb}")
    if [v.record_id for v in a.header.vlrs] != [v.record_id for v in b.header.vlrs]:
        fail(f"VLRs differ: {a.header.vlrs} vs {b.header.vlrs}")
    if list(a.point_format.dimension_names) != list(b.point_format.dimension_names):
        fail("dimensions differ")
    for name in a.point_format.dimension_names:
        va, vb = np.asarray(a[name]), np.asarray(b[name])
        if name == "classification":
            if not np.array_equal(vb.astype(np.uint32), want):
                bad = np.nonzero(vb.astype(np.uint32) != want)[0][:5]
                fail(f"classification differs at {bad}: {vb[bad]} != {want[bad]}")
        elif not np.array_equal(va, vb):
            fail(f"dimension {name} changed")
    print(f"ok {len(want)} points, {len(list(a.point_format.dimension_names))} dimensions kept")


# ---------------------------------------------------------------- PCD

PCD_FIELDS = [("x", "F", 4, "<f4"), ("y", "F", 4, "<f4"), ("z", "F", 4, "<f4"),
              ("rgb", "F", 4, "<f4"), ("label", "U", 4, "<u4"), ("object", "I", 4, "<i4")]


def lzf_compress_literals(data):
    """LZF with literal runs only (valid LZF; every decoder must take it)."""
    out = bytearray()
    for i in range(0, len(data), 32):
        chunk = data[i:i + 32]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


def lzf_decompress(data, size):
    out = bytearray()
    i = 0
    while i < len(data):
        ctrl = data[i]
        i += 1
        if ctrl < 32:
            out += data[i:i + ctrl + 1]
            i += ctrl + 1
        else:
            length = ctrl >> 5
            if length == 7:
                length += data[i]
                i += 1
            ref = len(out) - ((ctrl & 0x1F) << 8) - data[i] - 1
            i += 1
            for _ in range(length + 2):
                out.append(out[ref])
                ref += 1
    if len(out) != size:
        fail(f"LZF gave {len(out)} bytes, expected {size}")
    return bytes(out)


def pcd_columns(n, seed):
    rng = np.random.default_rng(int(seed))
    r, g, b = (rng.integers(0, 256, n, dtype=np.uint32) for _ in range(3))
    packed = ((r << 16) | (g << 8) | b).astype("<u4").view("<f4")
    return {
        "x": rng.uniform(-5, 5, n).astype(np.float32),
        "y": rng.uniform(-5, 5, n).astype(np.float32),
        "z": rng.uniform(0, 3, n).astype(np.float32),
        "rgb": packed,
        "label": rng.integers(0, 13, n).astype(np.uint32),
        "object": rng.integers(-1, 50, n).astype(np.int32),
    }, (r, g, b)


def pcd_header(n, encoding, fields):
    return ("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
            f"FIELDS {' '.join(f[0] for f in fields)}\n"
            f"SIZE {' '.join(str(f[2]) for f in fields)}\n"
            f"TYPE {' '.join(f[1] for f in fields)}\n"
            f"COUNT {' '.join('1' for _ in fields)}\n"
            f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {encoding}\n")


def pcd_write(out, encoding, n, seed, ref):
    n = int(n)
    cols, (r, g, b) = pcd_columns(n, seed)
    with open(out, "wb") as f:
        f.write(pcd_header(n, encoding, PCD_FIELDS).encode())
        if encoding == "ascii":
            for i in range(n):
                vals = []
                for name, t, _, _ in PCD_FIELDS:
                    v = cols[name][i]
                    vals.append(repr(float(v)) if t == "F" else str(int(v)))
                f.write((" ".join(vals) + "\n").encode())
        elif encoding == "binary":
            rec = np.zeros(n, dtype=[(name, dt) for name, _, _, dt in PCD_FIELDS])
            for name, *_ in PCD_FIELDS:
                rec[name] = cols[name]
            f.write(rec.tobytes())
        else:
            raw = b"".join(cols[name].astype(dt).tobytes() for name, _, _, dt in PCD_FIELDS)
            comp = lzf_compress_literals(raw)
            f.write(struct.pack("<II", len(comp), len(raw)))
            f.write(comp)
    write_ref(ref, cols["x"].astype(np.float64), cols["y"].astype(np.float64),
              cols["z"].astype(np.float64), r, g, b, cols["label"])


def pcd_read(path):
    """A numpy PCD reader for the files these tests write (count 1 per field)."""
    data = open(path, "rb").read()
    header, pos = {}, 0
    while True:
        end = data.index(b"\n", pos)
        line = data[pos:end].decode().strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        header[key] = vals
        if key == "DATA":
            break
    names, sizes, types = header["FIELDS"], header["SIZE"], header["TYPE"]
    n = int(header["POINTS"][0])
    dts = [{"F": "<f", "U": "<u", "I": "<i"}[t] + s for t, s in zip(types, sizes)]
    enc = header["DATA"][0]
    body = data[pos:]
    if enc == "ascii":
        rows = [ln.split() for ln in body.decode().splitlines() if ln.strip()]
        cols = {nm: np.array([float(r[i]) for r in rows]).astype(dt)
                for i, (nm, dt) in enumerate(zip(names, dts))}
        return enc, header, cols
    if enc == "binary":
        rec = np.frombuffer(body[:n * sum(int(s) for s in sizes)],
                            dtype=list(zip(names, dts)))
        return enc, header, {nm: rec[nm].copy() for nm in names}
    comp, raw = struct.unpack("<II", body[:8])
    flat = lzf_decompress(body[8:8 + comp], raw)
    cols, at = {}, 0
    for nm, dt, s in zip(names, dts, sizes):
        cols[nm] = np.frombuffer(flat[at:at + n * int(s)], dtype=dt).copy()
        at += n * int(s)
    return enc, header, cols


def pcd_compare(orig, exported, classes):
    ea, ha, a = pcd_read(orig)
    eb, hb, b = pcd_read(exported)
    want = read_u32_list(classes)
    if ea != eb:
        fail(f"encoding changed: {ea} -> {eb}")
    for k in ("WIDTH", "HEIGHT", "VIEWPOINT", "POINTS"):
        if [float(v) for v in ha[k]] != [float(v) for v in hb[k]]:
            fail(f"header {k}: {ha[k]} != {hb[k]}")
    for nm in a:
        if nm == "label":
            if not np.array_equal(b[nm].astype(np.uint32), want):
                fail("labels differ")
        elif a[nm].dtype != b[nm].dtype or not np.array_equal(a[nm].view(np.uint8),
                                                                 b[nm].view(np.uint8)):
            fail(f"field {nm} changed")
    print(f"ok {len(want)} points, fields {' '.join(a)} kept")


if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    {"las-write": las_write, "las-dump": las_dump, "las-compare": las_compare,
     "pcd-write": pcd_write, "pcd-compare": pcd_compare}[cmd](*args)
