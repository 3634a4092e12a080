"""Benchmark: N runs sharing one device, against one alone (not a test): what `--runs-per-job N` buys.

For each N, N processes start together, each timing one method's training loop at one preset on
`--device` (scripts/bench_baselines.py: its updates and its collection, rendering on the CPU), and
their env steps per second are summed. speedup(N) = that sum over the rate of one process alone:
N when the runs do not slow each other, 1 when the device was already full. The dry run divides a
plan's GPU hours by the speedup measured for its --runs-per-job (reproduce/sweep/projection.py),
reading results/bench/runs_per_gpu.json (device cuda); runs_per_cpu.json records the same on CPU
cores. Each process gets --threads torch threads, so N x threads should not exceed the cores.

    python scripts/bench_runs_per_device.py --device cuda --runs 1 2 4      # on a GPU machine
    python scripts/bench_runs_per_device.py --device cpu --runs 1 2 --preset smoke --threads 1
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def together(n: int, args, folder: Path) -> list[float]:
    """Env steps per second of each of `n` bench_baselines.py processes started at once."""
    outs = [folder / f"n{n}_{i}.json" for i in range(n)]
    cmd = [sys.executable, str(HERE / "bench_baselines.py"), "--methods", args.method, "--presets", args.preset,
           "--device", args.device, "--threads", str(args.threads), "--updates", str(args.updates),
           "--steps", str(args.steps), "--task", args.task]
    procs = [subprocess.Popen([*cmd, "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for out in outs]
    for proc in procs:
        _, err = proc.communicate()
        if proc.returncode:
            raise SystemExit(f"bench_runs_per_device: a run of {n} failed:\n{err[-1500:]}")
    return [json.loads(out.read_text())["results"][0]["training_loop_env_steps_per_s"] for out in outs]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cuda")
    p.add_argument("--runs", nargs="+", type=int, default=[1, 2])
    p.add_argument("--method", default="moser")
    p.add_argument("--preset", default="paper")
    p.add_argument("--task", default="walker_walk")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--updates", type=int, default=3)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--out", default=None, help="default results/bench/runs_per_gpu.json (cuda), runs_per_cpu.json (cpu)")
    args = p.parse_args()
    runs = sorted(set([1, *args.runs]))
    rows, alone = [], None
    with tempfile.TemporaryDirectory() as tmp:
        for n in runs:
            t = time.perf_counter()
            rates = together(n, args, Path(tmp))
            alone = alone or rates[0]
            rows.append({"method": args.method, "preset": args.preset, "device": args.device, "runs": n,
                         "env_steps_per_s_each": rates, "aggregate_env_steps_per_s": sum(rates),
                         "speedup": sum(rates) / alone})
            print(f"{n} run(s) on {args.device}: {sum(rates):7.1f} env steps/s together, speedup {sum(rates) / alone:.2f} "
                  f"({time.perf_counter() - t:.0f} s)", flush=True)
    from harness.precision import machine_info

    out = Path(args.out or f"results/bench/runs_per_{'gpu' if args.device.startswith('cuda') else 'cpu'}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {**machine_info(), "load_avg": os.getloadavg(), "time": time.strftime("%Y-%m-%d %H:%M"), "threads": args.threads}
    out.write_text(json.dumps({"meta": meta, "results": rows}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
