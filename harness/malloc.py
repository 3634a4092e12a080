"""Keep freed CPU memory in the process for reuse (glibc malloc settings).

A paper-size update allocates and frees several GB of activations. glibc serves blocks above
32 MB with fresh mmap pages and returns them to the kernel on free, so every update page-faults
all of them in again: measured 1.2 million minor faults and 4.5 s of system time in a 24 s
(fp32, one thread) update on these CPUs. With mmap off and trimming off, freed blocks are reused:
system time drops to ~0 and the update is ~16% faster, at ~0.9 GiB more peak RSS (fragmentation).

Only glibc (Linux) is affected; elsewhere this does nothing. Set MOSER_KEEP_FREED_MEMORY=0 to
leave malloc alone. Allocations made before the call (e.g. the replay's arrays) keep their
mmap pages, so a large, lazily touched replay is not committed by this.
"""
from __future__ import annotations

import ctypes
import os
import sys

_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4
_done = False


def keep_freed_memory() -> bool:
    """Switch glibc malloc to reuse freed memory (once per process); True if it took effect."""
    global _done
    if _done:
        return True
    if os.environ.get("MOSER_KEEP_FREED_MEMORY", "1") == "0" or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
        ok = libc.mallopt(_M_MMAP_MAX, 0) == 1 and libc.mallopt(_M_TRIM_THRESHOLD, -1) == 1  # -1: never trim
    except (OSError, AttributeError):  # not glibc (e.g. musl)
        return False
    _done = ok
    return ok
