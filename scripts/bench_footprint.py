"""Benchmark: what one run of each method holds in memory and writes as its checkpoint (not a test).

For each method and preset, in a fresh process of its own (so one agent's memory does not count
towards the next): the agent built as the trainer builds it (scripts/bench_baselines.build), a few
agent steps collected, the evaluation env built and stepped beside it (a run holds both), two
updates trained, then
- peak_rss_bytes: the process's peak resident memory (getrusage), libraries, model, optimiser
  and one update's activations included, the replay's untouched rows not;
- replay_bytes_per_row: what one more replay row adds in memory (SequenceReplay.bytes_per_row of
  the agent's own replay);
- checkpoint_bytes: checkpoint.pt as the trainer writes it (harness.checkpoint.trainer_state,
  torch.save'd; a run keeps it and checkpoint.prev.pt).
The dry run (reproduce/sweep/projection.py) projects a run's peak memory as peak_rss_bytes plus
its replay rows times replay_bytes_per_row, and its checkpoint disk as twice checkpoint_bytes.
With --logs-from RUN_DIR..., it measures instead what real runs wrote besides their replay and
checkpoints (train.csv, eval.csv, camera_path.csv, eval_states.npz, log.txt, config.json,
env.json), per env step trained, into the JSON's "logs" entry. Saves results/bench/footprint.json.

    python scripts/bench_footprint.py [--presets smoke small paper] [--methods moser drq]
    python scripts/bench_footprint.py --logs-from /root/moser-evidence/*/*/small/default/seed*
"""
from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def measure(method: str, preset: str, task: str) -> dict:
    """One (method, preset) in this process: build, collect, train twice, then measure."""
    import numpy as np
    import torch

    from bench_baselines import build, collect
    from reproduce.registry import get_method
    from harness.checkpoint import trainer_state
    from harness.replay import SequenceReplay
    from harness.trainer import peak_memory_bytes

    from harness.trainer import run_env

    torch.set_num_threads(1)
    cfg, env, agent = build(method, preset, task)
    collect(env, agent, steps=max(cfg.batch_length + 2, 60) if hasattr(cfg, "batch_length") else 60)
    evaluation = run_env(cfg, get_method(method).env_variant, evaluation=True)  # a run holds two envs, as here
    evaluation.reset(seed=1)
    evaluation.step(evaluation.action_space.sample())
    agent.train(1)
    agent.train(1)  # the optimiser's state exists only after a step
    buf = io.BytesIO()
    torch.save(trainer_state(agent, {"env_steps": 0, "episodes": 0, "evals": 0}, np.random.default_rng(0)), buf)
    replay = agent.replay
    per_row = SequenceReplay.bytes_per_row(tuple(replay.pixels.shape[1:]), replay.action.shape[1])
    return {"method": method, "preset": preset, "task": task, "peak_rss_bytes": peak_memory_bytes(),
            "replay_bytes_per_row": per_row, "checkpoint_bytes": buf.tell()}


def log_bytes(run_dirs: list[str]) -> dict:
    """Bytes of each run's files other than its replay, checkpoints and videos, per env step trained."""
    from harness.rundir import RunDir

    runs = []
    for d in run_dirs:
        run = RunDir(d)
        skip = {RunDir.REPLAY, RunDir.VIDEOS, RunDir.CHECKPOINT, RunDir.PREVIOUS, RunDir.CORRUPT}
        size = sum(f.stat().st_size for f in run.path.iterdir() if f.is_file() and f.name not in skip)
        runs.append({"run": str(d), "env_steps": run.last_step(), "bytes": size})
    steps = sum(r["env_steps"] for r in runs)
    if not steps:
        raise SystemExit("bench_footprint: --logs-from: none of these runs has trained an episode")
    return {"bytes_per_env_step": sum(r["bytes"] for r in runs) / steps, "runs": runs}


def main() -> None:
    from reproduce.registry import METHODS

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--presets", nargs="+", default=["smoke", "small", "paper"])
    p.add_argument("--methods", nargs="+", default=list(METHODS))
    p.add_argument("--task", default="walker_walk")
    p.add_argument("--out", default="results/bench/footprint.json")
    p.add_argument("--logs-from", nargs="+", default=None, metavar="RUN_DIR",
                   help="measure the CSV and log bytes of these run directories into the JSON's logs entry")
    p.add_argument("--one", nargs=2, metavar=("METHOD", "PRESET"), help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.one:
        print(json.dumps(measure(*args.one, args.task)))
        return
    out_path = Path(args.out)
    if args.logs_from:
        data = json.loads(out_path.read_text()) if out_path.exists() else {"results": []}
        data["logs"] = log_bytes(args.logs_from)
        out_path.parent.mkdir(parents=True, exist_ok=True)
        out_path.write_text(json.dumps(data, indent=2) + "\n")
        print(f"CSVs and logs: {data['logs']['bytes_per_env_step']:.2f} bytes per env step over "
              f"{len(args.logs_from)} runs; wrote {out_path}")
        return
    results = []
    for preset in args.presets:
        for method in args.methods:
            t = time.perf_counter()
            out = subprocess.run([sys.executable, __file__, "--one", method, preset, "--task", args.task],
                                 capture_output=True, text=True, check=False)
            if out.returncode:
                raise SystemExit(f"bench_footprint: {method} at {preset} failed:\n{out.stderr[-2000:]}")
            row = json.loads(out.stdout.strip().splitlines()[-1])
            results.append(row)
            print(f"{preset:>6} {method:<13} peak RSS {row['peak_rss_bytes'] / 1e9:6.2f} GB | replay row "
                  f"{row['replay_bytes_per_row']:,} B | checkpoint {row['checkpoint_bytes'] / 1e6:7.1f} MB "
                  f"({time.perf_counter() - t:.0f} s)", flush=True)
    from harness.precision import machine_info

    out_path.parent.mkdir(parents=True, exist_ok=True)
    previous = json.loads(out_path.read_text()).get("logs") if out_path.exists() else None
    meta = {**machine_info(), "load_avg": os.getloadavg(), "time": time.strftime("%Y-%m-%d %H:%M")}
    data = {"meta": meta, "results": results, **({"logs": previous} if previous else {})}
    out_path.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {out_path}")


if __name__ == "__main__":
    main()
