#!/usr/bin/env python3
"""Writes a tiny CLIP-like model pair and numpy's reference outputs, for the ONNX image encoder's
test (tests/tests/e2e/learned_encoders.rs). Seeded: the same files every run.

OUT/image.onnx   input `pixels` [1, 3, 24, 32] float32 -> output `embedding` [1, 16]:
                 8x8 patches (a ViT-style patchify), a linear layer + tanh per patch, the mean
                 over patches, a linear projection.
OUT/text.onnx    inputs `tokens`, `mask` [1, L] int64 -> output `text_embedding` [1, 16]:
                 token embeddings, the mean over the mask, a linear projection.
OUT/tokenizer.json  a word-level tokenizer (lower-case, whitespace) over a small vocabulary.
OUT/clip.toml    the encoder configuration (non-default names, size, mean/std, padding).
OUT/reference.json  an RGB image, a mask, and the expected L2-normalised embeddings of the masked
                 crop and of a few phrases, computed here with numpy (float64), following the
                 preprocessing documented in perception/src/learned/clip.rs.

usage: gen_tiny_clip.py OUT_DIR
"""

import json
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

H, W, P, D_PATCH, D = 24, 32, 8, 24, 16
MEAN = [0.5, 0.45, 0.4]
STD = [0.25, 0.3, 0.2]
PADDING = 0.15
TEXT_LENGTH = 8
VOCAB = ["[PAD]", "[UNK]", "a", "the", "red", "blue", "mug", "coffee", "cup", "orange", "citrus",
         "banana", "fruit", "bowl", "tray", "block", "hand", "on", "in", "pick", "up"]


