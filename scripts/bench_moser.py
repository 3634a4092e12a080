"""Benchmark: MOSER's training update in fp32 and bf16, side by side in one process (not a test).

For each preset: seconds per training update (world model, then motor actor and critic on one
batch: MoserAgent.train(1)) in each precision, timed in interleaved repetitions (median; wall
and process-CPU seconds), the per-part breakdown (harness.timing sections, medians: world model
forward + backward + step; imagination + actor backward + step; critic backward + step: its
forward is shared with the actor's loss and counted in the imagination), the speed-up ratios,
and the release's reference times. Optionally
the agent's collection speed (env step + latent filter + motor and sensory policies) at the
preset's render quality, and for a "paper" preset also at "paper-1k" (the same scene through a
1024^2 shadow map). Saves results/bench/moser.json.

    python scripts/bench_moser.py --presets paper small --threads 2 [--updates 3] [--collect-steps 200]
    python scripts/bench_moser.py --presets paper --updates 0 --out results/bench/moser_collection.json  # collection only

The machine is shared and noisy: compare the ratios measured in one run, not absolute times
across runs; the load average at start and end is saved with the results. With 2 threads on a
loaded 2-core machine, OpenMP's spin-waiting makes every update 10-50x slower (measured: small
update 0.41 s with OMP_WAIT_POLICY=PASSIVE, 10-20 s without, load 5); set OMP_WAIT_POLICY=PASSIVE
(before Python starts) or use --threads 1 there.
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

from bench_baselines import collect  # scripts/ is sys.path[0] when a script here runs

# The authors' release timed on these machines (../shared/notes/platform.md), fp32, 2 threads.
RELEASE = {"paper_update_s": 16.2, "paper_parts_s": {"world_model": 11.4, "actor": 4.0, "critic": 0.6},
           "batch16_update_s": 3.86, "collect_ms_per_agent_step": 35.4,
           "source": "the authors' release on these CPUs, torch 2.13, 2 threads (shared/notes/platform.md)"}
# This project's fp32 update before bf16 and the speed fixes (quiet machine, 2 threads).
BEFORE = {"paper_update_s": 16.1, "small_update_s": 0.25, "collect_ms_per_agent_step_paper_render": 25.6}
MOTOR_DIM, PIXELS = 6, (3, 64, 64)  # walker_walk
PARTS = {"world_model": ("wm.forward", "wm.backward", "wm.step"),
         "imagination_actor": ("motor.imagine", "motor.actor_backward", "motor.actor_step"),
         "critic": ("motor.critic_backward", "motor.critic_step")}


def make_agent(preset: str, precision: str, device: torch.device, task: str = "walker_walk"):
    """A MOSER agent whose replay holds enough synthetic frames for the preset's batches.

    Update cost does not depend on what the frames show; smooth random images keep the decoder's
    loss in a realistic range. Every agent of one preset gets the same weights and batches.
    """
    from moser.agent import MoserAgent
    from moser.config import make_config

    cfg = make_config(preset, task=task, precision=precision)
    torch.manual_seed(0)
    rows = max(1000, 2 * cfg.batch * cfg.seq_len)
    agent = MoserAgent(cfg, MOTOR_DIM, PIXELS, rows, device, np.random.default_rng(0))
    gen = np.random.default_rng(1)
    small = gen.integers(0, 256, (64, 3, 8, 8)).astype(np.float32)
    frames = np.repeat(np.repeat(small, 8, axis=2), 8, axis=3).astype(np.uint8)  # 64 blocky 64x64 frames
    for t in range(rows):
        agent.replay.add(frames[t % 64], gen.uniform(-1, 1, MOTOR_DIM).astype(np.float32), float(gen.uniform()),
                         t % 500 == 0, gen.uniform(-1, 1, 3).astype(np.float32), np.zeros(3, np.float32))
    return cfg, agent


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def time_updates(agents: dict, updates: int, device: torch.device) -> tuple[dict, dict]:
    """Wall and process-CPU seconds of agent.train(1) per precision, interleaved repetitions
    after one warm-up. With one thread the CPU seconds are the update's own work even on a
    loaded machine; with more threads they include OpenMP's spin-waiting."""
    for agent in agents.values():
        agent.train(1)
    _sync(device)
    wall: dict[str, list[float]] = {name: [] for name in agents}
    cpu: dict[str, list[float]] = {name: [] for name in agents}
    for _ in range(updates):
        for name, agent in agents.items():
            _sync(device)
            t0, c0 = time.perf_counter(), time.process_time()
            agent.train(1)
            _sync(device)
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
            print(f"[bench]   {name} update {len(wall[name])}/{updates}: {wall[name][-1]:.3f} s", flush=True)
    return wall, cpu


