#!/usr/bin/env python3
"""Python onnxruntime baseline for tests/benches/segment.rs: the ADE20K model on kitchen/00.jpg with the
same thread count. Prints the mean per-frame time of
  (a) PIL bilinear resize to 513x513 + x/127.5-1 + session.run, and
  (b) (a) + bilinear upsampling of the logits to frame size + argmax (numpy, as tests/segment.rs's
      reference does), i.e. the same work as tourlabel's segment(),
with the process CPU time of all threads per run beside the wall time (a busy machine inflates
wall time, not CPU time).
usage: bench_segment.py [THREADS] [RUNS]
"""
import os
import sys
import time

import numpy as np
import onnxruntime as ort
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ade20k_reference import axis  # noqa: E402

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
threads = int(sys.argv[1]) if len(sys.argv) > 1 else 2
runs = int(sys.argv[2]) if len(sys.argv) > 2 else 10
opts = ort.SessionOptions()
opts.intra_op_num_threads = threads
sess = ort.InferenceSession(os.path.join(ROOT, "../shared/models/ade20k-deeplabv3-mnv2/model.onnx"), opts,
                            providers=["CPUExecutionProvider"])
img = Image.open(os.path.join(ROOT, "../shared/data/kitchen/00.jpg")).convert("RGB")
w, h = img.size


def infer():
    x = np.asarray(img.resize((513, 513), Image.BILINEAR), np.float32) / 127.5 - 1.0
    return sess.run(["ResizeBilinear_2"], {"sub_7": x[None]})[0][0]


def full():
    logits = infer()
    gh, gw, _ = logits.shape
    y0, y1, wy = axis(h, gh)
    x0, x1, wx = axis(w, gw)
    out = np.zeros((h, w), np.uint8)
    for r in range(0, h, 32):
        sl = slice(r, min(r + 32, h))
        rows = logits[y0[sl]] * (1 - wy[sl])[:, None, None] + logits[y1[sl]] * wy[sl][:, None, None]
        out[sl] = np.argmax(rows[:, x0] * (1 - wx)[None, :, None] + rows[:, x1] * wx[None, :, None], axis=-1)
    return out


infer()
for name, fn in [("resize+normalise+run", infer), ("+upsample+argmax", full)]:
    t = []
    c0 = time.process_time()
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    cpu = (time.process_time() - c0) / runs
    print(f"python onnxruntime {ort.__version__} threads={threads} {name}: mean {np.mean(t)*1000:.0f} ms, "
          f"median {np.median(t)*1000:.0f} ms over {runs} runs; CPU (all threads) {cpu*1000:.0f} ms per run")
