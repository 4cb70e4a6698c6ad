#!/usr/bin/env python3
"""Writes the small ONNX models the encoder tests load with OpenCV dnn.

Run with Debian's /usr/bin/python3 (python3-onnx, python3-numpy):

    make_test_models.py tiny_conv --out DIR/tiny_conv.onnx
    make_test_models.py identity --out DIR/identity.onnx --folded-out DIR/identity_folded.onnx

tiny_conv: input 'input' (N x 3 x H x W) -> Conv (node 'conv1', 4 filters 3x3, pad 1, stride 1)
-> GlobalAveragePool ('gap1') -> Flatten ('flatten1') -> output 'features' (N x 4).
Weights: W[o, c, i, j] = ((o*27 + c*9 + i*3 + j) % 7 - 3) / 10, bias[o] = 0.05 * (o + 1) - 0.1;
the C++ test recomputes the same formula independently.

identity: the same network, but the Conv weight reaches the Conv through an Identity node on
the initialiser (what torch.onnx emits and OpenCV 4.6 rejects); --folded-out also writes the
version folded by scripts/export_resnet18.py:fold_identity_nodes.
"""

import argparse
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

sys.dont_write_bytecode = True  # keep the source tree clean
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "scripts"))


def conv_weights():
    w = np.zeros((4, 3, 3, 3), dtype=np.float32)
    for o in range(4):
        for c in range(3):
            for i in range(3):
                for j in range(3):
                    w[o, c, i, j] = ((o * 27 + c * 9 + i * 3 + j) % 7 - 3) / 10.0
    b = np.array([0.05 * (o + 1) - 0.1 for o in range(4)], dtype=np.float32)
    return w, b


def build(with_identity: bool):
    w, b = conv_weights()
    weight_name = "conv1.weight.raw" if with_identity else "conv1.weight"
    inits = [numpy_helper.from_array(w, weight_name), numpy_helper.from_array(b, "conv1.bias")]
    nodes = []
    if with_identity:
        nodes.append(helper.make_node("Identity", [weight_name], ["conv1.weight"], name="id_w"))
    nodes += [
        helper.make_node(
            "Conv",
            ["input", "conv1.weight", "conv1.bias"],
            ["conv_out"],
            name="conv1",
            kernel_shape=[3, 3],
            pads=[1, 1, 1, 1],
            strides=[1, 1],
        ),
        helper.make_node("GlobalAveragePool", ["conv_out"], ["pooled"], name="gap1"),
        helper.make_node("Flatten", ["pooled"], ["features"], name="flatten1", axis=1),
    ]
    graph = helper.make_graph(
        nodes,
        "tiny_conv",
        [helper.make_tensor_value_info("input", TensorProto.FLOAT, ["N", 3, "H", "W"])],
        [helper.make_tensor_value_info("features", TensorProto.FLOAT, ["N", 4])],
        initializer=inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 11)])
    model.ir_version = 6  # readable by OpenCV 4.6's bundled protobuf schema
    onnx.checker.check_model(model)
    return model


def save_atomic(model, path):
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = f"{path}.tmp{os.getpid()}"
    onnx.save(model, tmp)
    os.replace(tmp, path)  # concurrent test processes never see a half-written file


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("kind", choices=["tiny_conv", "identity"])
    parser.add_argument("--out", required=True)
    parser.add_argument("--folded-out")
    args = parser.parse_args()
    if args.kind == "tiny_conv":
        save_atomic(build(with_identity=False), args.out)
        return
    model = build(with_identity=True)
    save_atomic(model, args.out)
    if args.folded_out:
        from export_resnet18 import fold_identity_nodes

        removed = fold_identity_nodes(model)
        if removed != 1 or any(n.op_type == "Identity" for n in model.graph.node):
            sys.exit(f"make_test_models: folding removed {removed} Identity node(s), expected 1")
        onnx.checker.check_model(model)
        save_atomic(model, args.folded_out)


if __name__ == "__main__":
    main()
