"""`reproduce <experiment>`, `reproduce ablation`, `reproduce status`: plan, run and watch sweeps.

    reproduce fig3 --profile smoke --tasks walker_walk --methods moser mf_multiview --workers 2
    reproduce fig3 --profile paper --seeds 4 --dry-run          # runs, env steps, projected hours
    reproduce fig3 --profile paper --backend slurm --partition gpu --gpus 1 --time 1440
    reproduce ablation --remove amim --profile small            # MOSER default + w/o AMIM (Table 2)
    reproduce status fig3 --profile smoke                       # done / running / stopped / failed

An experiment (reproduce/experiments.py) expands into runs; each run lives in its run directory
under --runs and resumes from its checkpoint, so the same command again (after a kill, a crash or
a time-out) finishes the sweep: finished runs are skipped, a failed run is retried once per
invocation, runs waiting on another run's camera (Fig. 7) start once it is DONE. When the sweep
ends, reproduce.results.collect writes results/<experiment>.csv from everything every run has logged
(finished, unfinished and failed runs alike, the latter two named);
`reproduce plot <experiment>` draws it. Each run's output goes to <run_dir>/log.txt (local) or
<run_dir>/slurm-<job id>.out (SLURM). With --backend slurm this process submits job arrays and
waits for them (runs depending on others are submitted once their sources are DONE), so start it
under tmux, screen or nohup: reproduce/sweep/slurm.py.
"""
from __future__ import annotations

import argparse
import os
import sys
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

from harness.rundir import scan
from reproduce.experiments import EXPERIMENTS, PROFILES, ExperimentError, plan, reused_variants
from reproduce.hooks import Request, collect_and_draw, hooks_of
from reproduce.registry import ABLATIONS, PROFILES as PROFILE_COSTS
from reproduce.sweep.jobs import Job, SweepReport, run_local, run_state, train_job, trained_env_steps
from reproduce.sweep.projection import format_plan

SWEEP_FLAGS = ("--backend", "--workers", "--threads-per-worker", "--dry-run", "--partition", "--time", "--gpus",
               "--cpus", "--mem", "--array-parallelism", "--max-requeues", "--poll-s")


