#!/usr/bin/env python
"""Benchmark the camera env layer against its floor.

env:   make_env(task, "active").step(random action): sensory delta, action_repeat control steps
       through dm_control, one render, the info dict.
floor: the same MuJoCo model stepped with raw mujoco.mj_step for action_repeat control steps
       (random controls), plus ONE 64x64 render per agent step from a persistent
       mujoco.Renderer + free MjvCamera tracking the same look-at, same scene flags, and the
       same camera poses as the env's block just before (a frame's cost depends on the view).
Both run in this process, interleaved in rounds (env block, floor block, alternating which
goes first), so a noisy shared machine affects both alike; the overhead is the median over rounds of env/floor - 1.
Only step() is timed (resets happen outside the timed blocks). Wall time and process CPU time
(all threads, so llvmpipe's render threads count) are both reported.
decomposed: the layer's own cost (env.step with the render stubbed, minus raw physics) over the
floor (raw physics + render-only), each the fastest of several repeats. Other load only adds
time, so this is the steadiest number on a shared machine; the target is judged on it.
fidelity (qualities other than "paper"): the same seed and random actions (motor and sensory) run
through a "paper" env and the quality's env side by side, and their frames are compared value by
value (mean |difference| in 0-255 levels, the share of values off by more than 8, the largest).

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
        from harness.envs.camera import quality_renderer

        self.renderer = quality_renderer(self.model, env.image_size, quality)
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
    from harness.envs import make_env

    env = make_env(task, "active", seed=seed, render_quality=quality)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    floor = Floor(env, quality)
    env_t, floor_t, ratios, cpu_ratios = [], [], [], []

    def env_block():
        t, c, poses = 0.0, 0.0, []
        for _ in range(steps):
            a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
            t0, c0 = time.perf_counter(), time.process_time()
            *_, trunc, info = env.step(a)
            t += time.perf_counter() - t0
            c += time.process_time() - c0
            poses.append(tuple(info["camera_pose"]))
            if trunc:
                env.reset()
        return t, c, poses

    def floor_block(poses):
        t0, c0 = time.perf_counter(), time.process_time()
        for pose in poses:
            floor.step(rng, pose)
        return time.perf_counter() - t0, time.process_time() - c0

    try:
        _, _, poses = env_block()  # warm-up, dropped
        floor_block(poses)
        for r in range(rounds):
            # Alternate which side goes first (ABBA): the block right after a GL context switch
            # tends to be slower, and this cancels that bias. The floor replays the poses of the
            # latest env block.
            if r % 2 == 0:
                t_env, c_env, poses = env_block()
                t_floor, c_floor = floor_block(poses)
            else:
                t_floor, c_floor = floor_block(poses)
                t_env, c_env, poses = env_block()
            env_t.append(t_env / steps)
            floor_t.append(t_floor / steps)
            ratios.append(t_env / t_floor)
            cpu_ratios.append(c_env / c_floor)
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
        # CPU time of the whole process (all llvmpipe threads): less sensitive to other load.
        "cpu_overhead_pct": 100.0 * (statistics.median(cpu_ratios) - 1.0),
        **decomposed(task, quality, seed),
    }


def _best_ms(fn, n: int, repeats: int = 7) -> float:
    """Fastest of `repeats` timings of n calls, in ms per call (other load only adds time)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return 1e3 * best


def decomposed(task: str, quality: str, seed: int = 0, n: int = 20) -> dict:
    """The layer's own cost without GL noise: env.step with the render stubbed out, minus raw
    physics, over the floor (raw physics + a render-only loop); fastest of several repeats each."""
    from harness.envs import make_env

    env = make_env(task, "active", seed=seed, render_quality=quality)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    floor = Floor(env, quality)
    try:
        def render_only():  # the floor's camera sits at the start pose
            floor.renderer.update_scene(floor.data, camera=floor.cam)
            floor.renderer.render()

        render_ms = _best_ms(render_only, n)
        physics_ms = _best_ms(lambda: [floor.mj.mj_step(floor.model, floor.data) for _ in range(floor.n)], n)
        blank = np.zeros((3, env.image_size, env.image_size), np.uint8)
        env._renderer.free = lambda *a: blank  # noqa: SLF001 - stub the render only
        acts = rng.uniform(-1, 1, (n,) + env.action_space.shape).astype(np.float32)
        it = iter(range(10**9))

        def step():
            if env._done:  # noqa: SLF001
                env.reset()
            env.step(acts[next(it) % n])

        layer_ms = _best_ms(step, n) - physics_ms
    finally:
        floor.close()
        env.close()
    return {"render_only_ms": render_ms, "physics_only_ms": physics_ms, "layer_ms": layer_ms,
            "decomposed_overhead_pct": 100.0 * layer_ms / (render_ms + physics_ms)}


