#!/usr/bin/env python3
"""Build the tiny ONNX fixture models of tests/segment.rs (a few KB each, committed).

- clip/: a dense-CLIP stand-in whose outputs are known exactly.
  * vision_model.onnx: pixel_values [1,3,32,32] -> last_hidden_state [1,17,4]: token 0 is a zero
    CLS token; patch token p (8x8 patches, row-major 4x4 grid) is (r, g, b, 1 - r - g - b) of the
    patch's mean colour (inputs are byte/255, clip.toml sets mean 0, std 1). So a pure red patch
    is e1, green e2, blue e3, black e4.
  * visual_projection.npy: 4x4 identity (the visual projection applied to every patch token).
  * text_model.onnx: input_ids [1,16] int64 (+ unused attention_mask) -> text_embeds [1,4] = sum
    of a fixed embedding per token id: "bed</w>" -> e1, "chair</w>" -> e2, "vase</w>" -> e3,
    every other token 0. So "a photo of a bed." embeds as e1.
  * vocab.json / merges.txt: a CLIP-format byte-level BPE vocabulary (256 bytes, 256 bytes+</w>,
    the merges spelling the prompt words, the two special tokens).
  * clip.toml: sizes, no layer norm, threshold 0.5.
- tiny-u8-argmax.onnx + .toml: a closed-set model with another convention: u8 NHWC input
  "image" [1,16,16,3], output "classes" [1,16,16] int64 = argmax over 32 classes of
  (r, g, b) @ W + bias, with red -> class 5, green -> 9, blue -> 20, black -> 0 (bias 100 on
  class 0, so a colour needs a majority of a resampled pixel to win).

- segformer/ and mmseg/: a Hugging Face optimum export and an mmdeploy export of an ADE20K
  segmenter with the real I/O conventions (see segformer_fixture and mmseg_fixture), recognised
  with no description.

Run: .venv/bin/python3 scripts/make_fixture_models.py
"""
import json
import os

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
OUT = os.path.join(ROOT, "tests", "fixtures", "models")
OPSET = [helper.make_opsetid("", 17)]


def save(model, path):
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, path)
    print(path, os.path.getsize(path), "bytes")


def bytes_to_unicode():
    bs = list(range(ord("!"), ord("~") + 1)) + list(range(ord("¡"), ord("¬") + 1)) + list(range(ord("®"), ord("ÿ") + 1))
    cs = bs[:]
    n = 0
    for b in range(256):
        if b not in bs:
            bs.append(b)
            cs.append(256 + n)
            n += 1
    return dict(zip(bs, [chr(c) for c in cs]))


