"""Benchmark: one `small` run's wall time under two versions of the code, side by side (not a test).

Starts two `reproduce train` processes at the same moment, one from an earlier commit's tree
(`--before DIR`, a `git archive` copy) and one from this working tree, each at one torch thread
on the same task, seed and preset, so that each runs beside the other exactly as an evidence lane
runs beside its neighbour. Both stop at `--steps` env steps. From each run directory it reads
`wall_s` at every evaluation (eval.csv) and at the last training row (train.csv), and the
resolved configs, whose differences it lists (a speed comparison needs the same learning math:
pass the variant's overrides with `--after-overrides` when the default moved). Saves
results/bench/run_level_<method>.json with the machine, the load and both trees.

    mkdir -p /tmp/before && git archive 1ac1e4e | tar -x -C /tmp/before
    python scripts/bench_run_level.py --before /tmp/before --steps 20000 \
        --after-overrides intrinsic.amim_form=posterior_entropy sensory.log_std_min=-5 ...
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

LAUNCH = "import sys; sys.argv[0] = 'reproduce'; from reproduce.cli import main; raise SystemExit(main())"
"""Run the `reproduce` command of whichever tree is first on PYTHONPATH (the installed console
script would always import this working tree)."""


def launch(tree: Path, run_dir: Path, args, overrides: list[str]) -> subprocess.Popen:
    """Start `reproduce train` from `tree` into `run_dir`; its output goes to run_dir/../<name>.log."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_WAIT_POLICY": "PASSIVE", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    cmd = [sys.executable, "-c", LAUNCH, "train", "--method", args.method, "--task", args.task, "--preset", args.preset,
           "--seed", str(args.seed), "threads=1", f"total_env_steps={args.steps}", *overrides, "--run-dir", str(run_dir)]
    log = open(run_dir.parent / f"{run_dir.name}.log", "w")
    return subprocess.Popen(cmd, cwd=tree, env=env, stdout=log, stderr=subprocess.STDOUT)


def wall_by_step(run: Path, name: str) -> dict[int, float]:
    """{env step: wall_s} from a run's CSV `name` (the last row per step; RunDir.rows reads it)."""
    from harness.rundir import RunDir

    frame = RunDir(run).rows(name, needed=("step", "wall_s"))
    return {} if frame is None else {int(step): float(wall) for step, wall in zip(frame["step"], frame["wall_s"])}


def config_differences(a: dict, b: dict) -> list[str]:
    """'key: before -> after' for each dotted key whose value differs (harness.config.config_diff),
    run-local paths left out."""
    from harness.config import config_diff
    from harness.rundir import dotted

    return [f"{k}: {dotted(a, k)!r} -> {dotted(b, k)!r}" for k in config_diff(a, b) if k not in {"run_dir", "runs_root"}]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--before", required=True, metavar="DIR", help="a copy of the earlier commit's tree")
    p.add_argument("--method", default="moser")
    p.add_argument("--task", default="walker_walk")
    p.add_argument("--preset", default="small")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=20_000, help="env steps each run trains (evaluations at every 10k)")
    p.add_argument("--before-overrides", nargs="*", default=[])
    p.add_argument("--after-overrides", nargs="*", default=[])
    p.add_argument("--label", default="")
    p.add_argument("--out", default=None, help="default results/bench/run_level_<method>.json")
    args = p.parse_args(argv)
    from harness.precision import machine_info
    from harness.rundir import RunDir

    work = Path(tempfile.mkdtemp(prefix="run_level_"))
    trees = {"before": (Path(args.before).resolve(), args.before_overrides), "after": (ROOT, args.after_overrides)}
    meta = {**machine_info(), "load_average_at_start": os.getloadavg(), "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "label": args.label, "method": args.method, "task": args.task, "preset": args.preset, "seed": args.seed,
            "steps": args.steps, "trees": {k: str(v[0]) for k, v in trees.items()}, "work": str(work)}
    print(f"[run-level] {meta['cpu_model']} | load {meta['load_average_at_start']} | runs under {work}", flush=True)
    procs = {}
    for name, (tree, overrides) in trees.items():
        procs[name] = launch(tree, work / name, args, overrides)
    t0 = time.perf_counter()
    while any(pr.poll() is None for pr in procs.values()):
        time.sleep(30)
        done = {n: max(wall_by_step(work / n, "train"), default=0) for n in procs}
        print(f"[run-level] {time.perf_counter() - t0:6.0f} s: " + ", ".join(f"{n} at {s:,} env steps" for n, s in done.items()),
              flush=True)
    rows = {}
    for name, pr in procs.items():
        if pr.returncode:
            print(f"[run-level] {name} failed (exit {pr.returncode}); see {work / (name + '.log')}", file=sys.stderr)
            return 1
        run = RunDir(work / name)
        rows[name] = {"eval_wall_s": wall_by_step(run.path, "eval"), "train_wall_s": wall_by_step(run.path, "train"),
                      "config": run.config()}
    diffs = config_differences(rows["before"]["config"], rows["after"]["config"])
    meta["load_average_at_end"] = os.getloadavg()
    final = {n: r["eval_wall_s"].get(args.steps) for n, r in rows.items()}
    result = {"meta": meta, "config_differences": diffs, "final_wall_s": final,
              "runs": {n: {k: v for k, v in r.items() if k != "config"} for n, r in rows.items()}}
    out = Path(args.out or ROOT / f"results/bench/run_level_{args.method}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print("| code | " + " | ".join(f"wall_s at {s // 1000}k" for s in sorted(rows["after"]["eval_wall_s"])) + " |")
    print("|---|" + "---|" * len(rows["after"]["eval_wall_s"]))
    for n, r in rows.items():
        print(f"| {n} | " + " | ".join(f"{r['eval_wall_s'].get(s, float('nan')):.0f}" for s in sorted(rows["after"]["eval_wall_s"])) + " |")
    if final["before"] and final["after"]:
        print(f"before / after at {args.steps:,} env steps: {final['before'] / final['after']:.2f}x")
    print("config differences: " + ("; ".join(diffs) if diffs else "none"))
    print(f"saved {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