def fidelity(task: str, quality: str, steps: int = 100, seed: int = 0) -> dict:
    """How far `quality`'s frames are from "paper"'s: same seed, same random actions, both envs."""
    from harness.envs import make_env

    envs = [make_env(task, "active", seed=seed, render_quality=q) for q in ("paper", quality)]
    rng = np.random.default_rng(seed)
    diffs = []
    try:
        frames = [env.reset(seed=seed)[0]["pixels"] for env in envs]
        for _ in range(steps):
            diffs.append(np.abs(frames[0].astype(np.int16) - frames[1]))
            action = rng.uniform(-1, 1, envs[0].action_space.shape).astype(np.float32)
            frames = [env.step(action)[0]["pixels"] for env in envs]
    finally:
        for env in envs:
            env.close()
    d = np.stack(diffs)
    return {"vs_paper_mean_abs_levels": float(d.mean()), "vs_paper_share_off_by_8": float((d > 8).mean()),
            "vs_paper_max_levels": int(d.max()), "vs_paper_frames": len(diffs)}


def main(argv=None) -> int:
    from harness.envs import TASKS
    from harness.envs.camera import RENDER_QUALITIES

    p = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    p.add_argument("--tasks", nargs="*", default=list(TASKS))
    p.add_argument("--quality", nargs="*", default=list(RENDER_QUALITIES), choices=RENDER_QUALITIES)
    p.add_argument("--rounds", type=int, default=20)
    p.add_argument("--steps", type=int, default=10, help="agent steps per timed block")
    p.add_argument("--out", default="results/bench/env.json")
    p.add_argument("--target-pct", type=float, default=15.0)
    args = p.parse_args(argv)

    rows = []
    head = f"{'task':<24} {'quality':<8} {'env ms':>7} {'floor ms':>8} {'env st/s':>8} {'floor st/s':>10} {'overhead':>9} {'cpu ovh':>8} {'layer ms':>8} {'decomp':>7}  wall range"
    print(head)
    print("-" * len(head))
    for task in args.tasks:
        for q in args.quality:
            row = bench_one(task, q, args.rounds, args.steps)
            if q != "paper":
                row.update(fidelity(task, q))
            rows.append(row)
            lo, hi = row["overhead_pct_min_max"]
            print(f"{task:<24} {q:<8} {row['env_ms']:7.2f} {row['floor_ms']:8.2f} {row['env_steps_per_s']:8.1f} "
                  f"{row['floor_steps_per_s']:10.1f} {row['overhead_pct']:8.1f}% {row['cpu_overhead_pct']:7.1f}% {row['layer_ms']:8.3f} {row['decomposed_overhead_pct']:6.1f}%  [{lo:.1f}, {hi:.1f}]"
                  + (f"  vs paper: mean |diff| {row['vs_paper_mean_abs_levels']:.3f}, off by >8 "
                     f"{100 * row['vs_paper_share_off_by_8']:.3f}%" if q != "paper" else ""), flush=True)
    worst = max(r["overhead_pct"] for r in rows)
    worst_cpu = max(r["cpu_overhead_pct"] for r in rows)
    worst_dec = max(r["decomposed_overhead_pct"] for r in rows)
    print(f"worst overhead: interleaved median wall {worst:.1f}%, cpu {worst_cpu:.1f}%; decomposed "
          f"{worst_dec:.1f}% (target {args.target_pct:g}%: "
          f"{'met' if worst_dec <= args.target_pct else 'NOT met'} by the decomposed measure)")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    from harness.precision import machine_info

    meta = {**machine_info(), "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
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
