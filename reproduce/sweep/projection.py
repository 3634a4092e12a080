"""The dry run's projection of a sweep: runs done and to do, env steps, the CPU and GPU hours the
runs to do take (from the benchmark JSONs of scripts/bench_*.py in results/bench/) and the disk their
replays take (from scripts/bench_replay.py's measured bytes per agent step). Torch-free."""
from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from reproduce.sweep.jobs import Job, RunState

REPLAY_BENCH = "replay_compression.json"
REPLAY_FORMAT = "npz-zlib-6"
"""The chunk format harness/replay.py writes (np.savez_compressed), as scripts/bench_replay.py names it."""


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
    """Hours for people: '47,800', '12.5', '0.011' (no exponents)."""
    if h is None:
        return "no benchmark"
    return f"{h:,.0f}" if h >= 100 else f"{h:.1f}" if h >= 0.1 else f"{h:.3f}"


def fmt_bytes(n: float) -> str:
    """Bytes for people: '590 MB', '6.1 GB', '1.2 TB' (decimal units)."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def replay_bytes_per_step(bench_dir: str | Path) -> dict[str, float]:
    """task -> measured bytes per agent step of a replay chunk in the format harness/replay.py writes
    (3-channel 64x64 frames; empty when results/bench/replay_compression.json is absent)."""
    try:
        summary = json.loads((Path(bench_dir) / REPLAY_BENCH).read_text())["summary"][REPLAY_FORMAT]
        return {task: float(n) for task, n in summary["bytes_per_step_by_task"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def replay_disk(job: Job, per_step: dict[str, float]) -> float | None:
    """Bytes the replay of `job` takes on disk when it ends (None when its task was not measured):
    its agent steps (a reset row per episode included) times the task's measured bytes per step,
    doubled for the two stacked views of the multiview methods."""
    from harness.envs.tasks import TASKS

    task = dict(job.kwargs).get("task")
    if not job.budget or task not in per_step or task not in TASKS:
        return None
    rows = TASKS[task].replay_rows(job.budget)
    return rows * per_step[task] * (2 if "multiview" in job.method else 1)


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
        tot = {k: "no benchmark" if v[1] == n else _fmt_h(v[0]) + (f" (+{v[1]} runs with no benchmark)" if v[1] else "")
               for k, v in sums.items()}
        lines.append(f"  total CPU hours {tot['cpu']}; GPU hours {tot['gpu']}")
    per_step = replay_bytes_per_step(bench_dir)
    disks = [replay_disk(j, per_step) for j in jobs if j.budget]
    if disks and per_step:
        known = [d for d in disks if d is not None]
        unknown = f" (+{len(disks) - len(known)} runs of unmeasured tasks)" if len(known) < len(disks) else ""
        lines.append(f"disk: replays {fmt_bytes(sum(known))} when every run has ended{unknown} (compressed chunks, "
                     f"bytes per agent step measured per task: {bench_dir}/{REPLAY_BENCH}); checkpoints add two model "
                     "copies per run (about 10-25 MB each at `small`, measured; not projected at `paper`)")
    lines.append(f"backend: {backend}")
    for j, s in zip(jobs, states):
        progress = f"{s.step:,} / {s.budget:,}" if s.budget else ""
        extra = f" (log: {s.log})" if s.status == "failed" else ""
        waits = f" [after {', '.join(j.depends)}]" if j.depends and s.status != "done" else ""
        lines.append(f"  {s.status:<12} {j.run_dir}  {progress}{waits}{extra}")
    return "\n".join(lines)
