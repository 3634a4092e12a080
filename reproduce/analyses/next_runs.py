"""`reproduce claims --next`: the runs that would settle the most undecided claims per CPU-hour.

Each undecided claim says what it needs (claims.Need: arms, tasks and seeds a side, the power
analysis's count for the paper's own difference, else the rule's minimum). A need's runs are the
seeds its arms lack on its tasks; a run costs the CPU hours the dry run projects for the env steps
it has left (reproduce/sweep/projection.py from results/bench). The ranking is greedy: take the need
that settles the most of a claim per CPU-hour of runs not taken yet, each claim worth one however
many needs it has, so a run several claims need is paid for (and queued) once. Needs above
`max_seeds` a side are out of reach: listed, never queued. Torch-free.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

# claims.py calls this module for --next, so it is read through the claims' own objects (a Verdict's
# needs; a Need's arms, tasks, seeds and why) rather than imported from there.

Key = tuple[str, str, str, int]
"""(method, variant, task, seed); variant '' is the default."""
QUEUE = Path("scripts/evidence_queue.txt")
LANE_ROOT = "/root/moser-evidence"
"""Where scripts/evidence_lanes.sh keeps its run directories (its $EVIDENCE_RUNS default)."""
HEADER = """\
# The claims' evidence runs, ranked by `reproduce claims --next --write-queue`: the runs that settle the
# most undecided claims per projected CPU-hour come first; a run that several claims need is listed once.
# One run per line: method task variant seed [overrides...]; the run directory is
# <runs>/<method>/<task>/small/<variant>/seed<seed>. Lanes read this file afresh before each run, so it
# may be rewritten while they work (a run in progress finishes either way).
"""


@dataclass
class Run:
    """One run to train, with what it costs and which claims ask for it."""

    key: Key
    hours: float
    """Projected CPU hours for the env steps it has left (math.inf: its method is not benchmarked)."""
    overrides: tuple[str, ...]
    run_dir: str
    claims: list[str] = field(default_factory=list)
    completes: list[str] = field(default_factory=list)
    """The needs (claim: comparison) this run is the last missing run of, in the ranking."""
    waits: str = ""
    """A run directory that must be finished before this one can start (Fig. 7's camera source)."""

    def line(self) -> str:
        """Its evidence-queue line."""
        method, variant, task, seed = self.key
        return " ".join([f"{method:<12} {task:<14} {variant or 'default'} {seed}", *self.overrides]).rstrip()

    def command(self, profile: str) -> str:
        """The command that trains it (what a lane runs)."""
        method, _, task, seed = self.key
        return " ".join(["reproduce train", f"--preset {profile}", f"--method {method}", f"--task {task}",
                         f"--seed {seed}", *self.overrides, f"--run-dir {self.run_dir}"])


def run_specs(profile: str, seeds: int) -> dict[Key, object]:
    """Every run an experiment defines at `profile` for seeds 0..seeds-1, by Key (RunSpecs)."""
    from reproduce.experiments import EXPERIMENTS, plan

    out, built = {}, {}  # built: each run's config once, however many experiments plan it
    for name in EXPERIMENTS:
        for r in plan(name, profile, seeds, built=built):  # an experiment without cells (Fig. 1) plans no trainer run
            out.setdefault((r.method, r.variant, r.task, r.seed), r)
    return out


def _key_of(run_dir: str) -> Key:
    """The Key of a run directory <root>/<method>/<task>/<profile>/<variant>/seed<k>."""
    from harness.rundir import RunDir

    key = RunDir(run_dir).layout()
    return key.method, key.variant, key.task, key.seed


def _progress(frame: pd.DataFrame) -> tuple[set[Key], dict[Key, int]]:
    """(finished runs, env steps logged by each unfinished one) in the frame load_runs read."""
    done, steps = set(), {}
    for (m, v, t, s, d), part in frame.groupby(["method", "variant", "task", "seed", "done"]):
        if d:
            done.add((m, v, t, int(s)))
        else:
            steps[(m, v, t, int(s))] = int(part["step"].max())
    return done, steps


class Planner:
    """Turns needs into Runs with their cost, each run built once."""

    def __init__(self, frame: pd.DataFrame, profile: str, max_seeds: int, root: str, bench: str | Path):
        from reproduce.sweep.projection import Measured

        self.frame, self.profile, self.root = frame, profile, root
        self.specs = run_specs(profile, max_seeds)
        self.done, self.steps = _progress(frame)
        self.measured = Measured.load(bench)
        self.runs: dict[Key, Run] = {}

    def run(self, key: Key) -> Run | None:
        """The Run of `key` (None: no experiment defines that variant on that task)."""
        if key not in self.runs:
            from reproduce.registry import RunSpec
            from reproduce.sweep.jobs import train_job
            from reproduce.sweep.projection import job_cost

            method, variant, task, seed = key
            spec = self.specs.get(key) or (RunSpec(method, task, seed, self.profile) if not variant else None)
            if spec is None:  # a variant its experiment runs on other tasks only (camera_variants: walker)
                like = next((r for (m, v, _, _), r in self.specs.items()
                             if (m, v) == (method, variant) and not r.depends), None)
                if like is None:
                    return None
                spec = RunSpec(method, task, seed, self.profile, like.overrides, variant)
            job = train_job(spec, self.root)
            left = max(0, job.budget - self.steps.get(key, 0))
            hours = job_cost(job, left, self.measured).value("cpu_hours")
            waits = next((d for d in job.depends if _key_of(d) not in self.done), "")
            self.runs[key] = Run(key, math.inf if hours is None else hours, tuple(dict(job.kwargs)["overrides"]),
                                 job.run_dir, waits=waits)
        return self.runs[key]

    def have(self, method: str, variant: str, task: str) -> set[int]:
        """The finished seeds of (method, variant) on `task`."""
        f = self.frame
        part = f[(f["method"] == method) & (f["variant"] == variant) & (f["task"] == task) & f["done"]]
        return set(part["seed"].astype(int))

    def runs_of(self, need) -> list[Key] | None:
        """The runs `need` lacks, camera sources first (None: a variant no experiment defines)."""
        keys = []
        for task in need.tasks:
            for arm in need.arms:
                have = self.have(arm.method, arm.variant, task)
                missing = [s for s in range(need.seeds + len(have)) if s not in have][:max(0, need.seeds - len(have))]
                for seed in missing:
                    run = self.run((arm.method, arm.variant, task, seed))
                    if run is None:
                        return None
                    if run.waits:
                        keys.append(_key_of(run.waits))
                        self.run(keys[-1])
                    keys.append((arm.method, arm.variant, task, seed))
        return list(dict.fromkeys(keys))


@dataclass
class Plan:
    """The ranked runs, and the needs left out (out of reach or not buildable) with why."""

    runs: list[Run]
    left_out: list[str]


def rank(judged: list[tuple], frame: pd.DataFrame, profile: str = "small", max_seeds: int = 10,
         root: str = LANE_ROOT, bench: str | Path = "results/bench") -> Plan:
    """The greedy ranking (module docstring) of the runs the undecided claims of `judged`
    (claims.judge_all's output: a decided claim needs nothing) need."""
    planner = Planner(frame, profile, max_seeds, root, bench)
    units, left_out, count = [], [], {}
    for claim, verdict in judged:
        if not verdict.needs:
            continue
        count[claim.id] = len(verdict.needs)
        for need in verdict.needs:
            keys = planner.runs_of(need) if need.seeds is not None and need.seeds <= max_seeds else None
            if need.seeds is None or need.seeds > max_seeds:
                seeds = "more than 1000" if need.seeds is None else need.seeds
                left_out.append(f"{claim.id}: {need.why} needs {seeds} seeds a side (above --max-seeds {max_seeds})")
            elif keys is None:
                left_out.append(f"{claim.id}: {need.why}: no experiment defines one of its runs")
            elif keys:
                units.append((claim.id, need, keys))
    for cid, _, keys in units:
        for k in keys:
            if cid not in planner.runs[k].claims:
                planner.runs[k].claims.append(cid)
    taken: dict[Key, Run] = {}
    while units:
        def score(unit) -> float:
            cost = sum(planner.runs[k].hours for k in unit[2] if k not in taken)
            return math.inf if cost == 0 else (1 / count[unit[0]]) / cost

        best = max(units, key=score)  # ties: the earlier claim
        units.remove(best)
        for k in best[2]:
            taken.setdefault(k, planner.runs[k])
        order = list(taken)
        last = max(best[2], key=order.index)  # the need is complete once its latest-ranked run is
        taken[last].completes.append(f"{best[0]}: {best[1].why}")
    return Plan(list(taken.values()), left_out)


def format_plan(plan: Plan, profile: str) -> str:
    """The ranking as printed: rank, CPU hours (and running total), the run, the claims it serves,
    the needs it completes, and the command that trains it."""
    from reproduce.sweep.projection import fmt_hours

    if not plan.runs:
        lines = ["no run to queue: every claim is decided or out of reach"]
    else:
        lines = [f"{len(plan.runs)} runs, ranked by undecided claims settled per projected CPU-hour "
                 "(a run several claims need counts once):"]
    total = 0.0
    for i, run in enumerate(plan.runs, 1):
        total += run.hours
        method, variant, task, seed = run.key
        hours = "-" if math.isinf(run.hours) else fmt_hours(run.hours)
        lines.append(f"{i:>3}. {method} {task} {variant or 'default'} seed{seed}: {hours} CPU-h "
                     f"(total {'-' if math.isinf(total) else fmt_hours(total)}); for {', '.join(run.claims)}"
                     + (f"; completes {'; '.join(run.completes)}" if run.completes else "")
                     + (f"; waits for {run.waits}" if run.waits else ""))
        lines.append(f"     {run.command(profile)}")
    lines += [f"out of reach: {why}" for why in plan.left_out]
    return "\n".join(lines)


def write_queue(plan: Plan, path: Path = QUEUE) -> tuple[int, int]:
    """Write the evidence queue (HEADER, then one line per ranked run that can start now); returns
    (runs written, runs left out because their camera source is not finished)."""
    from reproduce.results.collect import write_text_atomic

    ready = [r for r in plan.runs if not r.waits]
    waiting = [r for r in plan.runs if r.waits]
    text = HEADER + "".join(f"# waits for {r.waits}: {r.line()}\n" for r in waiting)
    write_text_atomic(text + "".join(r.line() + "\n" for r in ready), Path(path))
    return len(ready), len(waiting)