def clip_fixture():
    d = os.path.join(OUT, "clip")
    os.makedirs(d, exist_ok=True)
    # Tokenizer.
    chars = list(bytes_to_unicode().values())
    vocab = {}
    for c in chars:
        vocab[c] = len(vocab)
    for c in chars:
        vocab[c + "</w>"] = len(vocab)
    merges = []
    for word in ["a", "photo", "of", "bed", "chair", "vase"]:
        syms = list(word)
        syms[-1] += "</w>"
        cur = syms[0]
        for s in syms[1:]:
            merges.append(f"{cur} {s}")
            cur = cur + s
            if cur not in vocab:
                vocab[cur] = len(vocab)
    vocab["<|startoftext|>"] = len(vocab)
    vocab["<|endoftext|>"] = len(vocab)
    with open(os.path.join(d, "vocab.json"), "w") as f:
        json.dump(vocab, f)
    with open(os.path.join(d, "merges.txt"), "w") as f:
        f.write("#version: 0.2\n" + "\n".join(merges) + "\n")

    # Text encoder: sum of per-token embeddings.
    table = np.zeros((len(vocab), 4), np.float32)
    table[vocab["bed</w>"], 0] = 1.0
    table[vocab["chair</w>"], 1] = 1.0
    table[vocab["vase</w>"], 2] = 1.0
    graph = helper.make_graph(
        [
            helper.make_node("Gather", ["table", "input_ids"], ["emb"], axis=0),
            helper.make_node("ReduceSum", ["emb", "axes"], ["text_embeds"], keepdims=0),
        ],
        "fixture_text",
        [
            helper.make_tensor_value_info("input_ids", TensorProto.INT64, [1, 16]),
            helper.make_tensor_value_info("attention_mask", TensorProto.INT64, [1, 16]),
        ],
        [helper.make_tensor_value_info("text_embeds", TensorProto.FLOAT, [1, 4])],
        [numpy_helper.from_array(table, "table"), numpy_helper.from_array(np.array([1], np.int64), "axes")],
    )
    save(helper.make_model(graph, opset_imports=OPSET), os.path.join(d, "text_model.onnx"))

    # Image encoder: patch token = (r, g, b, 1 - r - g - b) of the patch mean.
    w = np.array([[1, 0, 0, -1], [0, 1, 0, -1], [0, 0, 1, -1]], np.float32)
    b = np.array([0, 0, 0, 1], np.float32)
    graph = helper.make_graph(
        [
            helper.make_node("AveragePool", ["pixel_values"], ["pooled"], kernel_shape=[8, 8], strides=[8, 8]),
            helper.make_node("Reshape", ["pooled", "shape"], ["flat"]),
            helper.make_node("Transpose", ["flat"], ["tokens_rgb"], perm=[0, 2, 1]),
            helper.make_node("MatMul", ["tokens_rgb", "w"], ["tokens_w"]),
            helper.make_node("Add", ["tokens_w", "b"], ["tokens"]),
            helper.make_node("Concat", ["cls", "tokens"], ["last_hidden_state"], axis=1),
        ],
        "fixture_vision",
        [helper.make_tensor_value_info("pixel_values", TensorProto.FLOAT, [1, 3, 32, 32])],
        [helper.make_tensor_value_info("last_hidden_state", TensorProto.FLOAT, [1, 17, 4])],
        [
            numpy_helper.from_array(np.array([1, 3, 16], np.int64), "shape"),
            numpy_helper.from_array(w, "w"),
            numpy_helper.from_array(b, "b"),
            numpy_helper.from_array(np.zeros((1, 1, 4), np.float32), "cls"),
        ],
    )
    save(helper.make_model(graph, opset_imports=OPSET), os.path.join(d, "vision_model.onnx"))
    np.save(os.path.join(d, "visual_projection.npy"), np.eye(4, dtype=np.float32))
    with open(os.path.join(d, "clip.toml"), "w") as f:
        f.write(
            "# Fixture dense-CLIP folder made by scripts/make_fixture_models.py.\n"
            'name = "fixture-clip"\n\n[vision]\nsize = 32\npatch = 8\nmean = [0.0, 0.0, 0.0]\nstd = [1.0, 1.0, 1.0]\n'
            'projection = "visual_projection.npy"\nlayernorm_weight = ""\nlayernorm_bias = ""\n\n'
            "[text]\ncontext_length = 16\n\n[prompt]\nthreshold = 0.5\n"
        )


def u8_argmax_fixture():
    w = np.zeros((3, 32), np.float32)
    w[0, 5] = 1.0
    w[1, 9] = 1.0
    w[2, 20] = 1.0
    bias = np.zeros(32, np.float32)
    bias[0] = 100.0
    graph = helper.make_graph(
        [
            helper.make_node("Cast", ["image"], ["x"], to=TensorProto.FLOAT),
            helper.make_node("MatMul", ["x", "w"], ["xw"]),
            helper.make_node("Add", ["xw", "bias"], ["logits"]),
            helper.make_node("ArgMax", ["logits"], ["classes"], axis=3, keepdims=0),
        ],
        "fixture_u8_argmax",
        [helper.make_tensor_value_info("image", TensorProto.UINT8, [1, 16, 16, 3])],
        [helper.make_tensor_value_info("classes", TensorProto.INT64, [1, 16, 16])],
        [numpy_helper.from_array(w, "w"), numpy_helper.from_array(bias, "bias")],
    )
    save(helper.make_model(graph, opset_imports=OPSET), os.path.join(OUT, "tiny-u8-argmax.onnx"))
    names = [f"unused {i}" for i in range(32)]
    names[0], names[5], names[9], names[20] = "background", "bed", "armchair", "wall"
    with open(os.path.join(OUT, "tiny-u8-argmax.toml"), "w") as f:
        f.write(
            "# A closed-set model with another convention than the ADE20K one, made by\n"
            "# scripts/make_fixture_models.py: u8 input, argmax class-map output, 32 classes.\n"
            '[model]\nfile = "tiny-u8-argmax.onnx"\nname = "tiny-u8-argmax"\n\n'
            '[input]\nname = "image"\nlayout = "NHWC"\nwidth = 16\nheight = 16\nresize = "stretch"\ndtype = "u8"\n\n'
            '[output]\nname = "classes"\nkind = "class_map"\n\n'
            "[classes]\ncount = 32\nbackground = 0\nnames = " + json.dumps(names) + "\n"
        )


