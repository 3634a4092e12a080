"""checkpoint.pt: the only reader and writer of a run's checkpoint files.

    trainer_state(...)        the dict a run checkpoints: agent, counters, RNG states
    save(run, state)          rotate checkpoint.pt to checkpoint.prev.pt, then write the new one atomically
    load(run, device)         the newest checkpoint that loads, falling back to the previous one
    load_agent_state(run)     the agent part of the newest checkpoint, for analyses (viewmap)

A checkpoint is a dict with the keys REQUIRED_KEYS: the agent's checkpoint() (with its replay row
count), the trainer's counters and the RNG states. The replay's frames are not in it: they are
append-only chunks under <run>/replay/ (harness/replay.py), cut back to the checkpoint's row count
on load, so an older checkpoint loads too.
"""
from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import torch

from harness.rundir import RunDir, atomic_write_bytes

REQUIRED_KEYS = ("agent", "counters", "numpy_rng", "torch_rng")


class CheckpointError(RuntimeError):
    """No checkpoint of the run can be loaded."""


def atomic_torch_save(path: str | Path, obj: Any) -> None:
    """torch.save `obj` to `path` so that readers see the old file or the new one, never a mix."""
    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


def trainer_state(agent: Any, counters: dict[str, Any], rng: Any) -> dict[str, Any]:
    """The checkpoint dict of a run: `agent`'s checkpoint(), the trainer's counters, the numpy
    generator's and torch's RNG states (what save writes; scripts/bench_footprint.py measures it)."""
    return {"agent": agent.checkpoint(), "counters": dict(counters), "numpy_rng": rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None}


def save(run: RunDir | str | Path, state: dict[str, Any]) -> Path:
    """Write `state` as <run>/checkpoint.pt, keeping the one before it as checkpoint.prev.pt."""
    run = RunDir(run)
    path = run / RunDir.CHECKPOINT
    if path.exists():  # keep one previous checkpoint: load() falls back to it
        path.replace(run / RunDir.PREVIOUS)
    atomic_torch_save(path, state)
    return path


def _read(path: Path, device: Any) -> dict[str, Any]:
    state = torch.load(path, map_location=device, weights_only=False)
    for key in REQUIRED_KEYS:
        state[key]  # noqa: B018 - a truncated or foreign pickle fails here, not halfway through restoring
    return state


def load(run: RunDir | str | Path, device: Any = "cpu", log=print) -> dict[str, Any] | None:
    """The newest loadable checkpoint of `run` (None when it has none).

    checkpoint.pt, else checkpoint.prev.pt: a file cut short by a disk fault or a copy, or a kill
    between the rotation and the write, costs one interval. When the previous one is used, the
    broken file is kept as checkpoint.corrupt.pt (so the next rotation does not keep it as
    'previous') and the previous one becomes checkpoint.pt. CheckpointError when none loads.
    """
    run = RunDir(run)
    candidates = [p for p in (run / RunDir.CHECKPOINT, run / RunDir.PREVIOUS) if p.exists()]
    if not candidates:
        return None
    problems = []
    for path in candidates:
        try:
            state = _read(path, device)
        except Exception as err:  # noqa: BLE001 - any unreadable file: zip, pickle or EOF errors
            problems.append(f"{path} cannot be loaded ({type(err).__name__}: {str(err)[:200]})")
            log(f"[checkpoint] {problems[-1]}")
            continue
        if path.name != RunDir.CHECKPOINT:
            broken = run / RunDir.CHECKPOINT
            if broken.exists():
                broken.replace(run / RunDir.CORRUPT)
            path.replace(run / RunDir.CHECKPOINT)
            log(f"[checkpoint] resuming from the previous checkpoint instead (env step "
                f"{state['counters']['env_steps']:,}); the work after it is redone")
        return state
    raise CheckpointError("; ".join(problems) + f". Remove {run} to start the run over.")


def load_agent_state(run: RunDir | str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(agent state, counters) of the run's newest checkpoint, on the CPU, read-only: an analysis
    never rotates files. CheckpointError names the run and what to do when none loads."""
    run = RunDir(run)
    problems = []
    for path in (run / RunDir.CHECKPOINT, run / RunDir.PREVIOUS):
        if not path.exists():
            continue
        try:
            state = _read(path, "cpu")
        except Exception as err:  # noqa: BLE001 - as in load()
            problems.append(f"{path.name} cannot be loaded ({type(err).__name__})")
            continue
        return state["agent"], state["counters"]
    if not problems:
        raise CheckpointError(f"{run} has no checkpoint.pt: the run has not reached its first checkpoint (written "
                              "after the step-0 evaluation); rerun its `reproduce train` command to resume it")
    raise CheckpointError(f"{run}: {'; '.join(problems)}; rerun its `reproduce train` command, which falls back to "
                          "the previous checkpoint, or remove the run to train it again")
