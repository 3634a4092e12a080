"""Named sections of a training update, for torch.profiler traces and cheap wall-clock timers.

`section("wm.backward")` marks a region with torch.profiler.record_function (it shows up in a
profiler trace) and, inside `timed_sections()`, adds its wall seconds to a dict. Outside that
the cost is one record_function (microseconds). scripts/bench_moser.py reads the parts of an
update this way.
"""
from __future__ import annotations

import contextlib
import time
from collections import defaultdict
from typing import Iterator

import torch
from torch.profiler import record_function

_totals: dict[str, float] | None = None


@contextlib.contextmanager
def section(name: str) -> Iterator[None]:
    with record_function(name):
        if _totals is None:
            yield
            return
        _sync()
        t0 = time.perf_counter()
        try:
            yield
        finally:
            _sync()
            _totals[name] += time.perf_counter() - t0


@contextlib.contextmanager
def timed_sections() -> Iterator[dict[str, float]]:
    """Collect the wall seconds of every section entered inside (CUDA is synchronised around each)."""
    global _totals
    previous, _totals = _totals, defaultdict(float)
    try:
        yield _totals
    finally:
        _totals = previous


def _sync() -> None:
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        torch.cuda.synchronize()
