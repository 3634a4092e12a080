"""`reproduce paper`: every experiment of the paper at one profile, each run planned once.

    reproduce paper --profile paper --dry-run        # per experiment and in total: runs, hours, memory, disk
    reproduce paper --profile smoke --workers 2      # train it all, then each experiment's CSV and figures

The experiments are reproduce.experiments.paper_experiments() (Fig. 1 to appendix E.4, not the
harness's own). A run two experiments share (Table 1 reads Fig. 3 and Fig. 4; Fig. 5b's own k is
Fig. 3's MOSER run) is trained and counted once, under the first experiment that plans it.
Every experiment goes through its hooks (reproduce/hooks.py): Fig. 1's MINE jobs join the same
sweep, and its own hooks collect and draw them.
"""
from __future__ import annotations

import argparse
import sys

from reproduce.commands.experiment import read_only_paths, refuse, run_jobs, selection_options, sweep_options, torch_threads
from reproduce.experiments import SEEDS, paper_experiments
from reproduce.hooks import Request, collect_and_draw, hooks_of
from reproduce.sweep.jobs import Job, run_state
from reproduce.sweep.projection import Cost, Measured, cost_header, cost_notes, cost_row, format_plan, plan_cost


def planned(req: Request) -> dict[str, list[Job]]:
    """Experiment -> the jobs first planned by it (its hooks' jobs), in paper order; req.seeds None:
    each experiment's default (Fig. 1 has its own)."""
    jobs: dict[str, list[Job]] = {}
    seen: set[str] = set()
    for name in paper_experiments():
        own = hooks_of(name).jobs(name, req)
        jobs[name] = [j for j in own if j.run_dir not in seen]
        seen.update(j.run_dir for j in own)
    return jobs


def format_paper_plan(profile: str, seeds: int, jobs: dict[str, list[Job]], bench_dir: str, backend: str,
                      runs_per_job: int) -> str:
    """Per experiment (its new runs only) and in total, then the per-method table of the whole plan."""
    measured = Measured.load(bench_dir)
    every = [j for group in jobs.values() for j in group]
    states = {j.run_dir: run_state(j) for j in every}
    trainer = sum(1 for j in every if j.budget)
    lines = [f"the paper, profile {profile}, {seeds} seed(s): {trainer} trainer runs and {len(every) - trainer} jobs of "
             "Fig. 1's pipeline, each planned once (a run shared with an earlier experiment counts there)",
             "runs to do per experiment:", cost_header("experiment")]
    total = Cost()
    for name, group in jobs.items():
        cost = Cost()
        for c in plan_cost(group, [states[j.run_dir] for j in group], measured).values():
            cost.add(c)
        untimed = [j for j in group if not j.budget and states[j.run_dir].status != "done"]
        if untimed:  # Fig. 1's MINE jobs: their own pipeline, not projected
            lines.append(f"  {name:<15} {profile:<7} {len(untimed):>5}  jobs of its own pipeline, not projected "
                         f"(reproduce {name} --dry-run)")
        else:
            lines.append(cost_row(name, profile, cost) if cost.runs else f"  {name:<15} {profile:<7} {0:>5}  (its runs are planned above)")
        total.add(cost)
    lines.append(cost_row("total", profile, total))
    lines += cost_notes(bench_dir, total, runs_per_job)
    lines.append("")
    lines.append(format_plan("per method", every, [states[j.run_dir] for j in every], bench_dir, backend,
                             runs_per_job, list_runs=False, notes=False, measured=measured))
    return "\n".join(lines)


def _collect_and_draw(name: str, req: Request) -> None:
    """One experiment's results and figures; one with nothing logged yet is a line, not the end of the others."""
    from reproduce.results.collect import ResultsError

    try:
        collect_and_draw(name, req)
    except ResultsError as err:
        print(f"[paper] {name}: {err}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """`reproduce paper [--profile P] [--dry-run] [sweep options]`."""
    p = argparse.ArgumentParser(prog="reproduce paper", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    selection_options(p, methods=False, tasks=False)  # the paper is every task: `reproduce <experiment> --tasks` restricts one
    sweep_options(p)
    args = p.parse_args(argv)
    args.tasks = args.methods = None
    try:
        seeds = SEEDS[args.profile] if args.seeds is None else args.seeds
        req = Request.from_args(args)
        jobs = planned(req)
    except ValueError as err:  # ExperimentError, ConfigError, a hook's own refusal
        return refuse("reproduce paper", err)
    if args.dry_run:
        problem = read_only_paths(args)
        if problem:
            return refuse("reproduce paper", problem)
        backend = (f"local, {max(args.workers, args.runs_per_job)} worker(s) x {torch_threads(args)} torch thread(s)"
                   if args.backend == "local" else f"slurm, {args.cpus} CPUs, {args.gpus} GPUs, {args.runs_per_job} run(s) per job")
        print(format_paper_plan(args.profile, seeds, jobs, args.bench, backend, args.runs_per_job))
        return 0
    every = [j for group in jobs.values() for j in group]
    if args.collect_only:  # every experiment's CSV and figures from what its runs have logged so far
        for name in jobs:
            _collect_and_draw(name, req)
        return 0
    try:
        report = run_jobs(every, args, "paper")
    except RuntimeError as err:
        return refuse("reproduce paper", err)
    except KeyboardInterrupt:
        print("reproduce paper: interrupted; the same command again resumes every run", file=sys.stderr)
        return 130
    print(report.summary())
    for name in jobs:
        _collect_and_draw(name, req)
    return 0 if report.ok else 1
