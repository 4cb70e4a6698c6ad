#!/usr/bin/env python3
"""Tests scripts/export_resnet18.py:fold_identity_nodes (needs python3-onnx, not torch)."""

import os
import subprocess
import sys
import unittest

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

sys.dont_write_bytecode = True  # keep the source tree clean
HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(HERE, "..", "..", "scripts")
sys.path.insert(0, SCRIPTS)

import export_resnet18  # noqa: E402  (must import without torch)


def conv_graph(identity_chain: int, identity_to_output: bool = False):
    """Conv whose weight passes through `identity_chain` Identity nodes on an initialiser."""
    w = numpy_helper.from_array(np.ones((2, 3, 1, 1), dtype=np.float32), "w0")
    nodes = []
    name = "w0"
    for k in range(identity_chain):
        nodes.append(helper.make_node("Identity", [name], [f"w{k + 1}"], name=f"id{k}"))
        name = f"w{k + 1}"
    conv_out = "conv_out" if identity_to_output else "y"
    nodes.append(helper.make_node("Conv", ["x", name], [conv_out], name="conv", kernel_shape=[1, 1]))
    if identity_to_output:
        nodes.append(helper.make_node("Identity", ["conv_out"], ["y"], name="id_out"))
    graph = helper.make_graph(
        nodes,
        "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 3, 4, 4])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 2, 4, 4])],
        initializer=[w],
        value_info=[helper.make_tensor_value_info("conv_out", TensorProto.FLOAT, [1, 2, 4, 4])]
        if identity_to_output
        else [],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 11)])
    onnx.checker.check_model(model)
    return model


def ops(model):
    return [n.op_type for n in model.graph.node]


class FoldIdentityTest(unittest.TestCase):
    def test_identity_on_initialiser_is_removed_and_consumer_rewired(self):
        model = conv_graph(identity_chain=1)
        self.assertEqual(export_resnet18.fold_identity_nodes(model), 1)
        self.assertNotIn("Identity", ops(model))
        conv = model.graph.node[0]
        self.assertEqual(list(conv.input), ["x", "w0"])
        onnx.checker.check_model(model)

    def test_chain_of_identities_is_removed(self):
        model = conv_graph(identity_chain=3)
        self.assertEqual(export_resnet18.fold_identity_nodes(model), 3)
        self.assertEqual(ops(model), ["Conv"])
        self.assertEqual(list(model.graph.node[0].input), ["x", "w0"])
        onnx.checker.check_model(model)

    def test_identity_producing_graph_output_keeps_output_name(self):
        model = conv_graph(identity_chain=1, identity_to_output=True)
        self.assertEqual(export_resnet18.fold_identity_nodes(model), 2)
        self.assertEqual(ops(model), ["Conv"])
        self.assertEqual(list(model.graph.node[0].output), ["y"])
        self.assertEqual([o.name for o in model.graph.output], ["y"])
        self.assertNotIn("conv_out", [v.name for v in model.graph.value_info])
        onnx.checker.check_model(model)

    def test_graph_without_identity_is_unchanged(self):
        model = conv_graph(identity_chain=0)
        before = model.SerializeToString()
        self.assertEqual(export_resnet18.fold_identity_nodes(model), 0)
        self.assertEqual(model.SerializeToString(), before)

    def test_script_imports_without_torch_and_parses_arguments(self):
        self.assertNotIn("torch", sys.modules)
        out = subprocess.run(
            [sys.executable, os.path.join(SCRIPTS, "export_resnet18.py"), "--help"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for flag in ("--out", "--opset", "--weights-path"):
            self.assertIn(flag, out)
        self.assertIn("default 11", out)


if __name__ == "__main__":
    unittest.main(verbosity=2)
