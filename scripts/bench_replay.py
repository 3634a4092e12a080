#!/usr/bin/env python
"""Benchmark: the sequence replay's checkpoint chunk on disk, per compression (not a test).

For each of the paper's 8 tasks, `--steps` agent steps of a random policy (motor and sensory
actions uniform in [-1, 1]) are rendered by make_env(task, "active") at 64x64 and stored in a
SequenceReplay exactly as an agent stores them (episode starts included). The rows are then
written as one chunk by each method and read back; every read-back array must equal the
original bit for bit. Reported per method: bytes per agent step (file size / rows) and the
seconds to save and to load one agent step's worth (the fastest of `--repeats`, since other load
on a shared machine only adds time), over all tasks and per task. The same rollouts with the
camera left still (sensory action 0: the start pose, as the fixed-camera methods see it) are
measured too, for the format the replay writes (np.savez_compressed): frames that change less
deflate further, and the dry run projects each method's replay from the kind of camera it has.

Methods: "npz" is today's np.savez; "npz-zlib-L" and "npz-lzma" are the same .npz zip with its
members deflated at level L ("npz-zlib-6" is np.savez_compressed itself) or LZMA-compressed, which np.load
reads unchanged; "zstd-L" is the uncompressed .npz compressed whole by zstd at level L (the
`zstandard` package, not a dependency of the project: skipped, and said so, when it is not
importable; `pip install --target DIR zstandard` and PYTHONPATH=DIR measure it).

    python scripts/bench_replay.py                          # all 8 tasks, 1000 steps each
    python scripts/bench_replay.py --tasks cheetah_run --steps 200 --repeats 1
Writes results/bench/replay_compression.json.
"""
from __future__ import annotations

import argparse
import io
import json
import os
import sys
import tempfile
import time
import zipfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from harness.envs import make_env  # noqa: E402
from harness.envs.tasks import TASKS  # noqa: E402
from harness.precision import machine_info  # noqa: E402
from harness.replay import SequenceReplay  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STILL_FORMAT = "npz-zlib-6"
"""The format harness/replay.py writes, the one measured with a still camera as well."""


def rollout(task: str, steps: int, seed: int = 0, still: bool = False) -> dict[str, np.ndarray]:
    """`steps` rows of a random policy on `task`, as SequenceReplay stores them (reset frames
    included); still: the sensory action is 0, so the camera stays at its start pose."""
    env = make_env(task, "active", seed=seed, image_size=64)
    rng = np.random.default_rng(seed)
    shape = tuple(env.observation_space["pixels"].shape)
    rep = SequenceReplay(steps, shape, env.motor_dim, verbose=False)
    obs, _ = env.reset(seed=seed)
    sensory = np.zeros(3, np.float32)
    rep.add(obs["pixels"], np.zeros(env.motor_dim, np.float32), 0.0, True, sensory, obs["camera"])
    while rep.total < steps:
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        if still:
            action[env.motor_dim:] = 0.0
        obs, reward, _, truncated, info = env.step(action)
        if info.get("sensor_applied"):
            sensory = action[env.motor_dim:]
        rep.add(obs["pixels"], action[:env.motor_dim], reward, False, sensory, obs["camera"])
        if truncated and rep.total < steps:
            obs, _ = env.reset()
            rep.add(obs["pixels"], np.zeros(env.motor_dim, np.float32), 0.0, True, sensory, obs["camera"])
    env.close()
    return rep.last(steps)


