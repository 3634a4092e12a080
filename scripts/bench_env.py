#!/usr/bin/env python
"""Benchmark the camera env layer against its floor.

env:   make_env(task, "active").step(random action): sensory delta, action_repeat control steps
       through dm_control, one render, the info dict.
floor: the same MuJoCo model stepped with raw mujoco.mj_step for action_repeat control steps
       (random controls), plus ONE 64x64 render per agent step from a persistent
       mujoco.Renderer + free MjvCamera tracking the same look-at, same scene flags, and the
       same camera poses as the env's block just before (a frame's cost depends on the view).
Both run in this process, interleaved in rounds (env block, floor block, ...), so a noisy
shared machine affects both alike; the overhead is the median over rounds of env/floor - 1.
Only step() is timed (resets happen outside the timed blocks).

    .venv/bin/python scripts/bench_env.py                      # all tasks, both qualities
    .venv/bin/python scripts/bench_env.py --tasks cheetah_run --quality fast --rounds 5
Writes results/bench/env.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402


class Floor:
    """Raw physics + one persistent render per agent step, on a private MjData of the env's model."""

    def __init__(self, env, quality: str):
        import mujoco

        self.mj = mujoco
        self.model = env.physics.model.ptr
        self.data = mujoco.MjData(self.model)
        self.data.qpos[:] = env.physics.data.ptr.qpos
        mujoco.mj_forward(self.model, self.data)
        self.n = env.task.action_repeat * env.n_substeps
        self.renderer = mujoco.Renderer(self.model, env.image_size, env.image_size)
        if quality == "fast":
            self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.distance, self.cam.azimuth, self.cam.elevation = env.task.start_pose
        self.geom = env._lookat_geom  # noqa: SLF001 - same look-at rule as the env
        self.lookat = None if self.geom is not None else np.asarray(env.task.lookat, float)
        lo, hi = self.model.actuator_ctrlrange[:, 0], self.model.actuator_ctrlrange[:, 1]
        self.ctrl = lambda rng: rng.uniform(lo, hi)

    def step(self, rng, pose) -> np.ndarray:
        self.data.ctrl[:] = self.ctrl(rng)
        for _ in range(self.n):
            self.mj.mj_step(self.model, self.data)
        # Same pose sequence as the env's block: render cost depends on the view (floor/sky area).
        self.cam.distance, self.cam.azimuth, self.cam.elevation = pose
        self.cam.lookat[:] = self.data.geom_xpos[self.geom] if self.geom is not None else self.lookat
        self.renderer.update_scene(self.data, camera=self.cam)
        return self.renderer.render()

    def close(self):
        self.renderer.close()


def bench_one(task: str, quality: str, rounds: int, steps: int, seed: int = 0) -> dict:
    from moser.envs import make_env

    env = make_env(task, "active", seed=seed, render_quality=quality)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    floor = Floor(env, quality)
    env_t, floor_t, ratios = [], [], []
    try:
        for r in range(rounds + 1):  # round 0 warms both up and is dropped
            t_env, poses = 0.0, []
            for _ in range(steps):
                a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
                t0 = time.perf_counter()
                *_, trunc, info = env.step(a)
                t_env += time.perf_counter() - t0
                poses.append(tuple(info["camera_pose"]))
                if trunc:
                    env.reset()
            t0 = time.perf_counter()
            for pose in poses:
                floor.step(rng, pose)
            t_floor = time.perf_counter() - t0
            if r:
                env_t.append(t_env / steps)
                floor_t.append(t_floor / steps)
                ratios.append(t_env / t_floor)
    finally:
        floor.close()
        env.close()
    return {
        "task": task, "quality": quality, "rounds": rounds, "steps_per_round": steps,
        "env_ms": 1e3 * statistics.median(env_t), "floor_ms": 1e3 * statistics.median(floor_t),
        "env_steps_per_s": 1.0 / statistics.median(env_t),
        "floor_steps_per_s": 1.0 / statistics.median(floor_t),
        "overhead_pct": 100.0 * (statistics.median(ratios) - 1.0),
        "overhead_pct_min_max": [100.0 * (min(ratios) - 1), 100.0 * (max(ratios) - 1)],
    }


def main(argv=None) -> int:
    from moser.envs import TASKS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    p.add_argument("--tasks", nargs="*", default=list(TASKS))
    p.add_argument("--quality", nargs="*", default=["paper", "fast"], choices=["paper", "fast"])
    p.add_argument("--rounds", type=int, default=21)
    p.add_argument("--steps", type=int, default=10, help="agent steps per timed block")
    p.add_argument("--out", default="results/bench/env.json")
    p.add_argument("--target-pct", type=float, default=15.0)
    args = p.parse_args(argv)

    rows = []
    head = f"{'task':<24} {'quality':<7} {'env ms':>7} {'floor ms':>8} {'env st/s':>8} {'floor st/s':>10} {'overhead':>9}  range"
    print(head)
    print("-" * len(head))
    for task in args.tasks:
        for q in args.quality:
            row = bench_one(task, q, args.rounds, args.steps)
            rows.append(row)
            lo, hi = row["overhead_pct_min_max"]
            print(f"{task:<24} {q:<7} {row['env_ms']:7.2f} {row['floor_ms']:8.2f} {row['env_steps_per_s']:8.1f} "
                  f"{row['floor_steps_per_s']:10.1f} {row['overhead_pct']:8.1f}%  [{lo:.1f}, {hi:.1f}]", flush=True)
    worst = max(r["overhead_pct"] for r in rows)
    verdict = "within" if worst <= args.target_pct else "OVER"
    print(f"worst median overhead {worst:.1f}% ({verdict} the {args.target_pct:g}% target)")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
            "load_avg": os.getloadavg(), "mujoco_gl": os.environ.get("MUJOCO_GL"),
            "time": time.strftime("%Y-%m-%dT%H:%M:%S"), "command": " ".join(sys.argv)}
    try:
        import mujoco
        import dm_control  # noqa: F401
        from importlib.metadata import version

        meta.update(mujoco=mujoco.__version__, dm_control=version("dm-control"))
    except Exception:  # noqa: BLE001 - metadata only
        pass
    out.write_text(json.dumps({"meta": meta, "target_pct": args.target_pct, "rows": rows}, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
