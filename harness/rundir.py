"""The run directory: the unit of resume (docs/moser.md, "The run directory"), and its one owner, `RunDir`.

    <run>/config.json     resolved config, written first
    <run>/env.json        package versions, git sha, device, learning-math history, threads
    <run>/train.csv       one row per training episode, flushed every row
    <run>/eval.csv        one row per evaluation
    <run>/checkpoint.pt   models, optimisers, sensory replay, RNG states, counters (harness/checkpoint.py;
                          checkpoint.prev.pt is the one before it, checkpoint.corrupt.pt one that failed to load)
    <run>/replay/         sequence-replay chunks (atomic, one per checkpoint)
    <run>/camera_path.csv, eval_states.npz, videos/   the latest evaluation's camera path, states and GIFs
    <run>/DONE            written when the run reached its budget; FAILED says why a run stopped
    <run>/.sweep.lock     held by whoever trains the run (the trainer takes it)
    <run>/log.txt         stdout of a sweep worker (slurm-<job>.out under SLURM)
Every file is replaced atomically (tmp + fsync + rename), so a kill -9 leaves the last
checkpoint usable; on resume, CSV rows past the checkpoint are dropped. `RunDir` is the one reader
too (rows, saved config, environment, final camera, place in the layout), and `scan(root)` finds the
run directories under a root. Importing this module imports no torch (nor pandas): `reproduce status`,
dry runs and plotting read run directories through it.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import subprocess
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path
from typing import Any, BinaryIO, Iterator

import numpy as np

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
    """Write `obj` as indented, key-sorted JSON atomically."""
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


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

    A row cut short by a kill (wrong field count or unparsable step) is dropped too. Lines keep
    their endings, and a file that loses no row is left as it is (a rerun of a finished run
    rewrites nothing).
    """
    path = Path(path)
    if not path.exists():
        return 0
    lines = path.read_bytes().decode().splitlines(keepends=True)
    if not lines:
        path.unlink()
        return 0
    header = next(csv.reader([lines[0].rstrip("\r\n")]))
    if step_column not in header:
        raise ValueError(f"{path}: no {step_column!r} column in header {header}; the file is not a run log")
    col = header.index(step_column)
    kept = [lines[0]]
    for line in lines[1:]:
        fields = next(csv.reader([line.rstrip("\r\n")]), [])
        if len(fields) != len(header) or not line.endswith("\n"):  # a row cut short has no line end
            continue
        try:
            step = int(float(fields[col]))
        except ValueError:
            continue
        if step <= max_step:
            kept.append(line)
    if len(kept) < len(lines) or not lines[0].endswith("\n"):
        ending = "\r\n" if lines[0].endswith("\r\n") else "\n"
        kept[0] = kept[0] if kept[0].endswith("\n") else kept[0] + ending
        atomic_write_bytes(path, "".join(kept).encode())
    return len(kept) - 1


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """Rows of a run CSV as dicts (strings)."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


LEARNING_MATH_VERSION = 3
"""Bumped whenever a change alters what training computes, so results can tell runs apart
(env.json's `learning_math`; `reproduce claims` flags comparisons across versions).
1: up to the reward-mask fix (the reward loss also dropped the first row of every sampled window).
2: the reward loss masks true episode starts only.
3: MOSER's default is the release's sensory reward and exploration (AMIM as information gain, log-std
   in [-2, 5], a camera reset ends the sensory episode; v2's default is the `paper-literal` variant),
   and SUGARL stands on DrQ-v2 with its own inverse-model trunk (docs/moser.md, docs/baselines.md)."""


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


def environment_info(device) -> dict[str, Any]:
    """Versions, git sha and device of this run (env.json); `device` is a torch.device."""
    import torch

    from harness.machine import FLAGS_ENV
    from harness.precision import CPU_BF16_FLAGS, cpu_flags, precision_name, resolve_precision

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
        "cpu_bf16_flags_forced": os.environ.get(FLAGS_ENV),  # harness/machine.py: None unless a test set them
    }


# ----------------------------------------------------------------------------- the run directory
LOCK = ".sweep.lock"
"""The lock file inside a run directory (the name predates the trainer taking it; kept so runs resume)."""

_HELD: dict[str, int] = {}
"""Run directories whose lock this process holds, with how many holders: the trainer takes the
lock itself, and a sweep worker that already holds it (to check DONE and write FAILED) must not
deadlock on its own flock."""


class ConfigMismatchError(RuntimeError):
    """The run directory holds a run with a different config."""


class RunFileError(ValueError):
    """A run file that is missing where it must be, or there but unreadable or malformed; the
    message names the file and what is wrong (callers add what to do)."""


@dataclass
class RunState:
    """What a run directory says about its run (`reproduce status`)."""

    status: str
    """'done', 'running' (its lock is held), 'failed' (FAILED file), 'stopped' (has progress, not
    running: killed, timed out or not resumed yet) or 'not started'."""
    step: int = 0
    budget: int = 0
    log: str | None = None
    reason: str = ""


@dataclass(frozen=True)
class RunKey:
    """A run directory's place in the layout: what names the run (RunDir.layout; variant '' for 'default')."""

    method: str
    task: str
    profile: str
    variant: str
    seed: int


class RunDir:
    """One run directory: its layout, lock, markers, saved config and state, in one place.

    Every module that reads or writes a run's files goes through this class (the checkpoint's
    bytes through harness/checkpoint.py), so the layout is written down once. `done_file` is
    the marker that says the run is finished: DONE for training runs; Fig. 1's units name theirs.
    """

    CONFIG, ENV, TRAIN, EVAL = "config.json", "env.json", "train.csv", "eval.csv"
    CHECKPOINT, PREVIOUS, CORRUPT = "checkpoint.pt", "checkpoint.prev.pt", "checkpoint.corrupt.pt"
    REPLAY, CAMERA_PATH, EVAL_STATES, VIDEOS = "replay", "camera_path.csv", "eval_states.npz", "videos"
    DONE, FAILED, LOG = "DONE", "FAILED", "log.txt"

    def __init__(self, path: str | Path | RunDir, done_file: str = "DONE"):
        self.path = path.path if isinstance(path, RunDir) else Path(path)
        self.done_file = done_file

    def __fspath__(self) -> str:
        return str(self.path)

    def __str__(self) -> str:
        return str(self.path)

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    def create(self) -> RunDir:
        """Make the directory (and its parents); returns self."""
        self.path.mkdir(parents=True, exist_ok=True)
        return self

    # ----- markers ------------------------------------------------------------------------------
    def is_done(self) -> bool:
        """Whether the run's done marker is there."""
        return (self.path / self.done_file).exists()

    def mark_done(self, step: int) -> None:
        """Write DONE with the env step the run ended at."""
        atomic_write_bytes(self.path / self.DONE, f"{step}\n".encode())

    def mark_failed(self, reason: str) -> None:
        """Write FAILED with one line saying why."""
        atomic_write_bytes(self.path / self.FAILED, (" ".join(reason.split()) + "\n").encode())

    def clear_failed(self) -> None:
        """Remove FAILED: a new attempt decides anew."""
        (self.path / self.FAILED).unlink(missing_ok=True)

    def failure(self) -> str | None:
        """The last line of FAILED, or None when the run has not failed."""
        path = self.path / self.FAILED
        if not path.exists():
            return None
        lines = path.read_text().strip().splitlines()
        return lines[-1] if lines else ""

    def has_checkpoint(self) -> bool:
        """Whether a checkpoint (current or previous) is there: the run has trained."""
        return any((self.path / n).exists() for n in (self.CHECKPOINT, self.PREVIOUS))

    # ----- the lock -----------------------------------------------------------------------------
    @contextmanager
    def lock(self, wait_s: float = 0.0) -> Iterator[bool]:
        """Hold <run>/.sweep.lock; yields False if another process holds it for more than `wait_s`.
        Re-entrant within a process (the sweep worker holds it around the trainer, which takes it too)."""
        import fcntl

        key = str(self.path.resolve())
        if _HELD.get(key):
            _HELD[key] += 1
            try:
                yield True
            finally:
                _HELD[key] -= 1
            return
        self.create()
        with open(self.path / LOCK, "a") as fh:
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
            _HELD[key] = 1
            try:
                yield True
            finally:
                _HELD.pop(key, None)
                fcntl.flock(fh, fcntl.LOCK_UN)

    def lock_held(self) -> bool:
        """Whether another process holds the run's lock (it is training now)."""
        import fcntl

        path = self.path / LOCK
        if not path.exists() or _HELD.get(str(self.path.resolve())):
            return False
        with open(path, "a") as fh:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                return True
            fcntl.flock(fh, fcntl.LOCK_UN)
        return False

    # ----- config -------------------------------------------------------------------------------
    def config(self, missing_ok: bool = False) -> dict[str, Any] | None:
        """config.json as a dict; RunFileError when it is absent ("... is not a run directory (no
        config.json)"; None with `missing_ok`), not JSON or not a JSON object."""
        path = self.path / self.CONFIG
        if not path.exists():
            if missing_ok:
                return None
            raise RunFileError(f"{self.path} is not a run directory (no {self.CONFIG})")
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise RunFileError(f"{path} is not valid JSON ({err})") from None
        if not isinstance(data, dict):
            raise RunFileError(f"{path} holds no config (a JSON object), but {type(data).__name__}")
        return data

    def saved_config(self) -> dict[str, Any] | None:
        """config.json as a dict (None when absent); ConfigMismatchError when it cannot be read (before a resume)."""
        try:
            return self.config(missing_ok=True)
        except RunFileError as err:
            raise ConfigMismatchError(f"{err}; remove the run directory to start over") from None

    def environment(self) -> dict[str, Any] | None:
        """env.json as a dict; None when it is absent or not a JSON object."""
        try:
            data = json.loads((self.path / self.ENV).read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return None
        return data if isinstance(data, dict) else None

    def adopt_changed_defaults(self, cfg: Any) -> tuple[Any, list[str]]:
        """`cfg` with the saved run's old defaults where a default has changed since it was saved
        (the config class's changed_defaults()) and `cfg` keeps the new one: a run resumes under its
        own config. Returns (config, the dotted keys adopted); a run without a checkpoint adopts none."""
        from harness.config import _merge, nest, to_dict, validate

        if not self.has_checkpoint():
            return cfg, []
        old = self.saved_config()
        if old is None:
            return cfg, []
        new, default = to_dict(cfg), to_dict(type(cfg)())
        adopted = {k: v for k, v in type(cfg).changed_defaults().items()
                   if dotted(old, k) == v and dotted(new, k) == dotted(default, k) != v}
        if not adopted:
            return cfg, []
        cfg = _merge(cfg, nest(adopted.items()))
        validate(cfg)
        return cfg, sorted(adopted)

    def check_config(self, cfg: Any) -> None:
        """Refuse to resume this run with a config that differs from its saved one.

        Allowed: the RESUMABLE_CHANGES fields, and options added after the run was saved (the
        config class's added_options()) when they keep the value that computes what the run did.
        A directory with no checkpoint holds nothing a resume would use (a run that failed at
        start, before its first checkpoint): any config may take it over.
        """
        from harness.config import RESUMABLE_CHANGES, config_diff, to_dict

        if not self.has_checkpoint():
            return
        old = self.saved_config()
        if old is None:
            return
        new = to_dict(cfg)
        foreign = sorted(set(old) - set(new))
        if foreign:  # options this config class does not have: another method's run, not a changed setting
            key = self.layout()
            whose = f" ({key.method}'s, by its place in the layout)" if key else ""
            raise ConfigMismatchError(
                f"{self.path} holds a run of another method{whose}: its config has {', '.join(foreign[:6])}, "
                f"which {type(cfg).__name__} has not. Use a new run directory, or name that method")
        added = type(cfg).added_options()
        diffs = [k for k in config_diff(old, new) if k not in RESUMABLE_CHANGES
                 and not (dotted(old, k) == "<missing>" and k in added and dotted(new, k) == added[k])]
        if diffs:
            detail = ", ".join(f"{k}: {dotted(old, k)!r} -> {dotted(new, k)!r}" for k in diffs[:8])
            raise ConfigMismatchError(
                f"{self.path} holds a run with a different config ({detail}). Use a new run directory, "
                f"or remove this one to start over. Only {sorted(RESUMABLE_CHANGES)} may change on resume.")

    # ----- rows ---------------------------------------------------------------------------------
    def rows(self, name: str, needed: tuple[str, ...] = (), numbers: tuple[str, ...] | None = None):
        """<run>/<name> (train.csv, eval.csv, camera_path.csv; '.csv' may be left out) as a pandas frame,
        the one reader of a run's CSVs: None when the file is absent or has no bytes. `needed`: columns
        it must have; `numbers`: columns that must hold numbers where present (default `needed`), made
        floats; a needed 'step' may not be empty. RunFileError naming the file otherwise."""
        import pandas as pd

        path = self.path / (name if name.endswith(".csv") else f"{name}.csv")
        if not path.exists() or path.stat().st_size == 0:
            return None
        try:  # round_trip: the floats Python's float() reads (camera.from_run's pose is compared on resume)
            frame = pd.read_csv(path, float_precision="round_trip")
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError) as err:
            raise RunFileError(f"{path} is not a readable CSV ({str(err).strip()}); fix or remove it") from None
        missing = [c for c in needed if c not in frame.columns]
        if missing:
            raise RunFileError(f"{path} lacks the column(s) {missing} (has {list(frame.columns)[:8]}...); "
                               f"is it a run's {path.name}?")
        for col in [c for c in (needed if numbers is None else numbers) if c in frame.columns]:
            values = pd.to_numeric(frame[col], errors="coerce")
            bad = values.isna() & frame[col].notna()
            if bad.any():
                row = int(bad.idxmax())
                raise RunFileError(f"{path}: column {col!r} holds a non-number {frame[col][row]!r} "
                                   f"(data row {row + 1}); fix or remove the file")
            frame[col] = values.astype(float)
        if "step" in needed and frame["step"].isna().any():
            raise RunFileError(f"{path}: empty 'step' in data row {int(frame['step'].isna().idxmax()) + 1}")
        return frame

    def final_camera(self) -> tuple[float, float, float]:
        """The camera (d, az, el) the run's last evaluation ended with (eval.csv's final_camera_*):
        what camera.from_run takes. RunFileError when eval.csv has no such last row."""
        axes = tuple(f"final_camera_{axis}" for axis in ("d", "az", "el"))
        try:
            frame = self.rows(self.EVAL, numbers=axes)
            pose = tuple(float(frame[c].iloc[-1]) for c in axes)
        except (RunFileError, TypeError, KeyError, IndexError):  # no file, no such column, no row
            pose = (math.nan,)
        if any(math.isnan(v) for v in pose):
            raise RunFileError(f"{self.path / self.EVAL} has no final_camera_d/az/el in its last row")
        return pose

    def camera_path(self):
        """The latest evaluation's camera path (camera_path.csv: eval_step, t, camera_d/az/el) as a
        frame; None before the run's first evaluation."""
        return self.rows(self.CAMERA_PATH, ("t", "camera_d", "camera_az", "camera_el"))

    def layout(self) -> RunKey | None:
        """Where the directory sits in the layout <root>/<method>/<task>/<profile>/<variant>/seed<k> of
        every run of a sweep; None for a directory laid out otherwise."""
        parts = self.path.parts[-5:]
        if len(parts) < 5 or not parts[-1].startswith("seed") or not parts[-1][4:].isdigit():
            return None
        method, task, profile, variant, seed = parts
        return RunKey(method, task, profile, "" if variant == "default" else variant, int(seed[4:]))

    # ----- state --------------------------------------------------------------------------------
    def last_step(self) -> int:
        """The env step of the last complete row of train.csv (0 when there is none)."""
        path = self.path / self.TRAIN
        try:
            with open(path, "rb") as fh:
                header = fh.readline().decode().strip().split(",")
                fh.seek(0, os.SEEK_END)
                fh.seek(max(0, fh.tell() - 65536))  # a row is far shorter than 64 KiB
                lines = fh.read().decode(errors="replace").splitlines()
        except OSError:
            return 0
        col = header.index("step") if "step" in header else 0
        for line in reversed(lines[1:] if len(lines) > 1 else []):
            fields = line.split(",")
            if len(fields) == len(header):
                try:
                    return int(float(fields[col]))
                except ValueError:
                    continue
        return 0

    def log(self) -> str | None:
        """The newest log beside the run: log.txt (local pool) or slurm-<job>.out (SLURM)."""
        logs = [p for p in [self.path / self.LOG, *self.path.glob("slurm-*.out")] if p.exists()]
        return str(max(logs, key=lambda p: p.stat().st_mtime)) if logs else None

    def state(self, budget: int = 0, counts_evaluations: bool = True) -> RunState:
        """The run's state from its files only (no scheduler is asked). `budget` is the planned env
        steps; `counts_evaluations`: a finished run must have an evaluation row (training runs)."""
        if not self.path.exists():
            return RunState("not started", 0, budget)
        step, log = self.last_step(), self.log()
        if self.is_done():
            evals = self.path / self.EVAL
            if counts_evaluations and len(evals.read_text().splitlines() if evals.exists() else []) < 2:
                return RunState("failed", step, budget, log, f"{self.done_file} is there but {evals} is missing or "
                                "empty; restore it from a backup or remove the run directory to train it again")
            return RunState("done", max(step, budget) if counts_evaluations else 0, budget, log)
        if self.lock_held():
            return RunState("running", step, budget, log)
        reason = self.failure()
        if reason is not None:
            return RunState("failed", step, budget, log, reason)
        started = step > 0 or self.has_checkpoint() or (self.path / self.TRAIN).exists()
        return RunState("stopped" if started else "not started", step, budget, log)


def dotted(d: dict, key: str) -> Any:
    """The value at dotted `key` of a nested dict, or '<missing>'."""
    for part in key.split("."):
        d = d.get(part, "<missing>") if isinstance(d, dict) else "<missing>"
    return d


def scan(root: str | Path, profile: str = "*", holding: str = RunDir.CONFIG) -> list[RunDir]:
    """Every run directory under `root` laid out as <method>/<task>/<profile>/<variant>/seed<k>
    (`profile`: one profile's only) that holds the file `holding` (config.json: the trainer has
    started it), in path order."""
    found = (RunDir(path.parent) for path in sorted(Path(root).glob(f"*/*/{profile}/*/seed*/{holding}")))
    return [rd for rd in found if rd.layout() is not None]


def resolve_camera(cfg: Any) -> Any:
    """`cfg` with camera.pose filled from camera.from_run: the final evaluation camera of a finished
    run of the same task (ConfigError otherwise). Applied after harness.config.build_config, which
    reads no run directory, by whoever builds a run's config, and by a sweep worker as its run starts."""
    from harness.config import ConfigError, validate

    cam = cfg.camera
    if cam.from_run is None:
        return cfg
    run = RunDir(cam.from_run)
    if not run.is_done() or not (run / RunDir.EVAL).exists():
        raise ConfigError(f"camera.from_run={cam.from_run!r} is not a finished run (no DONE and eval.csv there)")
    try:
        source_task = (run.config(missing_ok=True) or {}).get("task")
    except (RunFileError, OSError):  # a source without a readable config is checked by its camera alone
        source_task = None
    if source_task is not None and source_task != cfg.task:
        raise ConfigError(f"camera.from_run={cam.from_run!r} is a run of {source_task}, not of {cfg.task}: its camera "
                          "was learned for another scene. Give that pose as camera.pose=d,az,el if you mean it")
    try:
        pose = run.final_camera()
    except RunFileError as err:
        raise ConfigError(str(err)) from None
    if cam.pose is not None and tuple(cam.pose) != pose:
        raise ConfigError(f"camera.pose={cam.pose} contradicts camera.from_run (its final camera is {pose})")
    cfg = replace(cfg, camera=replace(cam, pose=pose))
    validate(cfg)  # the pose against the task's bounds, and camera.mjcf beside it
    return cfg
