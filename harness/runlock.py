"""The run directory's lock: one process trains a run directory at a time.

`reproduce train`, every sweep worker and `reproduce status` (which reads it as 'running') use this
one lock file. Torch-free, so status and dry runs stay light.
"""
from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Iterator

LOCK = ".sweep.lock"
"""The lock file inside a run directory (the name predates the trainer taking it; kept so runs resume)."""


@contextlib.contextmanager
def run_lock(run_dir: Path, wait_s: float = 0.0) -> Iterator[bool]:
    """Hold <run_dir>/.sweep.lock; yields False if another process holds it for more than `wait_s`."""
    import fcntl

    with open(run_dir / LOCK, "a") as fh:
        deadline = time.time() + wait_s
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError:
                if time.time() >= deadline:
                    yield False
                    return
                time.sleep(1.0)
        try:
            yield True
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
