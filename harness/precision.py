"""Mixed precision: which dtype the heavy matrix work of an update runs in, decided in one place.

`precision` is 'fp32', 'bf16' or 'auto'. 'auto' picks bf16 where the device computes it
natively: a CUDA GPU of compute capability 8.0 or newer (Ampere on), or a CPU whose
/proc/cpuinfo flags include amx_bf16 or avx512_bf16; fp32 elsewhere. bf16 means
`torch.autocast(device_type, dtype=torch.bfloat16)` around the forward passes of an update:
matrix products and convolutions run in bf16, while parameters, gradients and optimiser states
stay fp32 (autocast casts an fp32 master weight per use), and the callers cast to fp32 before
losses, distributions, KL terms, entropies, log-likelihoods and returns. bf16 has fp32's range,
so no loss scaling is needed.

MOSER's world model and motor actor-critic (and the Dreamer baselines built on them), the SAC of the
DrQ family (harness/sac.py: encoder, critics, actor) and MINE's
statistics network use this module; a new method should too.
"""
from __future__ import annotations

import contextlib
from pathlib import Path

import torch

from harness.config import PRECISIONS
from harness.machine import CPU_BF16_FLAGS, cpu_flags  # noqa: F401 - read here, and by callers from here
_DTYPES = {"fp32": None, "bf16": torch.bfloat16}


def native_bf16(device: torch.device | str) -> bool:
    """Whether `device` computes bf16 matrix products in hardware."""
    device = torch.device(device)
    if device.type == "cuda":
        return torch.cuda.is_available() and torch.cuda.get_device_capability(device)[0] >= 8
    if device.type == "cpu":
        return any(flag in cpu_flags() for flag in CPU_BF16_FLAGS)
    return False


def resolve_precision(name: str, device: torch.device | str) -> torch.dtype | None:
    """The autocast dtype for precision `name` on `device`: torch.bfloat16, or None for fp32."""
    if name not in PRECISIONS:
        raise ValueError(f"precision={name!r} is not one of {', '.join(PRECISIONS)}")
    if name == "auto":
        name = "bf16" if native_bf16(device) else "fp32"
    return _DTYPES[name]


def upcast(t: torch.Tensor) -> torch.Tensor:
    """A bf16/fp16 tensor as fp32 (autograd passes through); any other dtype unchanged."""
    return t.float() if t.dtype in (torch.bfloat16, torch.float16) else t


def precision_name(dtype: torch.dtype | None) -> str:
    """'bf16' or 'fp32' (for logs and env.json)."""
    return "bf16" if dtype == torch.bfloat16 else "fp32"


def autocast(device: torch.device | str, dtype: torch.dtype | None):
    """torch.autocast on `device` in `dtype`, or a do-nothing context for fp32 (dtype None).

    The fp32 path enters no autocast region at all, so it computes exactly what it did before
    mixed precision existed.
    """
    if dtype is None:
        return contextlib.nullcontext()
    return torch.autocast(device_type=torch.device(device).type, dtype=dtype)


def describe(name: str, device: torch.device | str) -> str:
    """One log line: what `name` resolves to on `device`, and why."""
    dtype = resolve_precision(name, device)
    device = torch.device(device)
    if name != "auto":
        why = "as configured"
    elif device.type == "cpu":
        found = [f for f in CPU_BF16_FLAGS if f in cpu_flags()]
        why = f"auto: cpu flags {', '.join(found)}" if found else "auto: the cpu has no amx_bf16/avx512_bf16"
    else:
        why = f"auto: {device.type} {'with' if dtype else 'without'} native bf16"
    return f"{precision_name(dtype)} ({why})"


EMULATED_BF16_SLOWDOWN = "about 18x slower"
"""Measured: one paper-size MOSER update at 2 threads on a 2-core AMD EPYC with AVX2 only (no
AVX-512, no AMX) took 181 s wall in bf16 against 10.1 s in fp32 (scripts/bench_moser.py's make_agent)."""
MACHINE_FLAGS = ("avx2", "avx512f", "avx512_bf16", "amx_bf16")
"""The CPU flags that decide how fast an update runs, recorded with every benchmark."""


def emulated_bf16_warning(name: str, device: torch.device | str) -> str | None:
    """One line when precision `name` asks for bf16 on a CPU that only emulates it; else None."""
    device = torch.device(device)
    if name != "bf16" or device.type != "cpu" or native_bf16(device):
        return None
    return (f"[precision] warning: precision=bf16 on a CPU without native bf16 (no {' or '.join(CPU_BF16_FLAGS)}): "
            f"bf16 is emulated here and runs {EMULATED_BF16_SLOWDOWN} than fp32 (measured on an AVX2-only CPU); "
            "precision=auto or precision=fp32 avoids it. Going ahead as asked.")


def machine_info() -> dict:
    """The machine a benchmark measured: CPU model, the flags that matter, cores and torch version."""
    import os
    import platform

    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and ":" in line:
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu_model": model or platform.processor() or platform.machine(),
            "cpu_flags": {flag: flag in cpu_flags() for flag in MACHINE_FLAGS},
            "cpu_count": os.cpu_count(), "torch": torch.__version__, "platform": platform.platform(),
            "native_bf16_cpu": native_bf16("cpu"),
            "cuda_device": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None}


def bench_precisions(asked: list[str] | None, device: torch.device | str, log=print) -> tuple[str, ...]:
    """The precisions a benchmark measures: the ones asked for; by default fp32, plus bf16 where it is
    native (an emulated bf16 update can take minutes; ask for it with --precisions bf16)."""
    if asked:
        return tuple(asked)
    if native_bf16(device):
        return ("fp32", "bf16")
    log(f"[bench] skipping bf16: this {torch.device(device).type} has no native bf16, so it would be emulated "
        f"({EMULATED_BF16_SLOWDOWN}); give --precisions bf16 to measure it anyway")
    return ("fp32",)
