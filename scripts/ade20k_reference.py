#!/usr/bin/env python3
"""Independent reference for the closed-set segmenter (used by tests/segment.rs).

Same pipeline as tourlabel's, written with PIL + numpy + onnxruntime:
  1. PIL Image.resize((513, 513), Image.BILINEAR) of the RGB frame (stretch),
  2. x = pixels / 127.5 - 1 (float32, NHWC),
  3. onnxruntime on the model -> logits [1, 513, 513, 151],
  4. bilinear upsampling of the logits to frame size with half-pixel centres and clamped edges
     (align_corners=False), then argmax over the 151 channels per frame pixel.
Writes the class map as an 8-bit PNG (class ids 0..150).

usage: ade20k_reference.py MODEL.onnx FRAME OUT.png [THREADS]
"""
import sys

import numpy as np
import onnxruntime as ort
from PIL import Image


def axis(n_out, n_in):
    u = np.clip((np.arange(n_out) + 0.5) * n_in / n_out - 0.5, 0, n_in - 1)
    i0 = np.floor(u).astype(np.int64)
    i1 = np.minimum(i0 + 1, n_in - 1)
    return i0, i1, (u - i0).astype(np.float32)


def main():
    model, frame, out = sys.argv[1:4]
    threads = int(sys.argv[4]) if len(sys.argv) > 4 else 0
    opts = ort.SessionOptions()
    if threads:
        opts.intra_op_num_threads = threads
    sess = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])
    img = Image.open(frame).convert("RGB")
    w, h = img.size
    x = np.asarray(img.resize((513, 513), Image.BILINEAR), np.float32) / 127.5 - 1.0
    logits = sess.run(["ResizeBilinear_2"], {"sub_7": x[None]})[0][0]
    gh, gw, _ = logits.shape
    y0, y1, wy = axis(h, gh)
    x0, x1, wx = axis(w, gw)
    classes = np.zeros((h, w), np.uint8)
    for r in range(0, h, 32):
        sl = slice(r, min(r + 32, h))
        rows = logits[y0[sl]] * (1 - wy[sl])[:, None, None] + logits[y1[sl]] * wy[sl][:, None, None]
        full = rows[:, x0] * (1 - wx)[None, :, None] + rows[:, x1] * wx[None, :, None]
        classes[sl] = np.argmax(full, axis=-1).astype(np.uint8)
    Image.fromarray(classes, "L").save(out)


if __name__ == "__main__":
    main()
