"""Independent numpy reference of all-MiniLM-L6-v2 (BERT encoder + mean pooling + L2 norm),
read from the same model.safetensors, for tests/embed.rs.

usage: embed_reference.py MODEL.safetensors IDS.json OUT.json
IDS.json is a list of token-id lists; OUT.json gets a list of 384-d embeddings.
"""
import json
import struct
import sys

import numpy as np
from scipy.special import erf


def load(path):
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        data = f.read()
    out = {}
    for name, info in header.items():
        if name == "__metadata__" or info["dtype"] != "F32":
            continue
        b, e = info["data_offsets"]
        out[name] = np.frombuffer(data[b:e], dtype="<f4").reshape(info["shape"]).astype(np.float64)
    return out


def layer_norm(x, w, b, eps=1e-12):
    mu = x.mean(-1, keepdims=True)
    var = ((x - mu) ** 2).mean(-1, keepdims=True)
    return (x - mu) / np.sqrt(var + eps) * w + b


def embed(t, ids):
    ids = np.asarray(ids)
    n = len(ids)
    x = (
        t["embeddings.word_embeddings.weight"][ids]
        + t["embeddings.position_embeddings.weight"][:n]
        + t["embeddings.token_type_embeddings.weight"][0]
    )
    x = layer_norm(x, t["embeddings.LayerNorm.weight"], t["embeddings.LayerNorm.bias"])
    heads, d = 12, 32

    def lin(name, v):
        return v @ t[name + ".weight"].T + t[name + ".bias"]

    for l in range(6):
        p = f"encoder.layer.{l}."
        q = lin(p + "attention.self.query", x).reshape(n, heads, d).transpose(1, 0, 2)
        k = lin(p + "attention.self.key", x).reshape(n, heads, d).transpose(1, 0, 2)
        v = lin(p + "attention.self.value", x).reshape(n, heads, d).transpose(1, 0, 2)
        s = q @ k.transpose(0, 2, 1) / np.sqrt(d)
        s = np.exp(s - s.max(-1, keepdims=True))
        s /= s.sum(-1, keepdims=True)
        c = (s @ v).transpose(1, 0, 2).reshape(n, heads * d)
        a = layer_norm(
            lin(p + "attention.output.dense", c) + x,
            t[p + "attention.output.LayerNorm.weight"],
            t[p + "attention.output.LayerNorm.bias"],
        )
        h = lin(p + "intermediate.dense", a)
        h = 0.5 * h * (1.0 + erf(h / np.sqrt(2.0)))
        x = layer_norm(
            lin(p + "output.dense", h) + a,
            t[p + "output.LayerNorm.weight"],
            t[p + "output.LayerNorm.bias"],
        )
    m = x.mean(0)
    return m / np.linalg.norm(m)


def main():
    t = load(sys.argv[1])
    ids = json.load(open(sys.argv[2]))
    out = [embed(t, i).tolist() for i in ids]
    json.dump(out, open(sys.argv[3], "w"))


if __name__ == "__main__":
    main()
