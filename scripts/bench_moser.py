"""Benchmark: MOSER's cost on this machine (not a test).

For each preset: seconds per training update (world model + motor actor + critic on one batch)
and agent throughput while collecting (env step + latent filter + motor and sensory policies),
in env steps per second. Saves results/bench/moser.json.

    python scripts/bench_moser.py [--presets small paper] [--updates 3] [--steps 300]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import torch


DEFAULT_THREADS = torch.get_num_threads()


def bench_preset(preset: str, task: str, updates: int, steps: int, threads: int) -> dict:
    from moser.agent import MoserAgent
    from moser.config import make_config
    from moser.envs import make_env

    cfg = make_config(preset, task=task)
    torch.set_num_threads(threads or cfg.threads or DEFAULT_THREADS)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    env = make_env(task, "active", seed=0, render_quality=cfg.render_quality)
    shape = tuple(env.observation_space["pixels"].shape)
    agent = MoserAgent(cfg, env.motor_dim, shape, max(2000, cfg.batch * cfg.seq_len * 2), torch.device("cpu"), rng)

    # Collection with both policies acting (sensory SAC updates included once its replay fills).
    obs, info = env.reset(seed=0)
    agent.begin_episode(obs, training=True)
    warm = 20
    t0 = None
    for i in range(steps + warm):
        if i == warm:
            t0 = time.perf_counter()
        action = agent.act(obs, env.sensor_due, "train")
        obs, reward, terminated, truncated, info = env.step(action)
        agent.observe(obs, action, reward, info, training=True)
        if terminated or truncated:
            agent.end_episode(obs, True)
            obs, info = env.reset()
            agent.begin_episode(obs, training=True)
    collect_s = (time.perf_counter() - t0) / steps
    env.close()
    while agent.replay.size < cfg.seq_len * 2:
        agent.replay.add(obs["pixels"], np.zeros(env.motor_dim, np.float32), 0.0, False, np.zeros(3), np.zeros(3))

    agent.train(1)  # warm-up
    times = []
    for _ in range(updates):
        t = time.perf_counter()
        agent.train(1)
        times.append(time.perf_counter() - t)
    per_update = statistics.median(times)
    # Env steps per second of the whole loop at the preset's update schedule.
    agent_steps_per_update = cfg.train_every / max(1, cfg.updates_per_train)
    loop_s_per_agent_step = collect_s + per_update / agent_steps_per_update
    return {
        "preset": preset, "task": task, "threads": torch.get_num_threads(),
        "batch": cfg.batch, "seq_len": cfg.seq_len, "cnn_depth": cfg.model.cnn_depth, "deter": cfg.model.deter,
        "s_per_update_median": per_update, "s_per_update_all": times,
        "collect_env_steps_per_s": env.task.action_repeat / collect_s,
        "collect_ms_per_agent_step": 1000 * collect_s,
        "training_loop_env_steps_per_s": env.task.action_repeat / loop_s_per_agent_step,
        "projected_hours_for_budget": cfg.total_env_steps / (env.task.action_repeat / loop_s_per_agent_step) / 3600,
        "total_env_steps": cfg.total_env_steps,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--presets", nargs="+", default=["small", "paper"])
    p.add_argument("--task", default="walker_walk")
    p.add_argument("--updates", type=int, default=3)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--threads", type=int, default=0, help="0: the preset's setting (else torch's default)")
    p.add_argument("--out", default="results/bench/moser.json")
    args = p.parse_args()
    rows = []
    for preset in args.presets:
        row = bench_preset(preset, args.task, args.updates, args.steps, args.threads)
        rows.append(row)
        print(f"{preset:>6}: {row['s_per_update_median']:.3f} s/update (batch {row['batch']}x{row['seq_len']}, "
              f"{row['threads']} threads) | collection {row['collect_env_steps_per_s']:.0f} env steps/s | "
              f"training loop {row['training_loop_env_steps_per_s']:.1f} env steps/s | "
              f"{row['projected_hours_for_budget']:.1f} h for {row['total_env_steps']:,} env steps", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"machine": platform.platform(), "cpu_count": os.cpu_count(), "torch": torch.__version__,
            "load_average_at_end": os.getloadavg(), "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    out.write_text(json.dumps({"meta": meta, "results": rows}, indent=2) + "\n")
    print(f"saved {out}")


if __name__ == "__main__":
    main()
