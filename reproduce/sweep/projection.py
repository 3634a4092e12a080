"""The dry run's projection of a sweep: runs done and to do, env steps, and what the runs to do
cost: CPU and GPU hours, memory per run and disk, in units people read. Torch-free.

Every figure comes from a measurement in results/bench/ (docs/experiments.md, "What a sweep costs"):
- CPU hours: training-loop env steps per second of scripts/bench_baselines.py (walker_walk), and
  its acting rate for the evaluation episodes;
- GPU hours: the same on CUDA (bench_baselines.py --device cuda, bench_gpu.py) where it was run;
  otherwise, at `paper`, the published reference PUBLISHED_GPU, labelled as such; with
  --runs-per-job N, divided by the speedup bench_runs_per_device.py measured for N;
- memory per run: peak resident memory at the preset plus the replay's rows (bench_footprint.py);
- disk: the replay's compressed chunks (bench_replay.py), checkpoint.pt and checkpoint.prev.pt
  (bench_footprint.py), the CSVs and logs (bench_footprint.py --logs-from: real runs' bytes).
scripts/check_projection.py sets these projections against real runs at smoke and `small`.
"""
from __future__ import annotations

import functools
import json
import operator
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from reproduce.sweep.jobs import Job, RunState

REPLAY_BENCH = "replay_compression.json"
REPLAY_FORMAT = "npz-zlib-6"
"""The chunk format harness/replay.py writes (np.savez_compressed), as scripts/bench_replay.py names it."""
FOOTPRINT_BENCH = "footprint.json"
RUNS_PER_GPU_BENCH = "runs_per_gpu.json"


@dataclass(frozen=True)
class PublishedReference:
    """GPU hours someone published for a body of runs, spread evenly over its env steps."""

    gpu_hours: float
    gpu: str
    source: str
    experiments: str
    """What the hours cover: the paper's experiments, planned here at `paper` with its four seeds."""


PUBLISHED_GPU = PublishedReference(
    2000.0, "RTX 3090", "the MOSER paper, appendix D.3 (\"about 2000 GPU hours\")",
    "every experiment of the paper (reproduce paper --profile paper --dry-run, 4 seeds)")


@functools.lru_cache(maxsize=1)
def paper_env_steps() -> int:
    """Env steps of the paper's experiments at `paper` with 4 seeds (each run once): what
    PUBLISHED_GPU's hours are spread over. The trainer runs are their plans' (their cells'); an
    experiment of other work (Fig. 1's MINE pipeline, its own hooks) has no cells and plans none."""
    from reproduce.experiments import paper_experiments, plan
    from reproduce.sweep.jobs import train_job

    built: dict = {}  # each run's config once, however many experiments plan it
    runs = {r.run_dir(): r for name in paper_experiments() for r in plan(name, "paper", 4, here=False, built=built)}
    return sum(train_job(r).budget for r in runs.values())


@dataclass(frozen=True)
class Rate:
    """One benchmark row: how fast a method's runs go at a preset on one kind of device."""

    loop: float
    """Training-loop env steps per second (collection, acting and the updates' share)."""
    source: str
    evaluation: float | None = None
    """Env steps per second of acting alone (the evaluation episodes'); None where not measured."""


def load_benchmarks(bench_dir: str | Path) -> dict[tuple[str, str, str], Rate]:
    """(method, preset, 'cpu'|'gpu') -> its Rate from the benchmark JSONs (scripts/bench_*.py); the
    first file in name order wins."""
    from harness.envs.tasks import UnknownTaskError, get_task

    table: dict[tuple[str, str, str], Rate] = {}
    for path in sorted(Path(bench_dir).glob("*.json")):
        for row in _rows(path):
            if "training_loop_env_steps_per_s" not in row or "preset" not in row:
                continue
            method = row.get("method") or ("moser" if path.stem.startswith("moser") else None)
            kind = "gpu" if "gpu" in path.stem or "cuda" in str(row.get("device", "")) else "cpu"
            acting = None
            try:  # env steps per agent step over seconds per agent step
                if row.get("collect_ms_per_agent_step"):
                    acting = get_task(row.get("task", "walker_walk")).action_repeat / (row["collect_ms_per_agent_step"] / 1000)
            except UnknownTaskError:
                pass
            if method:
                table.setdefault((method, row["preset"], kind), Rate(float(row["training_loop_env_steps_per_s"]), path.name, acting))
    return table


