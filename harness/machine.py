"""What this machine computes natively, read without torch: the CPU's flags and whether an NVIDIA
GPU is visible. harness/precision.py decides a run's dtype from them; the dry run plans with them
(reproduce/experiments.py: a variant that resolves to the default's config here is one run)."""
from __future__ import annotations

import functools
import os
from pathlib import Path

CPU_BF16_FLAGS = ("amx_bf16", "avx512_bf16")
"""CPU flags of native bf16 matrix products (AMX tiles, AVX-512 BF16 dot products)."""
FLAGS_ENV = "REPRODUCE_CPU_BF16_FLAGS"
"""Set (comma-separated, possibly empty) to replace the CPU's bf16 flags in every decision made from
them: `REPRODUCE_CPU_BF16_FLAGS=` makes precision 'auto' plan and compute fp32 as on a CPU without
native bf16 (scripts/check_any_cpu.sh runs the fixture tests so). Other flags are read as they are."""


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
    """The CPU's feature flags (empty where /proc/cpuinfo is missing, e.g. macOS); the bf16 ones
    replaced by $REPRODUCE_CPU_BF16_FLAGS where it is set."""
    flags = _cpuinfo_flags()
    forced = os.environ.get(FLAGS_ENV)
    if forced is None:
        return flags
    chosen = {f.strip() for f in forced.split(",") if f.strip()}
    unknown = chosen - set(CPU_BF16_FLAGS)
    if unknown:
        raise ValueError(f"{FLAGS_ENV}={forced!r} names {', '.join(sorted(unknown))}; it takes a comma-separated "
                         f"subset of {', '.join(CPU_BF16_FLAGS)} (empty: none)")
    return (flags - set(CPU_BF16_FLAGS)) | chosen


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
