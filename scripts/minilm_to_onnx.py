#!/usr/bin/env python3
"""The project's own converter: a BERT encoder (all-MiniLM-L6-v2) from `model.safetensors` +
`config.json` to an ONNX graph, written with the `onnx` package and numpy only (no torch).

Inputs  `input_ids` [batch, seq] int64, `attention_mask` [batch, seq] int64.
Output  `last_hidden_state` [batch, seq, hidden] float32 (pooling is done by the caller:
        sentence-transformers' mean over the attention mask, then L2 normalisation).

The graph is the Hugging Face `BertModel` forward pass: word + position + token-type(0) embeddings,
LayerNorm, then per layer multi-head self-attention (additive mask on padded keys), residual +
LayerNorm, a GELU (erf) feed-forward, residual + LayerNorm. Positions come from a plain Slice of the
position table (ONNX Runtime 1.32 rejects a Gather over a Range of scalars).

usage: minilm_to_onnx.py MODEL_DIR OUT.onnx
"""

import json
import struct
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

DTYPES = {"F32": np.float32, "I64": np.int64}


def read_safetensors(path):
    """Reads every tensor of a .safetensors file (8-byte LE header length, JSON header, raw data)."""
    with open(path, "rb") as f:
        (n,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(n))
        data = f.read()
    out = {}
    for name, meta in header.items():
        if name == "__metadata__":
            continue
        if meta["dtype"] not in DTYPES:
            raise SystemExit(f"{path}: tensor {name}: unsupported dtype {meta['dtype']}")
        a, b = meta["data_offsets"]
        out[name] = np.frombuffer(data[a:b], dtype=DTYPES[meta["dtype"]]).reshape(meta["shape"])
    return out


class Graph:
    """A small builder over onnx.helper: named initialisers and nodes with fresh output names."""

    def __init__(self):
        self.nodes, self.inits, self.count = [], [], 0

    def const(self, name, array):
        self.inits.append(numpy_helper.from_array(np.asarray(array), name))
        return name

    def op(self, op_type, inputs, **attrs):
        self.count += 1
        out = f"{op_type.lower()}_{self.count}"
        self.nodes.append(helper.make_node(op_type, inputs, [out], **attrs))
        return out


def convert(model_dir, out_path):
    cfg = json.load(open(f"{model_dir}/config.json"))
    w = read_safetensors(f"{model_dir}/model.safetensors")
    hidden, heads = cfg["hidden_size"], cfg["num_attention_heads"]
    head_dim = hidden // heads
    eps = float(cfg["layer_norm_eps"])
    if cfg.get("hidden_act") != "gelu":
        raise SystemExit(f"{model_dir}/config.json: hidden_act: only 'gelu' is supported")
    g = Graph()

    def linear(x, prefix):
        weight = g.const(f"{prefix}.weight_t", w[f"{prefix}.weight"].T.copy())
        bias = g.const(f"{prefix}.bias", w[f"{prefix}.bias"])
        return g.op("Add", [g.op("MatMul", [x, weight]), bias])

    def layer_norm(x, prefix):
        scale = g.const(f"{prefix}.weight", w[f"{prefix}.weight"])
        bias = g.const(f"{prefix}.bias", w[f"{prefix}.bias"])
        return g.op("LayerNormalization", [x, scale, bias], axis=-1, epsilon=eps)

    # Embeddings.
    words = g.op("Gather", [g.const("word_embeddings", w["embeddings.word_embeddings.weight"]), "input_ids"])
    seq_len = g.op(
        "Slice",
        [g.op("Shape", ["input_ids"]), g.const("one_i64", np.array([1], np.int64)),
         g.const("two_i64", np.array([2], np.int64))],
    )
    zero = g.const("zero_i64", np.array([0], np.int64))
    positions = g.op(
        "Slice",
        [g.const("position_embeddings", w["embeddings.position_embeddings.weight"]), zero, seq_len, zero],
    )
    token_type = g.const("token_type_0", w["embeddings.token_type_embeddings.weight"][0])
    x = layer_norm(g.op("Add", [g.op("Add", [words, positions]), token_type]), "embeddings.LayerNorm")

    # Additive attention mask [batch, 1, 1, seq]: 0 on tokens, -1e9 on padding.
    mask = g.op("Cast", ["attention_mask"], to=TensorProto.FLOAT)
    mask = g.op("Unsqueeze", [mask, g.const("axes_1_2", np.array([1, 2], np.int64))])
    mask = g.op("Mul", [g.op("Sub", [g.const("one_f", np.float32(1.0)), mask]),
                        g.const("neg_big", np.float32(-1e9))])

    split_shape = g.const("split_heads", np.array([0, 0, heads, head_dim], np.int64))
    merge_shape = g.const("merge_heads", np.array([0, 0, hidden], np.int64))
    scale = g.const("attn_scale", np.float32(1.0 / np.sqrt(head_dim)))
    sqrt_half = g.const("inv_sqrt2", np.float32(1.0 / np.sqrt(2.0)))
    half = g.const("half", np.float32(0.5))
    one = g.const("one_gelu", np.float32(1.0))

    def heads_of(t):
        return g.op("Transpose", [g.op("Reshape", [t, split_shape])], perm=[0, 2, 1, 3])

    for i in range(cfg["num_hidden_layers"]):
        p = f"encoder.layer.{i}"
        q = heads_of(linear(x, f"{p}.attention.self.query"))
        k = heads_of(linear(x, f"{p}.attention.self.key"))
        v = heads_of(linear(x, f"{p}.attention.self.value"))
        scores = g.op("Mul", [g.op("MatMul", [q, g.op("Transpose", [k], perm=[0, 1, 3, 2])]), scale])
        probs = g.op("Softmax", [g.op("Add", [scores, mask])], axis=-1)
        ctx = g.op("Transpose", [g.op("MatMul", [probs, v])], perm=[0, 2, 1, 3])
        ctx = g.op("Reshape", [ctx, merge_shape])
        attn = linear(ctx, f"{p}.attention.output.dense")
        x = layer_norm(g.op("Add", [attn, x]), f"{p}.attention.output.LayerNorm")
        h = linear(x, f"{p}.intermediate.dense")
        h = g.op("Mul", [g.op("Mul", [h, half]), g.op("Add", [g.op("Erf", [g.op("Mul", [h, sqrt_half])]), one])])
        out = linear(h, f"{p}.output.dense")
        x = layer_norm(g.op("Add", [out, x]), f"{p}.output.LayerNorm")

    g.nodes.append(helper.make_node("Identity", [x], ["last_hidden_state"]))
    graph = helper.make_graph(
        g.nodes,
        "minilm",
        [
            helper.make_tensor_value_info("input_ids", TensorProto.INT64, ["batch", "seq"]),
            helper.make_tensor_value_info("attention_mask", TensorProto.INT64, ["batch", "seq"]),
        ],
        [helper.make_tensor_value_info("last_hidden_state", TensorProto.FLOAT, ["batch", "seq", hidden])],
        g.inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="stovsg")
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, out_path)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    convert(sys.argv[1], sys.argv[2])
