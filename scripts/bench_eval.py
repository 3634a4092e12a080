"""Benchmark: where an evaluation episode's time goes, for a method at a preset (not a test).

Runs evaluation episodes exactly as the trainer does (harness.evaluation.evaluate) on the
preset's scene and render quality, with the agent's parts timed where they are called: the
env's physics (control steps), its render, the encoder on the new frame, the rest of the latent
filter step (RSSM obs_step), the motor policy (its deterministic mode: 100 samples), the sensory
policy, and what is left (the agent's and the loop's own code). CPU seconds of this process
(rendering threads included) and wall seconds, per agent step. An untrained agent acts as fast as
a trained one. Saves results/bench/eval_<preset>.json.

    MUJOCO_GL=egl python scripts/bench_eval.py [--preset small] [--episodes 2] [--task walker_walk]
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402
from pathlib import Path  # noqa: E402

import torch  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "scripts")]


class Timers:
    """Wrap callables so their CPU and wall seconds add up under a name (nested time counts in
    both the inner and the outer name; `exclusive` subtracts the inner ones)."""

    def __init__(self):
        self.cpu: dict[str, float] = defaultdict(float)
        self.wall: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)

    def wrap(self, owner, attr: str, name: str) -> None:
        fn = getattr(owner, attr)

        def timed(*args, **kwargs):
            c0, w0 = time.process_time(), time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.cpu[name] += time.process_time() - c0
                self.wall[name] += time.perf_counter() - w0
                self.calls[name] += 1

        setattr(owner, attr, timed)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--method", default="moser")
    p.add_argument("--preset", default="small")
    p.add_argument("--task", default="walker_walk")
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    from bench_baselines import build
    from harness.evaluation import evaluate
    from harness.precision import machine_info

    cfg, env, agent = build(args.method, args.preset, args.task, "auto")
    base = env.unwrapped
    evaluate(agent, env, [10_000])  # warm-up episode: renderer, first-call allocations
    t = Timers()
    t.wrap(base, "_obs", "render")
    t.wrap(base, "step", "env_step")  # physics + render (render counted in both)
    t.wrap(agent.wm.encoder, "forward", "encoder")
    t.wrap(agent.wm.rssm, "obs_step", "filter_step")
    t.wrap(agent, "_filter", "filter_total")  # encoder + obs_step + tensor wrapping
    t.wrap(agent.motor.actor, "forward", "motor_policy")
    if agent.sensory is not None:
        t.wrap(agent.sensory, "act", "sensory_policy")
    c0, w0 = time.process_time(), time.perf_counter()
    seeds = list(range(1, args.episodes + 1))
    result = evaluate(agent, env, seeds)
    total_cpu, total_wall = time.process_time() - c0, time.perf_counter() - w0
    env.close()
    steps = t.calls["env_step"]
    parts = {
        "physics": ("env_step", "render"),
        "render": ("render",),
        "encoder": ("encoder",),
        "filter_step": ("filter_step",),
        "filter_other": ("filter_total", "encoder", "filter_step"),
        "motor_policy": ("motor_policy",),
        "sensory_policy": ("sensory_policy",),
    }

    def part(times, keys):
        return times[keys[0]] - sum(times[k] for k in keys[1:])

    rows = {}
    for name, keys in parts.items():
        rows[name] = {"cpu_ms_per_step": 1000 * part(t.cpu, keys) / steps, "wall_ms_per_step": 1000 * part(t.wall, keys) / steps}
    accounted_cpu = sum(r["cpu_ms_per_step"] for r in rows.values())
    accounted_wall = sum(r["wall_ms_per_step"] for r in rows.values())
    rows["other"] = {"cpu_ms_per_step": 1000 * total_cpu / steps - accounted_cpu,
                     "wall_ms_per_step": 1000 * total_wall / steps - accounted_wall}
    total = {"cpu_ms_per_step": 1000 * total_cpu / steps, "wall_ms_per_step": 1000 * total_wall / steps}
    meta = {**machine_info(), "threads": torch.get_num_threads(), "load_average": os.getloadavg(),
            "MUJOCO_GL": os.environ.get("MUJOCO_GL"), "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    out = {"meta": meta, "results": [{"method": args.method, "preset": args.preset, "task": args.task,
                                      "render_quality": cfg.render_quality, "episodes": args.episodes,
                                      "agent_steps": steps, "action_repeat": base.task.action_repeat,
                                      "returns": result.returns, "parts": rows, "total": total}]}
    path = Path(args.out or ROOT / f"results/bench/eval_{args.preset}.json")
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"{args.method} {args.preset} {args.task} ({cfg.render_quality} render), {steps} agent steps, "
          f"load {meta['load_average'][0]:.1f}")
    print("| part | CPU ms / agent step | share | wall ms / agent step |\n|---|---|---|---|")
    for name, r in [*rows.items(), ("total", total)]:
        print(f"| {name} | {r['cpu_ms_per_step']:.2f} | {r['cpu_ms_per_step'] / total['cpu_ms_per_step']:.0%} "
              f"| {r['wall_ms_per_step']:.2f} |")
    print(f"saved {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
