#!/usr/bin/env python3
"""Export torchvision's ImageNet ResNet-18 without its classifier to ONNX for OpenCV 4.6.

The paper's encoder phi (App. H): ResNet-18 pretrained on ImageNet-1k, fixed, one 512-d feature
per preprocessed RGB frame. This script replaces `fc` by an identity, so the network ends at
global average pooling + flatten (512-d), exports it to ONNX and then folds away every ONNX
`Identity` node, because OpenCV 4.6's importer rejects Identity nodes whose input is an
initialiser (torch emits them, e.g. for parameters it deduplicates).

Weights are never downloaded: they come from --weights-path (a state_dict .pth) or from
torchvision's cache (TORCH_HOME/hub/checkpoints/resnet18-f37072fd.pth); --random-init SEED
exports the architecture with untrained weights (tests, benchmarks). Needs torch, torchvision
and onnx (Debian: python3-torch, python3-torchvision, python3-onnx; run with /usr/bin/python3);
if the cv2 module is present the exported file is checked against torch.
tests/encoder/resnet18_torch_test.cc checks the product's ONNX encoder against torch.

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


def build_feature_extractor(weights_path: str | None, random_init_seed: int | None = None):
    """ResNet-18 with fc = Identity, in eval mode. Never downloads.

    Weights: ImageNet from `weights_path` (or torchvision's cache), or, with `random_init_seed`,
    torchvision's own random initialisation after torch.manual_seed(seed) — features that mean
    nothing, for tests and benchmarks that need the architecture and not the weights.
    """
    import torch
    import torchvision

    if random_init_seed is not None:
        torch.manual_seed(random_init_seed)
    model = torchvision.models.resnet18(weights=None)
    if random_init_seed is None:
        path = weights_path or _cached_weights_path()
        if not os.path.isfile(path):
            sys.exit(
                f"export_resnet18: ImageNet weights not found at '{path}'. Pass --weights-path "
                "with torchvision's resnet18 state_dict (resnet18-f37072fd.pth), or --random-init "
                "SEED for untrained weights; this script does not download."
            )
        state = torch.load(path, map_location="cpu")
        if isinstance(state, dict) and "state_dict" in state:
            state = state["state_dict"]
        model.load_state_dict(state)
    model.fc = torch.nn.Identity()
    model.eval()
    return model


def export(model, out_path: str, opset: int, input_size: int, weights: str) -> None:
    """Writes `model` (from build_feature_extractor) to `out_path` as ONNX without Identity nodes."""
    import onnx
    import torch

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
        f"torchvision ResNet-18 ({weights}), fc removed: input 'input' Nx3xHxW RGB "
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
    parser.add_argument(
        "--random-init",
        type=int,
        default=None,
        metavar="SEED",
        help="untrained weights (torchvision's initialisation, seeded): for tests and benchmarks",
    )
    parser.add_argument("--input-size", type=int, default=224, help="dummy input side (224)")
    args = parser.parse_args(argv)
    if args.random_init is not None and args.weights_path:
        parser.error("give --weights-path or --random-init, not both")
    model = build_feature_extractor(args.weights_path, args.random_init)
    weights = "ImageNet-1k" if args.random_init is None else f"random init, seed {args.random_init}"
    export(model, args.out, args.opset, args.input_size, weights)


if __name__ == "__main__":
    main()
