"""GPU benchmark: MOSER's training update in fp32 and bf16 on CUDA, side by side (not a test).

The same measurements and JSON as scripts/bench_moser.py (interleaved repetitions, medians,
per-part breakdown with CUDA synchronised around each part, speed-up ratios), on the first CUDA device,
without collection (rendering is the env layer's business). Takes well under 5 minutes on one
recent GPU. Saves results/bench/moser_gpu.json. Refuses, with exit code 2, where there is no CUDA.

    python scripts/bench_gpu.py [--presets paper small] [--updates 5]
"""
from __future__ import annotations

import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_moser  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    if not torch.cuda.is_available():
        print("bench_gpu: no CUDA device is available (torch.cuda.is_available() is False, torch "
              f"{torch.__version__}); run scripts/bench_moser.py for the CPU benchmark", file=sys.stderr)
        return 2
    torch.backends.cudnn.benchmark = True  # fixed shapes: let cuDNN pick its fastest kernels
    args = list(sys.argv[1:] if argv is None else argv)
    if "--collect-steps" not in args:
        args += ["--collect-steps", "0"]
    if "--updates" not in args:
        args += ["--updates", "5"]
    return bench_moser.main(args, device_kind="cuda", default_out="results/bench/moser_gpu.json")


if __name__ == "__main__":
    raise SystemExit(main())