def _zip_save(compression: int, level: int | None):
    """A saver writing the .npz layout np.savez writes, its members compressed as asked."""
    def save(path: Path, arrays: dict[str, np.ndarray]) -> None:
        with zipfile.ZipFile(path, "w", compression=compression, compresslevel=level) as zf:
            for key, arr in arrays.items():
                with zf.open(key + ".npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, np.asanyarray(arr), allow_pickle=False)
    return save


def _npz_load(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _zstd_methods() -> dict:
    """zstd savers/loaders, or {} when the zstandard package is missing."""
    try:
        import zstandard
    except ImportError:
        return {}

    def saver(level: int):
        def save(path: Path, arrays: dict[str, np.ndarray]) -> None:
            buf = io.BytesIO()
            np.savez(buf, **arrays)
            path.write_bytes(zstandard.ZstdCompressor(level=level).compress(buf.getvalue()))
        return save

    def load(path: Path) -> dict[str, np.ndarray]:
        raw = zstandard.ZstdDecompressor().decompress(path.read_bytes())
        return _npz_load(io.BytesIO(raw))

    return {f"zstd-{lv}": (saver(lv), load) for lv in (1, 3, 9, 19)}


def methods() -> dict:
    """name -> (save(path, arrays), load(path) -> arrays)."""
    out = {"npz": (lambda p, a: np.savez(p, **a), _npz_load)}
    out["npz-zlib-1"] = (_zip_save(zipfile.ZIP_DEFLATED, 1), _npz_load)
    out["npz-zlib-6"] = (lambda p, a: np.savez_compressed(p, **a), _npz_load)  # zlib's default level
    out["npz-zlib-9"] = (_zip_save(zipfile.ZIP_DEFLATED, 9), _npz_load)
    out["npz-lzma"] = (_zip_save(zipfile.ZIP_LZMA, None), _npz_load)
    out.update(_zstd_methods())
    return out


def measure(rows: dict[str, np.ndarray], save, load, repeats: int, folder: Path) -> dict:
    """bytes, and the fastest save and load seconds, of one chunk; asserts an exact round trip."""
    path = folder / "chunk.npz"
    saves, loads = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        save(path, rows)
        saves.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        back = load(path)
        loads.append(time.perf_counter() - t0)
        assert set(back) == set(rows), sorted(back)
        for key, arr in rows.items():
            assert back[key].dtype == arr.dtype and np.array_equal(back[key], arr), key
    size = path.stat().st_size
    path.unlink()
    return {"bytes": size, "save_s": min(saves), "load_s": min(loads)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--steps", type=int, default=1000, help="agent steps per task (default 1000)")
    parser.add_argument("--repeats", type=int, default=3, help="save/load repeats; the fastest counts (default 3)")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "bench" / "replay_compression.json")
    args = parser.parse_args()
    table = methods()
    if not any(name.startswith("zstd") for name in table):
        print("[bench] zstandard is not importable: zstd not measured", flush=True)
    per_task: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for task in args.tasks:
            t0 = time.perf_counter()
            rows = rollout(task, args.steps)
            print(f"[bench] {task}: {args.steps} steps rendered in {time.perf_counter() - t0:.1f} s", flush=True)
            per_task[task] = {name: measure(rows, save, load, args.repeats, Path(tmp)) for name, (save, load)
                              in table.items()}
            save, load = table[STILL_FORMAT]
            per_task[task][f"{STILL_FORMAT}-still"] = measure(rollout(task, args.steps, still=True), save, load, 1, Path(tmp))
    summary = {}
    for name in table:
        cells = [per_task[t][name] for t in args.tasks]
        n = args.steps * len(cells)
        summary[name] = {"bytes_per_step": sum(c["bytes"] for c in cells) / n,
                         "save_s_per_step": sum(c["save_s"] for c in cells) / n,
                         "load_s_per_step": sum(c["load_s"] for c in cells) / n,
                         "bytes_per_step_by_task": {t: per_task[t][name]["bytes"] / args.steps for t in args.tasks}}
    summary[STILL_FORMAT]["bytes_per_step_by_task_still_camera"] = {
        t: per_task[t][f"{STILL_FORMAT}-still"]["bytes"] / args.steps for t in args.tasks}
    base = summary["npz"]["bytes_per_step"]
    print(f"\n{'method':<12} {'B/step':>8} {'ratio':>6} {'save us/step':>13} {'load us/step':>13} "
          f"{'B/step min..max over tasks':>27}")
    for name, s in summary.items():
        by_task = s["bytes_per_step_by_task"].values()
        print(f"{name:<12} {s['bytes_per_step']:>8.0f} {base / s['bytes_per_step']:>6.2f} "
              f"{1e6 * s['save_s_per_step']:>13.1f} {1e6 * s['load_s_per_step']:>13.1f} "
              f"{min(by_task):>13.0f}..{max(by_task):<13.0f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    result = {"machine": machine_info(), "steps_per_task": args.steps, "repeats": args.repeats,
              "image": "64x64 active camera, random motor and sensory actions, seed 0 (and with sensory action 0: "
                       "bytes_per_step_by_task_still_camera)",
              "timing": "fastest of repeats, one chunk of all steps per task; per agent step = sum over tasks / steps",
              "load_average_1min": os.getloadavg()[0], "summary": summary, "per_task": per_task}
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
