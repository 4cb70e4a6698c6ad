#!/usr/bin/env python3
"""Export torchvision's ImageNet ResNet-18 without its classifier to ONNX for OpenCV 4.6.

The paper's encoder phi (App. H): ResNet-18 pretrained on ImageNet-1k, fixed, one 512-d feature
per preprocessed RGB frame. This script replaces `fc` by an identity, so the network ends at
global average pooling + flatten (512-d), exports it to ONNX and then folds away every ONNX
`Identity` node, because OpenCV 4.6's importer rejects Identity nodes whose input is an
initialiser (torch emits them, e.g. for parameters it deduplicates).

Weights are never downloaded: they come from --weights-path (a state_dict .pth) or from
torchvision's cache (TORCH_HOME/hub/checkpoints/resnet18-f37072fd.pth). Needs torch,
torchvision and onnx; if the cv2 module is present the exported file is checked against torch.

    python3 scripts/export_resnet18.py --out models/resnet18_features.onnx
    # then: EncoderSpec{kind="onnx", model_path="models/resnet18_features.onnx"}  -> dim 512

The Identity folding is `fold_identity_nodes`, importable without torch (see
tests/encoder/fold_identity_test.py).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile


def fold_identity_nodes(model) -> int:
    """Removes every Identity node from `model.graph` in place; returns how many were removed.

    Consumers of an Identity's output are rewired to its input. When the Identity's output is a
    graph output (its name is part of the model's interface), the producer of the input is
    renamed instead, so the graph keeps its output name. Subgraphs (If/Loop bodies) are not
    visited: torchvision's ResNet has none.
    """
    graph = model.graph
    removed = 0
    graph_outputs = {o.name for o in graph.output}
    graph_inputs = {i.name for i in graph.input}

    def rename_uses(old: str, new: str) -> None:
        for node in graph.node:
            for k, name in enumerate(node.input):
                if name == old:
                    node.input[k] = new

    changed = True
    while changed:  # chains of Identity nodes fold one link per pass
        changed = False
        for node in list(graph.node):
            if node.op_type != "Identity" or len(node.input) != 1 or len(node.output) != 1:
                continue
            src, dst = node.input[0], node.output[0]
            if dst not in graph_outputs:
                graph.node.remove(node)
                rename_uses(dst, src)
            elif src not in graph_inputs and src not in graph_outputs:
                # Keep the public output name: give it to whatever produces `src`.
                graph.node.remove(node)
                for producer in graph.node:
                    for k, name in enumerate(producer.output):
                        if name == src:
                            producer.output[k] = dst
                for init in graph.initializer:
                    if init.name == src:
                        init.name = dst
                rename_uses(src, dst)
            else:
                continue  # input passed straight to output: nothing to fold into
            gone = src if dst in graph_outputs else dst  # the name that no longer exists
            for vi in list(graph.value_info):
                if vi.name == gone:
                    graph.value_info.remove(vi)
            removed += 1
            changed = True
    return removed


def _cached_weights_path() -> str:
    import torch

    return os.path.join(torch.hub.get_dir(), "checkpoints", "resnet18-f37072fd.pth")


def build_feature_extractor(weights_path: str | None):
    """ResNet-18 with ImageNet weights and fc = Identity, in eval mode. Never downloads."""
    import torch
    import torchvision

    path = weights_path or _cached_weights_path()
    if not os.path.isfile(path):
        sys.exit(
            f"export_resnet18: ImageNet weights not found at '{path}'. Pass --weights-path "
            "with torchvision's resnet18 state_dict (resnet18-f37072fd.pth); this script does "
            "not download."
        )
    model = torchvision.models.resnet18(weights=None)
    state = torch.load(path, map_location="cpu")
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    model.load_state_dict(state)
    model.fc = torch.nn.Identity()
    model.eval()
    return model


def export(out_path: str, opset: int, weights_path: str | None, input_size: int) -> None:
    import onnx
    import torch

    model = build_feature_extractor(weights_path)
    dummy = torch.zeros(1, 3, input_size, input_size)
    out_dir = os.path.dirname(os.path.abspath(out_path))
    os.makedirs(out_dir, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        raw_path = os.path.join(tmp, "raw.onnx")
        torch.onnx.export(
            model,
            dummy,
            raw_path,
            opset_version=opset,
            input_names=["input"],
            output_names=["features"],
            dynamic_axes={"input": {0: "batch"}, "features": {0: "batch"}},
            do_constant_folding=True,
            keep_initializers_as_inputs=False,
        )
        onnx_model = onnx.load(raw_path)
    folded = fold_identity_nodes(onnx_model)
    onnx.checker.check_model(onnx_model)
    onnx_model.doc_string = (
        "torchvision ResNet-18 (ImageNet-1k), fc removed: input 'input' Nx3xHxW RGB "
        "normalised with ImageNet mean/std, output 'features' Nx512"
    )
    onnx.save(onnx_model, out_path)
    print(f"wrote {out_path} (opset {opset}, {folded} Identity node(s) folded)")
    _verify_with_opencv(out_path, model, input_size)


def _verify_with_opencv(path: str, model, input_size: int) -> None:
    """If cv2 is importable, compares OpenCV's output with torch's on a random input."""
    try:
        import cv2
        import numpy as np
        import torch
    except ImportError:
        print("cv2 not available: skipped the OpenCV load check")
        return
    x = np.random.default_rng(0).standard_normal((1, 3, input_size, input_size)).astype(np.float32)
    net = cv2.dnn.readNetFromONNX(path)
    net.setInput(x)
    got = net.forward().reshape(1, -1)
    with torch.no_grad():
        want = model(torch.from_numpy(x)).numpy().reshape(1, -1)
    diff = float(np.abs(got - want).max())
    print(f"OpenCV {cv2.__version__}: output {got.shape[1]}-d, max |opencv - torch| = {diff:.2e}")
    if got.shape != want.shape or diff > 1e-3:
        sys.exit("export_resnet18: OpenCV output differs from torch; do not use this file")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="output .onnx path")
    parser.add_argument("--opset", type=int, default=11, help="ONNX opset (default 11)")
    parser.add_argument(
        "--weights-path",
        default=None,
        help="torchvision resnet18 state_dict (.pth); default: torch hub cache",
    )
    parser.add_argument("--input-size", type=int, default=224, help="dummy input side (224)")
    args = parser.parse_args(argv)
    export(args.out, args.opset, args.weights_path, args.input_size)


if __name__ == "__main__":
    main()