def _read(path: Path) -> dict:
    """A benchmark JSON's top level ({} where it is missing or not a JSON object)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _rows(path: Path, data: dict | None = None) -> list[dict]:
    rows = (_read(path) if data is None else data).get("results", [])
    return [r for r in rows if isinstance(r, dict)] if isinstance(rows, list) else []


def load_footprint(bench_dir: str | Path) -> tuple[dict[tuple[str, str], dict], float | None]:
    """((method, preset) -> bench_footprint.py's row, CSV-and-log bytes per env step or None)."""
    path = Path(bench_dir) / FOOTPRINT_BENCH
    data = _read(path)
    rows = {(r["method"], r["preset"]): r for r in _rows(path, data) if {"method", "preset", "peak_rss_bytes"} <= r.keys()}
    try:
        logs = float(data["logs"]["bytes_per_env_step"])
    except (KeyError, TypeError, ValueError):
        logs = None
    return rows, logs


def runs_per_gpu_speedup(bench_dir: str | Path) -> dict[int, tuple[float, str]]:
    """N -> (how many runs' worth of env steps N runs sharing one GPU train together, what was
    measured) from scripts/bench_runs_per_device.py's runs_per_gpu.json (empty where not measured)."""
    out = {}
    for row in _rows(Path(bench_dir) / RUNS_PER_GPU_BENCH):
        if {"runs", "speedup"} <= row.keys():
            out.setdefault(int(row["runs"]), (float(row["speedup"]), f"{row.get('method')} at {row.get('preset')}"))
    return out


def replay_bytes_per_step(bench_dir: str | Path) -> dict[tuple[str, str], float]:
    """(task, 'moving'|'still') -> measured bytes per agent step of a replay chunk in the format
    harness/replay.py writes, of 3-channel 64x64 frames from a moving camera or a still one (empty
    when results/bench/replay_compression.json is absent)."""
    try:
        summary = json.loads((Path(bench_dir) / REPLAY_BENCH).read_text())["summary"][REPLAY_FORMAT]
        out = {(task, "moving"): float(n) for task, n in summary["bytes_per_step_by_task"].items()}
        out.update({(task, "still"): float(n) for task, n in summary.get("bytes_per_step_by_task_still_camera", {}).items()})
        return out
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def _task(job: Job) -> str | None:
    return dict(job.kwargs).get("task")


FRAME_BYTES = 3 * 64 * 64
"""The frames bench_replay.py measures: a method's rows scale from them by its own row size."""


def replay_disk(job: Job, per_step: dict[tuple[str, str], float], footprint: dict) -> float | None:
    """Bytes the replay of `job` takes on disk when it ends (None when its task was not measured):
    its replay rows times the task's measured bytes per step for its kind of camera (moving for the
    methods that move it, still otherwise, moving where still was not measured), scaled by its rows'
    size against 3x64x64 (footprint.json; else 2 for the two views of the multiview methods)."""
    from reproduce.registry import METHODS

    task = _task(job)
    spec = METHODS.get(job.method)
    camera = "moving" if spec is None or spec.env_variant == "active" else "still"
    rate = per_step.get((task, camera), per_step.get((task, "moving")))
    if not job.replay_rows or rate is None:
        return None
    row = footprint.get((job.method, job.profile))
    scale = row["replay_bytes_per_row"] / FRAME_BYTES if row else (2 if "multiview" in job.method else 1)
    return job.replay_rows * rate * scale


def run_memory(job: Job, footprint: dict[tuple[str, str], dict]) -> float | None:
    """Peak resident bytes of `job`: the measured peak of its method at its preset (libraries,
    model, optimiser, an update's activations) plus its full replay's rows in memory."""
    row = footprint.get((job.method, job.profile))
    return None if row is None else row["peak_rss_bytes"] + job.replay_rows * row["replay_bytes_per_row"]


def run_disk(job: Job, per_step: dict[tuple[str, str], float], footprint: dict, logs_per_step: float | None) -> dict[str, float | None]:
    """Bytes `job` leaves on disk when it ends, by part: replay, checkpoints (checkpoint.pt and
    checkpoint.prev.pt), CSVs and logs; a part is None where it was not measured."""
    row = footprint.get((job.method, job.profile))
    return {"replay": replay_disk(job, per_step, footprint), "checkpoints": None if row is None else 2 * row["checkpoint_bytes"],
            "logs": None if logs_per_step is None else job.budget * logs_per_step}


def gpu_rate(method: str, profile: str, bench: dict[tuple[str, str, str], Rate]) -> tuple[Rate, str] | None:
    """(Rate on one GPU, 'measured'|'published') for `method` at `profile`: the GPU benchmark where
    one was run, else PUBLISHED_GPU at `paper` (whose hours cover evaluations too); None elsewhere."""
    if (method, profile, "gpu") in bench:
        return bench[(method, profile, "gpu")], "measured"
    if profile == "paper":
        return Rate(paper_env_steps() / (PUBLISHED_GPU.gpu_hours * 3600), "PUBLISHED_GPU"), "published"
    return None


def run_hours(env_steps: int, evaluation_steps: float, rate: Rate | None, seed_steps: int = 0) -> float | None:
    """Hours of `env_steps` of training, the first `seed_steps` of them collection without updates,
    and `evaluation_steps` of evaluation episodes, at `rate` (acting alone where it was measured)."""
    if rate is None or rate.loop <= 0:
        return None
    if not rate.evaluation:  # only the whole loop was measured: every step at its rate
        return _hours(env_steps, rate.loop)
    seed_steps = min(seed_steps, env_steps)
    return _hours(env_steps - seed_steps, rate.loop) + _hours(seed_steps + evaluation_steps, rate.evaluation)


def _hours(steps: float, rate: float) -> float:
    return steps / rate / 3600


def fmt_hours(h: float | None) -> str:
    """Hours for people: '47,800', '12.5', '0.011' (no exponents); '-' when not measured."""
    if h is None:
        return "-"
    return f"{h:,.0f}" if h >= 100 else f"{h:.1f}" if h >= 0.1 else f"{h:.3f}"


def fmt_bytes(n: float | None) -> str:
    """Bytes for people: '590 MB', '6.1 GB', '1.2 TB' (decimal units); '-' when not measured."""
    if n is None:
        return "-"
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


COLUMNS = ("cpu_hours", "gpu_hours", "memory", "disk")


@dataclass
class Cost:
    """What a group of runs to do costs: per column, the sum over the runs measured (memory: the
    largest run) and how many runs were not measured."""

    runs: int = 0
    env_steps: int = 0
    known: dict = field(default_factory=lambda: dict.fromkeys(COLUMNS, 0.0))
    missing: dict = field(default_factory=lambda: dict.fromkeys(COLUMNS, 0))
    gpu_published: bool = False

    @classmethod
    def of_run(cls, env_steps: int, gpu_published: bool, **values: float | None) -> Cost:
        cost = cls(1, env_steps, gpu_published=gpu_published)
        for col, value in values.items():
            cost.known[col], cost.missing[col] = (0.0, 1) if value is None else (value, 0)
        return cost

    def add(self, other: Cost) -> None:
        self.runs += other.runs
        self.env_steps += other.env_steps
        self.gpu_published |= other.gpu_published
        for col in COLUMNS:
            merge = max if col == "memory" else operator.add
            self.known[col] = merge(self.known[col], other.known[col])
            self.missing[col] += other.missing[col]

    def value(self, col: str) -> float | None:
        """The column's figure; None when no run of it was measured."""
        return None if self.missing[col] == self.runs else self.known[col]


@dataclass(frozen=True)
class Measured:
    """Every measurement in a benchmark folder that the projection reads, loaded once."""

    bench_dir: str
    rates: dict
    footprint: dict
    logs_per_step: float | None
    replay_per_step: dict

    @classmethod
    def load(cls, bench_dir: str | Path) -> Measured:
        footprint, logs = load_footprint(bench_dir)
        return cls(str(bench_dir), load_benchmarks(bench_dir), footprint, logs, replay_bytes_per_step(bench_dir))


def job_cost(job: Job, left: int, measured: Measured) -> Cost:
    """The cost of `job` with `left` env steps to train: hours for those, memory and disk at its end."""
    gpu = gpu_rate(job.method, job.profile, measured.rates)
    evaluation = job.eval_env_steps * left / job.budget if job.budget else 0  # the evaluations still to come
    seed = max(0, job.seed_env_steps - (job.budget - left))  # seed steps not yet collected
    disk = run_disk(job, measured.replay_per_step, measured.footprint, measured.logs_per_step)
    return Cost.of_run(left, bool(gpu and gpu[1] == "published"),
                       cpu_hours=run_hours(left, evaluation, measured.rates.get((job.method, job.profile, "cpu")), seed),
                       gpu_hours=run_hours(left, evaluation, gpu and gpu[0], seed), memory=run_memory(job, measured.footprint),
                       disk=None if None in disk.values() else sum(disk.values()))


def plan_cost(jobs: list[Job], states: list[RunState], measured: Measured) -> dict[tuple[str, str], Cost]:
    """(method, profile) -> the Cost of its trainer runs still to do."""
    groups: dict[tuple[str, str], Cost] = defaultdict(Cost)
    for job, state in zip(jobs, states):
        if job.budget and state.status != "done":
            groups[(job.method, job.profile)].add(job_cost(job, max(0, state.budget - state.step), measured))
    return dict(groups)


def cost_row(name: str, profile: str, c: Cost) -> str:
    """One line of the cost table (cost_header's columns): '+' marks a figure that leaves out runs
    not measured, '*' GPU hours from the published reference, '-' nothing measured."""
    def cell(col: str, fmt) -> str:
        v = c.value(col)
        return fmt(v) + ("+" if v is not None and c.missing[col] else "")

    gpu = cell("gpu_hours", fmt_hours) + ("*" if c.gpu_published and c.value("gpu_hours") is not None else "")
    return (f"  {name:<15} {profile:<7} {c.runs:>5} {c.env_steps:>13,} {cell('cpu_hours', fmt_hours):>10} {gpu:>11} "
            f"{cell('memory', fmt_bytes):>10} {cell('disk', fmt_bytes):>10}")


def cost_header(first: str = "method") -> str:
    return (f"  {first:<15} {'profile':<7} {'runs':>5} {'env steps':>13} {'CPU hours':>10} {'GPU hours':>11} "
            f"{'RAM/run':>10} {'disk':>10}")


def cost_notes(bench_dir: str | Path, total: Cost, runs_per_job: int = 1) -> list[str]:
    """What the columns mean and where each number comes from; the GPU hours with N runs per job."""
    lines = [f"  CPU hours: one run per process at the benchmark's threads: training-loop env steps/s, and acting "
             f"alone for the seed steps and the evaluation episodes ({bench_dir}/baselines*.json, walker_walk); "
             "start-up not counted; '-': not measured; '+': leaves out runs not measured"]
    if total.gpu_published:
        lines.append(f"  GPU hours *: published reference, not measured here: {PUBLISHED_GPU.gpu_hours:,.0f} {PUBLISHED_GPU.gpu} "
                     f"hours from {PUBLISHED_GPU.source} for {PUBLISHED_GPU.experiments}, spread evenly over its "
                     f"{paper_env_steps():,} env steps (docs/experiments.md); scripts/gpu_check.sh measures ours")
    else:
        lines.append(f"  GPU hours: {bench_dir}/baselines_cuda.json or moser_gpu.json where measured; '-': no GPU "
                     "measurement and no published reference at that profile")
    if runs_per_job > 1 and total.value("gpu_hours") is not None:
        shared = runs_per_gpu_speedup(bench_dir).get(runs_per_job)
        if shared:
            lines.append(f"  with --runs-per-job {runs_per_job}: {fmt_hours(total.value('gpu_hours') / shared[0])} GPU hours: "
                         f"{runs_per_job} runs on one GPU train {shared[0]:.2f} runs' worth of env steps "
                         f"(measured, {shared[1]}: {bench_dir}/{RUNS_PER_GPU_BENCH})")
        else:
            lines.append(f"  with --runs-per-job {runs_per_job}: {fmt_hours(total.value('gpu_hours') / runs_per_job)} GPU hours if "
                         f"{runs_per_job} runs sharing one GPU each run as fast as alone: a lower bound, not measured "
                         "(scripts/bench_runs_per_device.py; docs/experiments.md, choosing N)")
    lines.append(f"  RAM/run: peak resident memory of one run at its end: measured peak at the preset "
                 f"({bench_dir}/{FOOTPRINT_BENCH}) plus its replay rows in memory; the column's total is the largest run. "
                 "GPU memory: not measured")
    lines.append(f"  disk: at the end of every run: compressed replay chunks ({bench_dir}/{REPLAY_BENCH}, per task), "
                 f"checkpoint.pt and checkpoint.prev.pt, CSVs and logs ({bench_dir}/{FOOTPRINT_BENCH}); videos: "
                 "none (save_video is off by default)")
    return lines


def format_plan(title: str, jobs: list[Job], states: list[RunState], bench_dir: str | Path, backend: str,
                runs_per_job: int = 1, list_runs: bool = True, notes: bool = True, measured: Measured | None = None) -> str:
    """The dry run: runs done / to do, env steps, the cost of the runs to do per method and profile
    (notes: and where each column comes from), and (list_runs) each run's state; `measured`: the
    benchmarks of bench_dir when the caller has them loaded already."""
    todo = [(j, s) for j, s in zip(jobs, states) if s.status != "done"]
    lines = [f"{title}: {len(jobs)} runs ({len(jobs) - len(todo)} done, {len(todo)} to do)"]
    total_steps = sum(s.budget for s in states)
    if total_steps:
        lines.append(f"env steps: {total_steps:,} in total, {sum(max(0, s.budget - s.step) for _, s in todo):,} to do")
    groups = plan_cost(jobs, states, measured or Measured.load(bench_dir))
    if groups:
        lines.append("projected cost of the runs to do:")
        lines.append(cost_header())
        total = Cost()
        for (method, profile), cost in sorted(groups.items()):
            lines.append(cost_row(method, profile, cost))
            total.add(cost)
        lines.append(cost_row("total", "", total))
        lines += cost_notes(bench_dir, total, runs_per_job) if notes else []
    lines.append(f"backend: {backend}")
    for j, s in zip(jobs, states) if list_runs else ():
        progress = f"{s.step:,} / {s.budget:,}" if s.budget else ""
        extra = f" (log: {s.log})" if s.status == "failed" else ""
        waits = f" [after {', '.join(j.depends)}]" if j.depends and s.status != "done" else ""
        lines.append(f"  {s.status:<12} {j.run_dir}  {progress}{waits}{extra}")
    return "\n".join(lines)
