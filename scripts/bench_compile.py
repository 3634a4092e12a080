"""Benchmark: does torch.compile of a scan pay for MOSER's `small` update here? (not a test)

Two agents with the same weights and synthetic replay (scripts/bench_moser.py make_agent): one
eager, one with the chosen RSSM scans wrapped in torch.compile (inductor, static shapes). Each
times whole updates (`agent.train(1)`, CPU seconds at one thread), interleaved so load changes hit
both alike. The compiled agent's first update (compilation included) is reported apart, with any
later update slower than the first eager one's, which would be a recompilation. Saves
results/bench/compile_<targets>.json with the machine and the load average.

    OMP_WAIT_POLICY=PASSIVE python scripts/bench_compile.py [--targets imagine] [--precision auto] [--reps 5]

Compiled kernels draw their own random numbers, so the two agents' updates differ in their
samples (not in cost).
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch loads OpenMP: no spin-waiting beside other jobs

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import torch  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "scripts")]

TARGETS = ("imagine", "observe")
"""RSSM methods that may be compiled: the 15-step imagination (forward and, through autograd, its
backward) and the 32-step posterior filter."""


def main(argv: list[str] | None = None) -> int:
    from bench_floor import _timed, summary
    from bench_moser import make_agent

    from harness.precision import machine_info, precision_name, resolve_precision

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--targets", nargs="+", choices=TARGETS, default=["imagine"])
    p.add_argument("--precision", default="auto", choices=("fp32", "bf16", "auto"))
    p.add_argument("--preset", default="small")
    p.add_argument("--reps", type=int, default=5, help="timed updates per agent, after one warm-up each")
    p.add_argument("--out", default=None, help="default results/bench/compile_<targets>.json")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    meta = {**machine_info(), "threads": 1, "precision": args.precision,
            "resolved": precision_name(resolve_precision(args.precision, "cpu")), "preset": args.preset,
            "targets": args.targets, "load_average_at_start": os.getloadavg(),
            "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    print(f"[compile] {meta['cpu_model']} | {meta['resolved']} | load {meta['load_average_at_start']}", flush=True)
    _, eager = make_agent(args.preset, args.precision, torch.device("cpu"))
    _, compiled = make_agent(args.preset, args.precision, torch.device("cpu"))
    rssm = compiled.wm.rssm
    for name in args.targets:
        setattr(rssm, name, torch.compile(getattr(rssm, name), dynamic=False))
    warm_eager, _ = _timed(lambda: eager.train(1))
    first_compiled, first_wall = _timed(lambda: compiled.train(1))
    print(f"[compile] first update: eager {warm_eager:.2f} s, compiled {first_compiled:.1f} s CPU "
          f"({first_wall:.1f} s wall, compilation included)", flush=True)
    times: dict[str, list[float]] = {"eager": [], "compiled": []}
    for rep in range(args.reps):
        for name, agent in (("eager", eager), ("compiled", compiled)):
            times[name].append(_timed(lambda: agent.train(1))[0])
        print(f"[compile] rep {rep + 1}: eager {times['eager'][-1]:.3f} s, compiled {times['compiled'][-1]:.3f} s",
              flush=True)
    result = {name: summary(t) for name, t in times.items()}
    result["first_update_cpu_s"] = {"eager": warm_eager, "compiled": first_compiled, "compiled_wall_s": first_wall}
    result["recompiled"] = [t for t in times["compiled"] if t > 10 * max(warm_eager, 1e-9)]
    result["speedup_median"] = result["eager"]["median"] / result["compiled"]["median"]
    meta["load_average_at_end"] = os.getloadavg()
    out = Path(args.out or ROOT / "results" / "bench" / f"compile_{'_'.join(args.targets)}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"meta": meta, "result": result}, indent=1))
    print(f"[compile] median update: eager {result['eager']['median']:.3f} s, compiled "
          f"{result['compiled']['median']:.3f} s ({result['speedup_median']:.2f}x); saved {out}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
