#!/usr/bin/env python3
"""Torch's side of tests/encoder/resnet18_torch_test.cc.

Builds torchvision's ResNet-18 with untrained weights (scripts/export_resnet18.py
--random-init SEED), exports it to ONNX with that script's own export function, and writes
torch's 512-d features for the frames it is given, so the test can compare the product's ONNX
encoder (OpenCV dnn) with torch on the same weights and the same pixels.

    resnet18_reference.py --seed 0 --onnx OUT.onnx --side 224 --features OUT.f32 a.rgb b.rgb

Each frame is raw RGB uint8, side x side x 3, row-major. The input is normalised as the
product's encoder does it: (value / 255 - mean) / std per channel with ImageNet's mean and std.
The features file is float32 little-endian, one row of 512 per frame. Run with Debian's python3
(python3-torch, python3-torchvision, python3-onnx).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys

MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)


def load_export_module():
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.path.join(here, "..", "..", "scripts", "export_resnet18.py")
    spec = importlib.util.spec_from_file_location("export_resnet18", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--onnx", required=True)
    parser.add_argument("--side", type=int, required=True)
    parser.add_argument("--features", required=True)
    parser.add_argument("frames", nargs="+")
    args = parser.parse_args()

    import numpy as np
    import torch

    export_resnet18 = load_export_module()
    model = export_resnet18.build_feature_extractor(None, args.seed)
    export_resnet18.export(model, args.onnx, 11, args.side, f"random init, seed {args.seed}")

    s = args.side
    batch = np.empty((len(args.frames), 3, s, s), dtype=np.float32)
    for i, path in enumerate(args.frames):
        raw = np.fromfile(path, dtype=np.uint8)
        if raw.size != s * s * 3:
            sys.exit(f"resnet18_reference: {path} has {raw.size} bytes, expected {s * s * 3}")
        rgb = raw.reshape(s, s, 3).astype(np.float32) / np.float32(255)
        for c in range(3):
            batch[i, c] = (rgb[:, :, c] - np.float32(MEAN[c])) / np.float32(STD[c])
    with torch.no_grad():
        features = model(torch.from_numpy(batch)).numpy().astype("<f4")
    features.tofile(args.features)
    print(f"torch {torch.__version__}: {features.shape[0]} x {features.shape[1]} features, "
          f"max |value| {float(np.abs(features).max()):.4g}")


if __name__ == "__main__":
    main()
