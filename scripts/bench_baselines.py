"""Benchmark: every registered method's cost on this machine, measured in one process (not a test).

For each method and preset: seconds per training update (the method's own `train(1)` on one
batch) and collection throughput (env step + the agent's acting), with the preset's update
schedule folded into env steps per second of the whole loop and the hours its budget projects to.
All methods are timed in the same run, interleaved, so their ratios hold on a noisy machine.
Saves results/bench/baselines.json.

    python scripts/bench_baselines.py [--presets small paper] [--methods moser drq] [--updates 3] [--steps 200]
    python scripts/bench_baselines.py --methods drq --precisions fp32 bf16   # both arithmetics side by side
    python scripts/bench_baselines.py --device cuda --presets paper          # -> baselines_cuda.json (GPU hours)
    python scripts/bench_baselines.py --presets small --methods moser drqv2 --threads 1 --merge  # re-measure some rows
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from harness.agent import context_for
from harness.trainer import run_env
from reproduce.registry import METHODS, get_method, load, method_config


def build(method: str, preset: str, task: str, precision: str = "auto", device: str = "cpu"):
    """(config, env, agent) for one method at one preset and precision, its updates on `device`."""
    spec = get_method(method)
    cfg = method_config(method, preset, task=task, precision=precision)
    env = run_env(cfg, spec.env_variant)
    ctx = context_for(cfg, env, torch.device(device), np.random.default_rng(0), spec.env_variant)
    # a replay of 20k env steps' rows: enough to sample from, and it fits beside the other agents
    agent = load(spec.agent)(dataclasses.replace(ctx, capacity=min(ctx.capacity, env.task.replay_rows(20_000))))
    return cfg, env, agent


def sync(device: str) -> None:
    """Wait for the device's queued work (CUDA); nothing on the CPU."""
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def collect(env, agent, steps: int, warmup: int = 10) -> float:
    """Seconds per agent step of env.step + acting + observing (after `warmup` untimed steps)."""
    obs, _ = env.reset(seed=0)
    agent.begin_episode(obs, training=True)
    t0 = None
    for i in range(steps + warmup):
        if i == warmup:
            t0 = time.perf_counter()
        action = agent.act(obs, env.sensor_due, "train")
        obs, reward, terminated, truncated, info = env.step(action)
        agent.observe(obs, action, reward, info, training=True)
        if terminated or truncated:
            agent.end_episode(obs, True)
            obs, _ = env.reset()
            agent.begin_episode(obs, training=True)
    return (time.perf_counter() - t0) / steps


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--presets", nargs="+", default=["small", "paper"])
    p.add_argument("--methods", nargs="+", default=list(METHODS))
    p.add_argument("--task", default="walker_walk")
    p.add_argument("--updates", type=int, default=3)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--precisions", nargs="+", default=["auto"], choices=["auto", "fp32", "bf16"])
    p.add_argument("--merge", action="store_true", help="replace only the measured rows of an existing --out, keep the rest")
    p.add_argument("--device", default="cpu", help="where the updates run: cpu or cuda (rendering stays on the CPU)")
    p.add_argument("--out", default=None, help="default results/bench/baselines.json (cpu), baselines_cuda.json (cuda)")
    args = p.parse_args()
    args.out = args.out or f"results/bench/baselines{'' if args.device == 'cpu' else '_' + args.device}.json"
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit("bench_baselines: --device cuda, but torch sees no CUDA device")
    torch.set_num_threads(args.threads)
    results = []
    for preset in args.presets:
        built = {(m, prec): build(m, preset, args.task, prec, args.device) for m in args.methods for prec in args.precisions}
        collect_s = {key: collect(env, agent, args.steps) for key, (_, env, agent) in built.items()}
        for _, env, agent in built.values():
            env.close()
        times: dict[tuple[str, str], list[float]] = {key: [] for key in built}
        for _, _, agent in built.values():
            agent.train(1)  # warm-up (first-call allocations)
        for rep in range(args.updates):  # interleaved repetitions: load changes hit every method alike
            for key, (_, _, agent) in built.items():
                sync(args.device)
                t = time.perf_counter()
                agent.train(1)
                sync(args.device)  # CUDA kernels run asynchronously: time them to their end
                times[key].append(time.perf_counter() - t)
            print(f"[bench] {preset}: timed repetition {rep + 1}/{args.updates} of {len(built)} agents", flush=True)
        for (m, prec), (cfg, env, _) in built.items():
            key = (m, prec)
            per_update = statistics.median(times[key])
            agent_steps_per_update = cfg.train_every / max(1, cfg.updates_per_train)
            loop = collect_s[key] + per_update / agent_steps_per_update
            row = {"method": m, "preset": preset, "precision": prec, "task": args.task, "threads": args.threads,
                   "device": args.device,
                   "s_per_update_median": per_update, "s_per_update_all": times[key],
                   "collect_ms_per_agent_step": 1000 * collect_s[key],
                   "training_loop_env_steps_per_s": env.task.action_repeat / loop,
                   "total_env_steps": cfg.total_env_steps,
                   "projected_cpu_hours": cfg.total_env_steps / (env.task.action_repeat / loop) / 3600}
            results.append(row)
            print(f"{preset:>6} {m:<13} {prec:<4} update {per_update:8.3f} s | collect {1000 * collect_s[key]:6.1f} ms/agent step | "
                  f"loop {row['training_loop_env_steps_per_s']:7.1f} env steps/s | budget {row['projected_cpu_hours']:8.1f} CPU h",
                  flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    from harness.precision import machine_info

    meta = {**machine_info(), "load_avg": os.getloadavg(), "time": time.strftime("%Y-%m-%d %H:%M")}
    if args.merge and out.exists():
        # the rows measured now replace the file's rows of the same method, preset, precision and
        # task; every other row stays, each carrying the machine and load it was measured under
        old = json.loads(out.read_text())
        for row in old["results"]:
            row.setdefault("measured", old["meta"])
        now = {(r["method"], r["preset"], r["precision"], r["task"]) for r in results}
        kept = [r for r in old["results"] if (r["method"], r["preset"], r["precision"], r["task"]) not in now]
        results = kept + [{**r, "measured": meta} for r in results]
        meta = {**meta, "merged": "rows carry their own 'measured'; see each row"}
    out.write_text(json.dumps({"meta": meta, "results": results}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
