"""`reproduce paper`: every experiment of the paper at one profile, each run planned once.

    reproduce paper --profile paper --dry-run        # per experiment and in total: runs, hours, memory, disk
    reproduce paper --profile smoke --workers 2      # train it all, then each experiment's CSV and figures

The experiments are reproduce.experiments.paper_experiments() (Fig. 1 to appendix E.4, not the
harness's own). A run two experiments share (Table 1 reads Fig. 3 and Fig. 4; Fig. 5b's own k is
Fig. 3's MOSER run) is trained and counted once, under the first experiment that plans it.
Fig. 1's MINE jobs go through the same sweep, and its own pipeline collects and draws them.
"""
from __future__ import annotations

import argparse
import sys

from reproduce.commands.experiment import collect_results, refuse, run_jobs, selection_options, sweep_options, torch_threads
from reproduce.experiments import EXPERIMENTS, SEEDS, ExperimentError, paper_experiments, plan
from reproduce.registry import load
from reproduce.sweep.jobs import Job, run_state, train_job
from reproduce.sweep.projection import Cost, Measured, cost_header, cost_notes, cost_row, format_plan, plan_cost


def planned(profile: str, seeds: int | None, root: str, here: bool) -> tuple[dict[str, list], dict[str, list[Job]]]:
    """(experiment -> its RunSpecs, experiment -> the jobs first planned by it), in paper order; seeds
    None: each experiment's default (Fig. 1 has its own)."""
    specs: dict[str, list] = {}
    jobs: dict[str, list[Job]] = {}
    seen: set[str] = set()
    for name in paper_experiments():
        exp = EXPERIMENTS[name]
        if exp.kind == "jobs":
            own = load(exp.jobs)(profile, seeds)
        else:
            specs[name] = plan(name, profile, seeds, here=here)
            own = [train_job(r, root) for r in specs[name]]
        jobs[name] = [j for j in own if j.run_dir not in seen]
        seen.update(j.run_dir for j in own)
    return specs, jobs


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
        specs, jobs = planned(args.profile, args.seeds, args.runs, here=args.backend == "local")
    except (ExperimentError, ValueError) as err:
        return refuse("reproduce paper", err)
    if args.dry_run:
        backend = (f"local, {max(args.workers, args.runs_per_job)} worker(s) x {torch_threads(args)} torch thread(s)"
                   if args.backend == "local" else f"slurm, {args.cpus} CPUs, {args.gpus} GPUs, {args.runs_per_job} run(s) per job")
        print(format_paper_plan(args.profile, seeds, jobs, args.bench, backend, args.runs_per_job))
        return 0
    every = [j for group in jobs.values() for j in group]
    if args.collect_only:  # every experiment's CSV and figures from what its runs have logged so far
        for name, runs in specs.items():
            collect_results(name, runs, args)
        return 0
    try:
        report = run_jobs(every, args, "paper")
    except RuntimeError as err:
        return refuse("reproduce paper", err)
    except KeyboardInterrupt:
        print("reproduce paper: interrupted; the same command again resumes every run", file=sys.stderr)
        return 130
    print(report.summary())
    for name, runs in specs.items():
        collect_results(name, runs, args)
    for name in jobs:
        if name == "fig1":  # its own pipeline collects and draws its jobs, skipping every finished one
            from reproduce.commands.experiment import fig1_main

            fig1_main(["--profile", args.profile, "--out", args.results, *(["--seeds", str(args.seeds)] if args.seeds else [])])
        elif name not in specs:
            print(f"reproduce paper: {name} runs its own jobs; `reproduce {name} --profile {args.profile}` draws it")
    return 0 if report.ok else 1