def ade_names():
    """ADE20K's 150 class names (first WordNet name, objectInfo150 order) from assets/labels.toml."""
    import tomllib

    with open(os.path.join(ROOT, "assets", "labels.toml"), "rb") as f:
        classes = tomllib.load(f)["ade20k"]["classes"]
    return [c["names"][0] for c in sorted(classes, key=lambda c: c["index"])]


# Class ids of the two exports below (id = ADE20K index - 1): red -> bed, green -> chair,
# blue -> table, anything else -> wall. A colour wins only when it was normalised with ImageNet's
# mean and std: class score = normalised channel - 2 (a saturated channel normalises to 2.25,
# 2.43, 2.64), the wall's score is 0, so a model fed byte / 255 or byte / 127.5 - 1 sees walls.
BED, TABLE, CHAIR, WALL = 7, 15, 19, 0


def ade_conv_weights():
    w = np.zeros((150, 3, 1, 1), np.float32)
    b = np.full(150, -100.0, np.float32)
    b[WALL] = 0.0
    for k, c in ((BED, 0), (CHAIR, 1), (TABLE, 2)):
        w[k, c, 0, 0] = 1.0
        b[k] = -2.0
    return w, b


def segformer_fixture():
    """segformer/: what `optimum-cli export onnx --task semantic-segmentation` makes of a
    SegFormer: pixel_values [batch, 3, height, width] (dynamic) -> logits [batch, 150, height/4,
    width/4], with the model folder's config.json (id2label, HF's ADE20K names with their stray
    spaces) and preprocessor_config.json (ImageNet mean/std, 64 x 64)."""
    d = os.path.join(OUT, "segformer")
    os.makedirs(d, exist_ok=True)
    w, b = ade_conv_weights()
    graph = helper.make_graph(
        [
            helper.make_node("AveragePool", ["pixel_values"], ["pooled"], kernel_shape=[4, 4], strides=[4, 4]),
            helper.make_node("Conv", ["pooled", "w", "b"], ["logits"]),
        ],
        "fixture_segformer",
        [helper.make_tensor_value_info("pixel_values", TensorProto.FLOAT, ["batch", 3, "height", "width"])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, ["batch", 150, "h4", "w4"])],
        [numpy_helper.from_array(w, "w"), numpy_helper.from_array(b, "b")],
    )
    save(helper.make_model(graph, opset_imports=OPSET), os.path.join(d, "model.onnx"))
    names = ade_names()
    names[BED] = "bed "  # as in nvidia/segformer-*-finetuned-ade-512-512's config.json
    with open(os.path.join(d, "config.json"), "w") as f:
        json.dump({"model_type": "segformer", "id2label": {str(i): n for i, n in enumerate(names)}}, f, indent=1)
    with open(os.path.join(d, "preprocessor_config.json"), "w") as f:
        json.dump({"do_normalize": True, "do_resize": True, "image_mean": [0.485, 0.456, 0.406],
                   "image_std": [0.229, 0.224, 0.225], "size": {"height": 64, "width": 64}}, f, indent=1)


def mmseg_fixture():
    """mmseg/: what mmdeploy's ONNX export of an mmsegmentation ADE20K model looks like:
    input [1, 3, 32, 32] float (mean/std on 0-255 bytes, ImageNet's) -> output [1, 1, 32, 32]
    int64 class map (with_argmax), classes in ADE20K's 150-class order, no names."""
    d = os.path.join(OUT, "mmseg")
    os.makedirs(d, exist_ok=True)
    w, b = ade_conv_weights()
    graph = helper.make_graph(
        [
            helper.make_node("Conv", ["input", "w", "b"], ["seg_logits"]),
            helper.make_node("ArgMax", ["seg_logits"], ["output"], axis=1, keepdims=1),
        ],
        "fixture_mmseg",
        [helper.make_tensor_value_info("input", TensorProto.FLOAT, [1, 3, 32, 32])],
        [helper.make_tensor_value_info("output", TensorProto.INT64, [1, 1, 32, 32])],
        [numpy_helper.from_array(w, "w"), numpy_helper.from_array(b, "b")],
    )
    save(helper.make_model(graph, opset_imports=OPSET), os.path.join(d, "end2end.onnx"))


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    clip_fixture()
    u8_argmax_fixture()
    segformer_fixture()
    mmseg_fixture()
