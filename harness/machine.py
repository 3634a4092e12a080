"""What this machine computes natively, read without torch: the CPU's flags and whether an NVIDIA
GPU is visible. harness/precision.py decides a run's dtype from them; the dry run plans with them
(reproduce/experiments.py: a variant that resolves to the default's config here is one run)."""
from __future__ import annotations

import functools
from pathlib import Path

CPU_BF16_FLAGS = ("amx_bf16", "avx512_bf16")
"""CPU flags of native bf16 matrix products (AMX tiles, AVX-512 BF16 dot products)."""


@functools.lru_cache(maxsize=1)
def _cpuinfo_flags() -> frozenset[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return frozenset()
    for line in text.splitlines():
        if line.startswith("flags") and ":" in line:
            return frozenset(line.split(":", 1)[1].split())
    return frozenset()


def cpu_flags() -> frozenset[str]:
    """The CPU's feature flags (empty where /proc/cpuinfo is missing, e.g. macOS)."""
    return _cpuinfo_flags()


def nvidia_gpu_visible() -> bool:
    """Whether the NVIDIA driver shows a GPU (/dev/nvidia0 or /proc/driver/nvidia/gpus/*): where it
    does, a run's device 'auto' may be CUDA, whose bf16 support only torch can tell."""
    gpus = Path("/proc/driver/nvidia/gpus")
    return Path("/dev/nvidia0").exists() or (gpus.is_dir() and any(gpus.iterdir()))


def planned_precision(precision: str, device: str) -> str | None:
    """'bf16' or 'fp32': what `precision` of a run on `device` ('auto', 'cpu', 'cuda', ...) computes
    in on this machine, where that is known without torch; None where it is not (auto on a GPU)."""
    if precision != "auto":
        return precision
    if device == "cpu" or (device == "auto" and not nvidia_gpu_visible()):
        return "bf16" if any(flag in cpu_flags() for flag in CPU_BF16_FLAGS) else "fp32"
    return None
