#!/usr/bin/python3
"""PyTorch 1.13 eager timing of torchvision's ResNet-18 feature extractor (fc = identity) on one
1x3x224x224 input, the peer of bench/onnx_bench.cc (OpenCV dnn on the file exported from the same
architecture). Random weights (the time does not depend on them). Prints JSON.

    /usr/bin/python3 bench/torch_forward_timing.py --threads 1 --seconds 3
"""
import argparse
import json
import time

import torch
import torchvision


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seconds", type=float, default=3.0)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    net = torchvision.models.resnet18(weights=None)
    net.fc = torch.nn.Identity()
    net.eval()
    x = torch.empty(1, 3, 224, 224).uniform_(-2, 2)
    times = []
    with torch.inference_mode():
        net(x)  # warm-up
        end = time.perf_counter() + a.seconds
        while time.perf_counter() < end or len(times) < 5:
            t = time.perf_counter()
            net(x)
            times.append(time.perf_counter() - t)
    times.sort()
    print(json.dumps({"torch_version": torch.__version__, "threads": torch.get_num_threads(), "runs": len(times),
                      "median_ms": times[len(times) // 2] * 1e3, "min_ms": times[0] * 1e3}))


if __name__ == "__main__":
    main()