def time_parts(agents: dict, updates: int) -> dict[str, dict[str, float]]:
    """Median wall seconds of each part of an update (harness.timing sections), per precision."""
    from harness.timing import timed_sections

    runs: dict[str, list[dict[str, float]]] = {name: [] for name in agents}
    for _ in range(updates):
        for name, agent in agents.items():
            with timed_sections() as sections:
                agent.train(1)
            runs[name].append({part: sum(sections.get(k, 0.0) for k in keys) for part, keys in PARTS.items()})
    return {name: {part: statistics.median(r[part] for r in rs) for part in PARTS} for name, rs in runs.items()}


def collection(preset: str, steps: int, task: str = "walker_walk", quality: str | None = None) -> dict:
    """ms per agent step of env.step + acting + observing (both policies), at `quality` (default:
    the preset's render quality)."""
    from moser.agent import MoserAgent
    from moser.config import make_config
    from harness.envs import make_env

    cfg = make_config(preset, task=task)
    quality = quality or cfg.render_quality
    env = make_env(task, "active", seed=0, render_quality=quality)
    agent = MoserAgent(cfg, env.motor_dim, tuple(env.observation_space["pixels"].shape), 4 * steps + 100,
                       torch.device("cpu"), np.random.default_rng(0))
    per_step = collect(env, agent, steps, warmup=20)
    repeat = env.task.action_repeat
    env.close()
    return {"render_quality": quality, "collect_ms_per_agent_step": 1000 * per_step,
            "collect_env_steps_per_s": repeat / per_step, "action_repeat": repeat}