# ----------------------------------------------------------------------------- options
def at_least(low: float, kind=int):
    """An argparse type: a number of `kind` >= `low`, else argparse's one-line error."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{text} is below {low:g}")
        return value
    parse.__name__ = f"{kind.__name__} >= {low:g}"
    return parse


def selection_options(p: argparse.ArgumentParser, methods: bool = True, profile_default: str | None = "smoke",
                      tasks: bool = True) -> None:
    """--profile, --seeds, --tasks, --methods, --runs: which runs."""
    p.add_argument("--profile", "--preset", dest="profile", default=profile_default, choices=PROFILES,
                   help=f"one of {', '.join(PROFILES)} (default {profile_default})")
    p.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default: smoke 1, small 2, paper 4; "
                   "collection takes every seed that has logged an evaluation under --runs)")
    if tasks:
        p.add_argument("--tasks", nargs="+", default=None, help="restrict to these tasks (default: the experiment's)")
    if methods:
        p.add_argument("--methods", nargs="+", default=None, help="restrict to these methods (default: the experiment's)")
    p.add_argument("--runs", default="runs", help="root of the run directories (default runs)")


def sweep_options(p: argparse.ArgumentParser) -> None:
    """Backend, parallelism, SLURM resources and --dry-run."""
    p.add_argument("--backend", choices=("local", "slurm"), default="local")
    p.add_argument("--workers", type=at_least(1), default=1, help="local: runs trained at once, one process each (default 1)")
    p.add_argument("--threads-per-worker", type=at_least(1), default=None,
                   help="torch threads per run (default: local CPUs // workers; slurm: --cpus)")
    p.add_argument("--dry-run", action="store_true", help="print the plan and projected hours; train nothing")
    p.add_argument("--collect-only", action="store_true",
                   help="train nothing: collect what every run has logged so far (unfinished ones included) and draw")
    p.add_argument("--results", default="results", help="folder of results/<experiment>.csv (default results)")
    p.add_argument("--replace", action="store_true", help="collection drops the rows of runs the previous "
                   "results/<experiment>.csv held but --runs no longer has (default: they are kept)")
    p.add_argument("--figures", default="paper_figures", help="folder of the figures and tables drawn at the end "
                   "(default paper_figures)")
    p.add_argument("--bench", default=DEFAULT_BENCH, help="benchmark JSONs the dry run projects hours from "
                   "(default results/bench: where it is missing, as outside the repository, hours are '-')")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    s = p.add_argument_group("slurm")
    s.add_argument("--partition", default=None)
    s.add_argument("--time", type=at_least(1), default=24 * 60, help="time limit per job in minutes (default 1440); "
                   "a run that reaches it is requeued and resumes from its checkpoint")
    s.add_argument("--gpus", type=at_least(0), default=0, help="GPUs per run (default 0)")
    s.add_argument("--cpus", type=at_least(1), default=2, help="CPUs per run (default 2)")
    s.add_argument("--mem", type=at_least(0.001, float), default=None, help="memory per run in GB (default: the cluster's)")
    s.add_argument("--array-parallelism", type=at_least(1), default=64, help="array tasks running at once (default 64)")
    p.add_argument("--runs-per-job", type=at_least(1), default=1,
                   help="runs trained at once in one job, one process each, sharing its GPU (slurm: one task; "
                        "local: the same as --workers N); default 1")
    s.add_argument("--max-requeues", type=at_least(0), default=10, help="time-outs a run may be requeued after (default 10)")
    s.add_argument("--poll-s", type=at_least(0.01, float), default=10.0, help="seconds between looks at the queue (default 10)")


DEFAULT_BENCH = "results/bench"


def read_only_paths(args) -> str | None:
    """Why a read-only command's paths are not what it expects (None when they are): a --bench folder
    that does not exist would drop every measurement from the projection without a word. A missing
    --runs is normal before the first run, so it is a note on stderr, not an error."""
    bench = getattr(args, "bench", None)
    if bench not in (None, DEFAULT_BENCH) and not Path(bench).is_dir():
        return f"--bench {bench} is not a folder; give the folder of benchmark JSONs (default results/bench)"
    if not Path(args.runs).exists():
        print(f"[note] --runs {args.runs} does not exist yet: no run of this plan has started there", file=sys.stderr)
    return None


def refuse(prog: str, err: Exception) -> int:
    """Print `prog: error: err` as one line on stderr; exit code 2 (argparse's, for bad input)."""
    print(f"{prog}: error: {err}", file=sys.stderr)
    return 2


# ----------------------------------------------------------------------------- running
def torch_threads(args) -> int:
    """Torch threads per run: --threads-per-worker, else SLURM's --cpus, else this machine's CPUs shared."""
    if args.threads_per_worker is not None:
        return max(0, args.threads_per_worker)
    if args.backend == "slurm":
        return args.cpus
    return max(1, (os.cpu_count() or 1) // max(1, args.workers, args.runs_per_job))


def run_jobs(jobs: list[Job], args, name: str) -> SweepReport:
    """Run the jobs on the chosen backend; returns what happened."""
    threads = torch_threads(args)
    if args.backend == "local":  # a local pool already trains --workers runs at once, on the one GPU if there is one
        return run_local(jobs, workers=max(args.workers, args.runs_per_job), threads=threads, progress=not args.no_progress)
    from reproduce.sweep.slurm import SlurmOptions, run_slurm

    opts = SlurmOptions(partition=args.partition, time_min=args.time, gpus=args.gpus, cpus=args.cpus, mem_gb=args.mem,
                        array_parallelism=args.array_parallelism, max_requeues=args.max_requeues,
                        poll_s=args.poll_s, runs_per_job=args.runs_per_job)
    return run_slurm(jobs, Path(args.runs) / "slurm" / name, opts, name=f"moser-{name}", threads=threads,
                     progress=not args.no_progress)


def sweep(experiment: str, jobs: list[Job], args, collect: tuple[str, ...] | None = None, req: Request | None = None) -> int:
    """Dry-run or run the jobs, then collect and draw each experiment of `collect` (default: this
    one) through its hooks (reproduce/hooks.py); exit code 0 when every job finished. `req`: the
    request the jobs were planned for (its configs are not built again), default one from `args`."""
    seeds = {dict(j.kwargs)["seed"] for j in jobs if "seed" in dict(j.kwargs)}
    title = f"{experiment}, profile {args.profile}, {len(seeds)} seed(s)"
    collect = collect or (experiment,)
    req = Request.from_args(args) if req is None else req
    if args.collect_only:
        for name in collect:
            collect_and_draw(name, req)
        return 0
    if args.dry_run:
        problem = read_only_paths(args)
        if problem:
            return refuse(f"reproduce {experiment}", problem)
        backend = (f"local, {max(args.workers, args.runs_per_job)} worker(s) x {torch_threads(args)} torch thread(s)" if args.backend == "local" else
                   f"slurm, {args.cpus} CPUs, {args.gpus} GPUs, {args.time} min per job, {args.runs_per_job} run(s) per job, "
                   f"folder {args.runs}/slurm/{experiment}")
        print(format_plan(title, jobs, [run_state(j) for j in jobs], args.bench, backend, args.runs_per_job))
        if experiment in EXPERIMENTS:
            for method, task, label, why in reused_variants(experiment, args.profile, args.tasks, getattr(args, "methods", None),
                                                            args.backend == "local", req.built):
                print(f"  {method} {task} {label}: the default run, trained once ({why})")
        if args.profile in PROFILE_COSTS:
            print(f"profile {args.profile}: {PROFILE_COSTS[args.profile]}")
        return 0
    from reproduce.results.collect import check_writable

    try:  # the sweep's results and figures must be writable before hours of training
        check_writable(args.results, "--results")
        check_writable(args.figures, "--figures")
        check_writable(args.runs, "--runs")
    except ValueError as err:
        return refuse(f"reproduce {experiment}", err)
    try:
        report = run_jobs(jobs, args, experiment)
    except RuntimeError as err:  # no SLURM, squeue failing
        return refuse(f"reproduce {experiment}", err)
    except KeyboardInterrupt:
        print(f"reproduce {experiment}: interrupted; the same command again resumes every run", file=sys.stderr)
        return 130
    print(report.summary())
    for name in collect:
        collect_and_draw(name, req)
    return 0 if report.ok else 1


def main(argv: list[str] | None = None) -> int:
    """`reproduce <experiment> [options]`: argv[0] is the experiment's name."""
    argv = list(sys.argv[1:] if argv is None else argv)
    name = argv[0] if argv else ""
    prog = f"reproduce {name or '<experiment>'}"
    if name not in EXPERIMENTS:
        return refuse("reproduce", ExperimentError(f"unknown experiment {name!r}; valid: {', '.join(EXPERIMENTS)}"))
    exp = EXPERIMENTS[name]
    p = argparse.ArgumentParser(prog=prog, description=f"{exp.figure}: {exp.description}.\n\n{__doc__}",
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    selection_options(p)
    sweep_options(p)
    args = p.parse_args(argv[1:])
    req = Request.from_args(args)
    try:
        jobs = hooks_of(name).jobs(name, req)
    except ValueError as err:  # ExperimentError, ConfigError, a hook's own refusal
        return refuse(prog, err)
    return sweep(name, jobs, args, req=req)


def ablation_main(argv: list[str] | None = None) -> int:
    """`reproduce ablation --remove amim|nfp|frm|vwm`: MOSER default + that ablation on the DMC tasks (Table 2)."""
    p = argparse.ArgumentParser(prog="reproduce ablation", formatter_class=argparse.RawDescriptionHelpFormatter,
                                description="One MOSER ablation (Fig. 5a, appendix Table 2): the default MOSER runs "
                                            "and the runs without one part, on the DMC tasks; results go to "
                                            "results/table2.csv.\n\n" + (__doc__ or ""))
    p.add_argument("--remove", required=True, help=f"one of {', '.join(ABLATIONS)}")
    selection_options(p, methods=False)
    sweep_options(p)
    args = p.parse_args(argv)
    if args.remove not in ABLATIONS:
        return refuse("reproduce ablation", ExperimentError(f"unknown part {args.remove!r}; valid: {', '.join(ABLATIONS)}"))
    args.methods = None
    try:
        runs = [r for r in plan("fig5a", args.profile, args.seeds, args.tasks, here=args.backend == "local")
                if r.variant in ("", f"-{args.remove}")]
        jobs = [train_job(r, args.runs) for r in runs]
    except ValueError as err:  # ExperimentError, ConfigError
        return refuse("reproduce ablation", err)
    # Table 2 gathers every ablation run so far, not only this one's.
    return sweep(f"ablation-{args.remove}", jobs, args, collect=("table2",))


def fig1_main(argv: list[str] | None = None) -> int:
    """`reproduce fig1`: its own pipeline (reproduce.fig1.pipeline.main); with sweep options (--workers,
    --backend, --dry-run, ...) its teacher and (viewpoint, seed) runs go through the sweep runner
    first, and fig1.main then collects and plots (skipping every finished run)."""
    from reproduce.fig1 import pipeline as fig1

    argv = list(sys.argv[1:] if argv is None else argv)
    if not any(a.split("=")[0] in SWEEP_FLAGS for a in argv):
        return fig1.main(argv)
    p = argparse.ArgumentParser(prog="reproduce fig1", add_help=False, allow_abbrev=False)  # --threads is fig1's
    p.add_argument("--profile", "--preset", dest="profile", default="smoke", choices=fig1.PROFILE_NAMES)
    p.add_argument("--seeds", type=int, default=None)
    p.add_argument("--viewpoints", default=None)
    p.add_argument("--out", default="results")
    p.add_argument("--runs", default="runs", help="root of submitit's folder (slurm)")
    sweep_options(p)
    args, rest = p.parse_known_args(argv)
    try:
        seeds = args.seeds if args.seeds is not None else fig1.get_profile(args.profile).seeds
        jobs = hooks_of("fig1").jobs("fig1", Request(args.profile, seeds, results=args.out),
                                     args.viewpoints.split(",") if args.viewpoints else None)
    except ValueError as err:
        return refuse("reproduce fig1", err)
    if args.dry_run:
        print(format_plan(f"fig1, profile {args.profile}, {seeds} seed(s)", jobs, [run_state(j) for j in jobs],
                          args.bench, args.backend))
        return 0
    report = run_jobs(jobs, args, "fig1")
    print(report.summary())
    if not report.ok:
        return 1
    own = ["--profile", args.profile, "--out", args.out, "--seeds", str(seeds)]
    own += ["--viewpoints", args.viewpoints] if args.viewpoints else []
    return fig1.main(own + rest)  # every run is finished: fig1.main skips them, collects and plots


# ----------------------------------------------------------------------------- status
def _scan(root: str) -> list[Job]:
    """Every run directory under `root` (runs/<method>/<task>/<profile>/<variant>/seed<k>: harness.rundir.scan)."""
    jobs = []
    for rd in scan(root):
        try:
            budget = trained_env_steps(rd.config())
        except (OSError, ValueError):
            budget = 0
        key = rd.layout()
        jobs.append(Job(str(rd), "reproduce.sweep.jobs:train_run", budget=budget, method=key.method, profile=key.profile))
    return jobs


def status_main(argv: list[str] | None = None) -> int:
    """`reproduce status [<experiment>]`: each run done / running / stopped / failed / not started."""
    p = argparse.ArgumentParser(prog="reproduce status", description=status_main.__doc__)
    p.add_argument("experiment", nargs="?", default=None,
                   help=f"one of {', '.join(EXPERIMENTS)}, or ablation-<part>; default: every run under --runs")
    selection_options(p)
    p.add_argument("--out", default="results", help="experiments with their own jobs (fig1): their results folder "
                   "(default results)")
    args = p.parse_args(argv)
    read_only_paths(args)
    try:
        if args.experiment is None:
            jobs, title = _scan(args.runs), f"every run under {args.runs}/"
        elif args.experiment.startswith("ablation-"):
            part = args.experiment.removeprefix("ablation-")
            if part not in ABLATIONS:
                raise ExperimentError(f"unknown part {part!r}; valid: {', '.join(ABLATIONS)}")
            runs = [r for r in plan("fig5a", args.profile, args.seeds, args.tasks, args.methods) if r.variant in ("", f"-{part}")]
            jobs, title = [train_job(r, args.runs) for r in runs], f"{args.experiment}, profile {args.profile}"
        else:  # each experiment's own units of work, from its hooks (Fig. 1: teacher, then a run per viewpoint and seed)
            req = replace(Request.from_args(args), results=args.out)
            jobs, title = hooks_of(args.experiment).jobs(args.experiment, req), f"{args.experiment}, profile {args.profile}"
    except ValueError as err:  # ExperimentError, a hook's own refusal
        return refuse("reproduce status", err)
    states = [run_state(j) for j in jobs]
    counts = defaultdict(int)
    for s in states:
        counts[s.status] += 1
    order = ("done", "running", "stopped", "failed", "not started")
    print(f"{title}: {len(jobs)} runs: " + ", ".join(f"{counts[k]} {k}" for k in order))
    for j, s in zip(jobs, states):
        steps = f"step {s.step:,} / {s.budget:,}" if s.budget else ""
        extra = f" (log: {s.log}) {s.reason}" if s.status == "failed" else (f" (log: {s.log})" if s.log and
                                                                            s.status in ("running", "stopped") else "")
        print(f"  {s.status:<12} {j.run_dir}  {steps}{extra}")
    return 0
