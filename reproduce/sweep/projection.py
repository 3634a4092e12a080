"""The dry run's projection of a sweep: runs done and to do, env steps, and the CPU and GPU hours
the runs to do take, from the benchmark JSONs of scripts/bench_*.py (results/bench/). Torch-free."""
from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from reproduce.sweep.jobs import Job, RunState

def load_benchmarks(bench_dir: str | Path) -> dict[tuple[str, str, str], tuple[float, str]]:
    """(method, preset, 'cpu'|'gpu') -> (training-loop env steps per second, source file) from the
    benchmark JSONs (scripts/bench_*.py); the first file in name order wins."""
    table: dict[tuple[str, str, str], tuple[float, str]] = {}
    for path in sorted(Path(bench_dir).glob("*.json")):
        try:
            rows = json.loads(path.read_text()).get("results", [])
        except (OSError, ValueError, AttributeError):
            continue
        for row in rows if isinstance(rows, list) else []:
            if not isinstance(row, dict) or "training_loop_env_steps_per_s" not in row or "preset" not in row:
                continue
            method = row.get("method") or ("moser" if path.stem.startswith("moser") else None)
            kind = "gpu" if "gpu" in path.stem or "cuda" in str(row.get("device", "")) else "cpu"
            if method:
                table.setdefault((method, row["preset"], kind), (float(row["training_loop_env_steps_per_s"]), path.name))
    return table


def _hours(steps: int, rate: tuple[float, str] | None) -> float | None:
    return None if rate is None or rate[0] <= 0 else steps / rate[0] / 3600


def _fmt_h(h: float | None) -> str:
    return "no benchmark" if h is None else f"{h:.3g}"


def format_plan(title: str, jobs: list[Job], states: list[RunState], bench_dir: str | Path, backend: str) -> str:
    """The dry run: runs done / to do, env steps, projected CPU and GPU hours per method and profile."""
    todo = [(j, s) for j, s in zip(jobs, states) if s.status != "done"]
    lines = [f"{title}: {len(jobs)} runs ({len(jobs) - len(todo)} done, {len(todo)} to do)"]
    total = sum(s.budget for s in states)
    left = {j.run_dir: max(0, s.budget - s.step) for j, s in todo}
    if total:
        lines.append(f"env steps: {total:,} in total, {sum(left.values()):,} to do")
    bench = load_benchmarks(bench_dir)
    groups: dict[tuple[str, str], list[Job]] = defaultdict(list)
    for j, _ in todo:
        if j.budget:
            groups[(j.method, j.profile)].append(j)
    if groups:
        lines.append(f"projected hours of the runs to do (training-loop env steps/s from {bench_dir}/*.json, "
                     f"measured on walker_walk; one run per process at the benchmark's threads):")
        lines.append(f"  {'method':<13} {'profile':<8} {'runs':>5} {'env steps':>12} {'CPU hours':>13} {'GPU hours':>13}")
        sums = {"cpu": [0.0, 0], "gpu": [0.0, 0]}
        for (method, profile), group in sorted(groups.items()):
            steps = sum(left[j.run_dir] for j in group)
            cells = {}
            for kind in ("cpu", "gpu"):
                h = _hours(steps, bench.get((method, profile, kind)))
                cells[kind] = _fmt_h(h)
                if h is None:
                    sums[kind][1] += len(group)
                else:
                    sums[kind][0] += h
            lines.append(f"  {method:<13} {profile:<8} {len(group):>5} {steps:>12,} {cells['cpu']:>13} {cells['gpu']:>13}")
        n = sum(len(g) for g in groups.values())
        tot = {k: "no benchmark" if v[1] == n else f"{v[0]:.3g}" + (f" (+{v[1]} runs with no benchmark)" if v[1] else "")
               for k, v in sums.items()}
        lines.append(f"  total CPU hours {tot['cpu']}; GPU hours {tot['gpu']}")
    lines.append(f"backend: {backend}")
    for j, s in zip(jobs, states):
        progress = f"{s.step:,} / {s.budget:,}" if s.budget else ""
        extra = f" (log: {s.log})" if s.status == "failed" else ""
        waits = f" [after {', '.join(j.depends)}]" if j.depends and s.status != "done" else ""
        lines.append(f"  {s.status:<12} {j.run_dir}  {progress}{waits}{extra}")
    return "\n".join(lines)