def bench_preset(preset: str, updates: int, device: torch.device, precisions: tuple[str, ...]) -> dict:
    agents, cfg = {}, None
    for name in precisions:
        cfg, agents[name] = make_agent(preset, name, device)
    times, cpu = time_updates(agents, updates, device)
    parts = time_parts(agents, max(1, updates // 2 + 1))
    median = {name: statistics.median(t) for name, t in times.items()}
    cpu_median = {name: statistics.median(t) for name, t in cpu.items()}
    row = {
        "preset": preset, "batch": cfg.batch, "seq_len": cfg.seq_len, "cnn_depth": cfg.model.cnn_depth,
        "deter": cfg.model.deter, "horizon": cfg.motor.horizon,
        "update_s_median": median, "update_s_all": times, "update_cpu_s_median": cpu_median,
        "parts_s_median": parts,
        "resolved": {name: str(agent.autocast_dtype or torch.float32).replace("torch.", "") for name, agent in agents.items()},
    }
    if "fp32" in median and "bf16" in median:
        row["speedup_bf16_vs_fp32"] = median["fp32"] / median["bf16"]
        row["speedup_bf16_vs_fp32_cpu_s"] = cpu_median["fp32"] / cpu_median["bf16"]
    # Against times measured in other runs (quiet machine, 2 threads): only as good as the load allows.
    if preset == "paper":
        row["speedup_vs_release_16.2s_cross_run"] = {name: RELEASE["paper_update_s"] / s for name, s in median.items()}
        row["speedup_vs_fp32_before_16.1s_cross_run"] = {name: BEFORE["paper_update_s"] / s for name, s in median.items()}
    elif preset == "small":
        row["speedup_vs_fp32_before_0.25s_cross_run"] = {name: BEFORE["small_update_s"] / s for name, s in median.items()}
    return row


def main(argv: list[str] | None = None, device_kind: str = "cpu", default_out: str = "results/bench/moser.json") -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--presets", nargs="+", default=["paper", "small"])
    p.add_argument("--precisions", nargs="+", default=None, choices=["fp32", "bf16", "auto"],
                   help="default: fp32, and bf16 where the device has it natively (emulated bf16 is skipped)")
    p.add_argument("--updates", type=int, default=3, help="timed updates per precision (after one warm-up; 0: collection only)")
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads (0: torch's default)")
    p.add_argument("--collect-steps", type=int, default=200, help="agent steps of collection per preset (0: skip)")
    p.add_argument("--out", default=default_out)
    args = p.parse_args(argv)
    device = torch.device(device_kind)
    if args.threads:
        torch.set_num_threads(args.threads)
    from harness.precision import bench_precisions, cpu_flags, machine_info, native_bf16

    precisions = bench_precisions(args.precisions, device, log=lambda text: print(text, flush=True))
    meta = {**machine_info(), "machine": platform.platform(), "cpu_count": os.cpu_count(), "torch": torch.__version__,
            "threads": torch.get_num_threads(), "device": str(device),
            "cuda_device": torch.cuda.get_device_name(0) if device.type == "cuda" else None,
            "cpu_bf16_flags": sorted(f for f in cpu_flags() if "bf16" in f or f.startswith("amx")),
            "native_bf16": native_bf16(device), "load_average_at_start": os.getloadavg(),
            "OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY"), "GOMP_SPINCOUNT": os.environ.get("GOMP_SPINCOUNT"),
            "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    print(f"[bench] {meta['cpu_model']} ({', '.join(f for f, on in meta['cpu_flags'].items() if on) or 'no avx2'}) "
          f"{meta['device']} {meta['cuda_device'] or ''} threads {meta['threads']} load {meta['load_average_at_start']}", flush=True)
    rows = []
    for preset in args.presets:
        print(f"[bench] {preset}: {', '.join(precisions)} x {args.updates} timed updates"
              + (", then collection" if args.collect_steps else ""), flush=True)
        row = bench_preset(preset, args.updates, device, precisions) if args.updates else {"preset": preset}
        if args.collect_steps and device.type == "cpu":
            row["collection"] = collection(preset, args.collect_steps)
            if row["collection"]["render_quality"] == "paper":
                row["collection_paper_1k"] = collection(preset, args.collect_steps, quality="paper-1k")
        rows.append(row)
        for key in ("collection", "collection_paper_1k"):
            if key in row:
                c = row[key]
                print(f"{preset:>6} collection ({c['render_quality']} render): {c['collect_ms_per_agent_step']:.1f} ms per "
                      f"agent step, {c['collect_env_steps_per_s']:.0f} env steps/s", flush=True)
        if not args.updates:
            continue
        med = row["update_s_median"]
        line = " | ".join(f"{k} {v:.3f} s (cpu {row['update_cpu_s_median'][k]:.3f} s)" for k, v in med.items())
        parts = " ; ".join(f"{k}: " + ", ".join(f"{part} {s:.2f}" for part, s in v.items())
                           for k, v in row["parts_s_median"].items())
        print(f"{preset:>6} ({row['batch']}x{row['seq_len']}): {line}"
              + (f" | bf16 speed-up x{row['speedup_bf16_vs_fp32']:.2f}" if "speedup_bf16_vs_fp32" in row else ""), flush=True)
        print(f"        parts (median s): {parts}", flush=True)
    meta["load_average_at_end"] = os.getloadavg()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"meta": meta, "reference": {"release": RELEASE, "fp32_before_this_change": BEFORE},
                               "results": rows}, indent=2) + "\n")
    print(f"saved {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