def image_model(rng):
    w1 = rng.normal(0, 0.1, (3 * P * P, D_PATCH)).astype(np.float32)
    b1 = rng.normal(0, 0.1, (D_PATCH,)).astype(np.float32)
    w2 = rng.normal(0, 0.3, (D_PATCH, D)).astype(np.float32)
    b2 = rng.normal(0, 0.1, (D,)).astype(np.float32)
    inits = [numpy_helper.from_array(a, n) for a, n in [
        (w1, "w1"), (b1, "b1"), (w2, "w2"), (b2, "b2"),
        (np.array([1, 3, H // P, P, W // P, P], np.int64), "split"),
        (np.array([1, (H // P) * (W // P), 3 * P * P], np.int64), "patches")]]
    nodes = [
        helper.make_node("Reshape", ["pixels", "split"], ["s"]),
        helper.make_node("Transpose", ["s"], ["t"], perm=[0, 2, 4, 1, 3, 5]),
        helper.make_node("Reshape", ["t", "patches"], ["p"]),
        helper.make_node("MatMul", ["p", "w1"], ["m1"]),
        helper.make_node("Add", ["m1", "b1"], ["a1"]),
        helper.make_node("Tanh", ["a1"], ["h"]),
        helper.make_node("ReduceMean", ["h"], ["pooled"], axes=[1], keepdims=0),
        helper.make_node("MatMul", ["pooled", "w2"], ["m2"]),
        helper.make_node("Add", ["m2", "b2"], ["embedding"]),
    ]
    graph = helper.make_graph(
        nodes, "tiny_clip_image",
        [helper.make_tensor_value_info("pixels", TensorProto.FLOAT, [1, 3, H, W])],
        [helper.make_tensor_value_info("embedding", TensorProto.FLOAT, [1, D])], inits)

    def forward(x):
        s = x.reshape(1, 3, H // P, P, W // P, P).transpose(0, 2, 4, 1, 3, 5)
        p = s.reshape(1, -1, 3 * P * P)
        h = np.tanh(p @ w1.astype(np.float64) + b1)
        return h.mean(axis=1) @ w2.astype(np.float64) + b2
    return graph, forward


def text_model(rng):
    emb = rng.normal(0, 0.5, (len(VOCAB), D_PATCH)).astype(np.float32)
    proj = rng.normal(0, 0.3, (D_PATCH, D)).astype(np.float32)
    inits = [numpy_helper.from_array(emb, "emb"), numpy_helper.from_array(proj, "proj")]
    nodes = [
        helper.make_node("Gather", ["emb", "tokens"], ["e"]),
        helper.make_node("Cast", ["mask"], ["mf"], to=TensorProto.FLOAT),
        helper.make_node("Unsqueeze", ["mf", "axis2"], ["m3"]),
        helper.make_node("Mul", ["e", "m3"], ["em"]),
        helper.make_node("ReduceSum", ["em", "axis1"], ["sum"], keepdims=0),
        helper.make_node("ReduceSum", ["mf", "axis1"], ["count"], keepdims=1),
        helper.make_node("Div", ["sum", "count"], ["mean"]),
        helper.make_node("MatMul", ["mean", "proj"], ["text_embedding"]),
    ]
    inits += [numpy_helper.from_array(np.array([2], np.int64), "axis2"),
              numpy_helper.from_array(np.array([1], np.int64), "axis1")]
    graph = helper.make_graph(
        nodes, "tiny_clip_text",
        [helper.make_tensor_value_info("tokens", TensorProto.INT64, [1, "len"]),
         helper.make_tensor_value_info("mask", TensorProto.INT64, [1, "len"])],
        [helper.make_tensor_value_info("text_embedding", TensorProto.FLOAT, [1, D])], inits)

    def forward(ids):
        return emb.astype(np.float64)[ids].mean(axis=0) @ proj.astype(np.float64)
    return graph, forward


def preprocess(rgb, mask):
    """perception/src/learned/clip.rs::preprocess, in numpy."""
    h, w, _ = rgb.shape
    vs, us = np.nonzero(mask)
    u0, u1, v0, v1 = us.min(), us.max(), vs.min(), vs.max()
    pad_u, pad_v = int(np.float32(PADDING) * (u1 - u0 + 1)), int(np.float32(PADDING) * (v1 - v0 + 1))
    x0, y0 = max(u0 - pad_u, 0), max(v0 - pad_v, 0)
    x1, y1 = min(u1 + pad_u, w - 1), min(v1 + pad_v, h - 1)
    crop = rgb[y0:y1 + 1, x0:x1 + 1].astype(np.float64)
    inside = mask[y0:y1 + 1, x0:x1 + 1]
    crop[~inside] = np.array(MEAN, np.float32).astype(np.float64) * 255.0
    ch, cw = crop.shape[:2]

    def axis(n_in, n_out):
        s = np.clip((np.arange(n_out) + 0.5) * n_in / n_out - 0.5, 0, n_in - 1)
        i0 = np.floor(s).astype(int)
        return i0, np.minimum(i0 + 1, n_in - 1), s - i0
    ya, yb, fy = axis(ch, H)
    xa, xb, fx = axis(cw, W)
    top = crop[ya][:, xa] * (1 - fx)[None, :, None] + crop[ya][:, xb] * fx[None, :, None]
    bottom = crop[yb][:, xa] * (1 - fx)[None, :, None] + crop[yb][:, xb] * fx[None, :, None]
    v = (top * (1 - fy)[:, None, None] + bottom * fy[:, None, None]) / 255.0
    mean = np.array(MEAN, np.float32).astype(np.float64)
    std = np.array(STD, np.float32).astype(np.float64)
    return ((v - mean) / std).transpose(2, 0, 1)[None].astype(np.float32)


def unit(v):
    v = np.asarray(v, np.float64).reshape(-1)
    return (v / np.linalg.norm(v)).tolist()


def save(graph, path):
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="stovsg")
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, path)


def main(out):
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(7)
    img_graph, img_forward = image_model(rng)
    txt_graph, txt_forward = text_model(rng)
    save(img_graph, f"{out}/image.onnx")
    save(txt_graph, f"{out}/text.onnx")
    tokenizer = {
        "version": "1.0", "truncation": None, "padding": None, "added_tokens": [],
        "normalizer": {"type": "Lowercase"}, "pre_tokenizer": {"type": "Whitespace"},
        "post_processor": None, "decoder": None,
        "model": {"type": "WordLevel", "vocab": {w: i for i, w in enumerate(VOCAB)}, "unk_token": "[UNK]"},
    }
    json.dump(tokenizer, open(f"{out}/tokenizer.json", "w"), indent=1)
    with open(f"{out}/clip.toml", "w") as f:
        f.write(
            '# The tiny CLIP-like test model (scripts/gen_tiny_clip.py).\n'
            'name = "tiny-clip"\nimage_model = "image.onnx"\nimage_input = "pixels"\n'
            'image_output = "embedding"\n'
            f"size = [{H}, {W}]\nmean = {MEAN}\nstd = {STD}\ncrop_padding = {PADDING}\n"
            'text_model = "text.onnx"\ntokenizer = "tokenizer.json"\ntext_input = "tokens"\n'
            f'text_mask_input = "mask"\ntext_output = "text_embedding"\ntext_length = {TEXT_LENGTH}\n')
    # A 40x30 image with a red-ish blob on noise; the mask is the blob.
    ih, iw = 30, 40
    rgb = rng.integers(0, 256, (ih, iw, 3), dtype=np.uint8)
    yy, xx = np.mgrid[0:ih, 0:iw]
    mask = (xx - 22) ** 2 / 81 + (yy - 13) ** 2 / 36 <= 1.0
    rgb[mask] = (np.array([200, 40, 30]) + rng.integers(-20, 20, (mask.sum(), 3))).clip(0, 255)
    image = {"width": iw, "height": ih, "rgb": rgb.reshape(-1).tolist(),
             "mask": np.flatnonzero(mask.reshape(-1)).tolist(),
             "pixels": preprocess(rgb, mask).reshape(-1).tolist(),
             "embedding": unit(img_forward(preprocess(rgb, mask).astype(np.float64)))}
    texts = []
    for phrase in ["red mug", "the coffee cup", "citrus fruit on the tray", "a xylophone"]:
        ids = [VOCAB.index(t) if t in VOCAB else VOCAB.index("[UNK]") for t in phrase.lower().split()]
        texts.append({"text": phrase, "ids": ids, "embedding": unit(txt_forward(np.array(ids)))})
    json.dump({"image": image, "texts": texts}, open(f"{out}/reference.json", "w"))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    main(sys.argv[1])
