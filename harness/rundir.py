"""The run directory: the unit of resume (design decision 4).

    <run>/config.json     resolved config, written first
    <run>/env.json        package versions, git sha, device
    <run>/train.csv       one row per training episode, flushed every row
    <run>/eval.csv        one row per evaluation
    <run>/checkpoint.pt   models, optimisers, sensory replay, RNG states, counters (atomic)
    <run>/replay/         sequence-replay chunks (atomic, one per checkpoint)
    <run>/DONE            written when the run reached its budget
Every file is replaced atomically (tmp + fsync + rename), so a kill -9 leaves the last
checkpoint usable; on resume, CSV rows past the checkpoint are dropped.
"""
from __future__ import annotations

import csv
import io
import json
import os
import platform
import subprocess
import sys
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any, BinaryIO, Iterator

import numpy as np
import torch

from harness.precision import CPU_BF16_FLAGS, cpu_flags, precision_name, resolve_precision


@contextmanager
def _atomic_open(path: str | Path) -> Iterator[BinaryIO]:
    """A binary file whose contents replace `path` when the block ends (tmp + fsync + rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        yield fh
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write `data` to `path` so that readers see the old file or the new one, never a mix."""
    with _atomic_open(path) as fh:
        fh.write(data)


def atomic_savez(path: str | Path, *, compress: bool = False, **arrays: np.ndarray) -> None:
    """np.savez (np.savez_compressed with `compress`) into `path` atomically, streamed to the file
    (no second copy in memory). np.load reads either."""
    with _atomic_open(path) as fh:
        (np.savez_compressed if compress else np.savez)(fh, **arrays)


def atomic_write_csv(path: str | Path, fieldnames: list[str], rows: list[dict[str, Any]]) -> None:
    """Write a whole CSV (header + rows) atomically."""
    buf = io.StringIO(newline="")
    writer = csv.DictWriter(buf, fieldnames=fieldnames)
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes(path, buf.getvalue().encode())


def atomic_write_json(path: str | Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def atomic_torch_save(path: str | Path, obj: Any) -> None:
    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


class CsvLog:
    """Append-only CSV with a fixed header, flushed after every row.

    New keys seen after the header was written are an error (the header is the schema), so
    every row must be given all columns up front; missing values are written empty. A file whose
    header lacks some of `columns` (a run resumed after a method declared more metrics) is
    rewritten once with the old columns first and the new ones after, its rows kept, new cells empty.
    """

    def __init__(self, path: str | Path, columns: list[str]):
        self.path, self.columns = Path(path), list(columns)
        new = not self.path.exists() or self.path.stat().st_size == 0
        if not new:
            self.columns = self._widen(list(columns))
        self._fh = open(self.path, "a", newline="")
        self._writer = csv.DictWriter(self._fh, fieldnames=self.columns, extrasaction="raise")
        if new:
            self._writer.writeheader()
            self._fh.flush()

    def _widen(self, columns: list[str]) -> list[str]:
        with open(self.path, newline="") as fh:
            rows = list(csv.reader(fh))
        header = rows[0]
        added = [c for c in columns if c not in header]
        if added:
            lines = [header + added] + [r + [""] * len(added) for r in rows[1:] if len(r) == len(header)]
            buf = io.StringIO()
            csv.writer(buf, lineterminator="\n").writerows(lines)
            atomic_write_bytes(self.path, buf.getvalue().encode())
        return header + added

    def write(self, row: dict[str, Any]) -> None:
        unknown = set(row) - set(self.columns)
        if unknown:
            raise KeyError(f"{self.path.name}: columns {sorted(unknown)} are not in the header")
        self._writer.writerow({k: _fmt(row.get(k)) for k in self.columns})
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


def _fmt(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return value


def trim_csv(path: str | Path, max_step: int, step_column: str = "step") -> int:
    """Keep the header and the complete rows with step <= max_step; return rows kept.

    A row cut short by a kill (wrong field count or unparsable step) is dropped too.
    """
    path = Path(path)
    if not path.exists():
        return 0
    with open(path, newline="") as fh:
        lines = fh.read().splitlines()
    if not lines:
        path.unlink()
        return 0
    header = next(csv.reader([lines[0]]))
    if step_column not in header:
        raise ValueError(f"{path}: no {step_column!r} column in header {header}; the file is not a run log")
    col = header.index(step_column)
    kept = [lines[0]]
    for line in lines[1:]:
        fields = next(csv.reader([line]), [])
        if len(fields) != len(header):
            continue
        try:
            step = int(float(fields[col]))
        except ValueError:
            continue
        if step <= max_step:
            kept.append(line)
    atomic_write_bytes(path, ("\n".join(kept) + "\n").encode())
    return len(kept) - 1


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """Rows of a run CSV as dicts (strings)."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


LEARNING_MATH_VERSION = 2
"""Bumped whenever a change alters what training computes, so results can tell runs apart
(env.json's `learning_math`; `reproduce claims` flags comparisons across versions).
1: up to the reward-mask fix (the reward loss also dropped the first row of every sampled window).
2: the reward loss masks true episode starts only."""


def learning_math_history(previous: dict[str, Any] | None) -> list[int]:
    """Every learning-math version a run has trained under, oldest first: a run resumed across
    a change has trained partly under each. Runs saved before the field existed count as 1."""
    if previous is None:
        seen: list[int] = []
    else:
        seen = list(previous.get("learning_math_history") or [previous.get("learning_math", 1)])
    if not seen or seen[-1] != LEARNING_MATH_VERSION:
        seen.append(LEARNING_MATH_VERSION)
    return seen


def environment_info(device: torch.device) -> dict[str, Any]:
    """Versions, git sha and device of this run (env.json)."""
    versions = {}
    for dist in ("moser-repro", "torch", "numpy", "mujoco", "dm-control", "gymnasium", "pandas", "matplotlib"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    try:
        root = Path(__file__).resolve().parents[1]
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain"], cwd=root, capture_output=True, text=True, timeout=10).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        sha, dirty = "", False
    return {
        "python": sys.version.split()[0], "platform": platform.platform(), "packages": versions,
        "git_sha": sha or None, "git_dirty": dirty, "learning_math": LEARNING_MATH_VERSION, "device": str(device),
        "cuda_device": torch.cuda.get_device_name(0) if device.type == "cuda" else None,
        "cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads(),
        "MUJOCO_GL": os.environ.get("MUJOCO_GL"),
        # What precision='auto' resolves to here (config.json holds the configured precision).
        "auto_precision": precision_name(resolve_precision("auto", device)),
        "cpu_bf16_flags": [f for f in CPU_BF16_FLAGS if f in cpu_flags()],
    }
