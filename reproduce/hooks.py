"""An experiment's three hooks: what it runs, how its results are collected, how it is drawn.

Every command reaches an experiment through these (`reproduce <experiment>`, `paper`, `status`,
`plot`, `report`), never by its name. The default, `TrainerRuns`, is trainer runs from the
experiment's cells: reproduce.experiments.plan, one reproduce.sweep.jobs.train_job each,
collected into <results>/<name>.csv (reproduce.results.collect) and drawn by the spec's `drawer`.
An experiment with work of another kind names its own in ExperimentSpec.hooks (Fig. 1's MINE
pipeline: reproduce/fig1/hooks.py). Importing this module imports neither torch nor dm_control.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Protocol

from reproduce.experiments import SEEDS, ExperimentError, get_experiment, members, plan
from reproduce.registry import load
from reproduce.sweep.jobs import Job, train_job


@dataclass(frozen=True)
class Request:
    """Which runs of an experiment, and where they and their results live: what every command
    hands an experiment's hooks."""

    profile: str = "smoke"
    seeds: int | None = None
    """Seeds 0..N-1; None: the profile's default (an experiment with its own jobs may have its own)."""
    tasks: tuple[str, ...] | None = None
    methods: tuple[str, ...] | None = None
    runs: str = "runs"
    """Root of the trainer's run directories."""
    results: str = "results"
    """Folder of the results CSVs (and of the run directories of an experiment with its own jobs)."""
    figures: str = "paper_figures"
    here: bool = True
    """The runs train on this machine (False for SLURM): reproduce.experiments.resolves_to_default."""
    replace: bool = False
    """Collection drops the rows of runs the previous results CSV held but `runs` no longer has."""
    built: dict = field(default_factory=dict, compare=False, repr=False)
    """The configs built for this request's runs (reproduce.registry.run_config's memo): whatever
    plans them again for it (collection after the sweep, each experiment of `reproduce paper`, the
    dry run's notes) builds none twice."""

    @classmethod
    def from_args(cls, args) -> Request:
        """A Request from a command's parsed options (those it lacks keep their defaults)."""
        names = [f for f in cls.__dataclass_fields__ if f not in ("here", "built")]
        given = {f: getattr(args, f) for f in names if getattr(args, f, None) is not None}
        for f in ("tasks", "methods"):
            if f in given:
                given[f] = tuple(given[f])
        return cls(**given, here=getattr(args, "backend", "local") == "local")


class Hooks(Protocol):
    """What ExperimentSpec.hooks names ('module:attr' of an object with these three methods)."""

    note: str
    """A few words `reproduce list` shows beside the experiment ('' for none)."""

    def jobs(self, name: str, req: Request) -> list[Job]:
        """The units of work (reproduce.sweep.jobs.Job) the experiment needs, dependencies first."""

    def collect(self, name: str, req: Request) -> Path:
        """Write the experiment's results from what its jobs have logged so far; returns the file."""

    def draw(self, name: str, req: Request, source=None, opts=None) -> dict[str, list[Path]]:
        """Draw its figures and tables into req.figures from its results (`source`: a results file or
        folder, default req.results); returns profile -> the files written."""


class TrainerRuns:
    """The default hooks: trainer runs from the experiment's cells (and of the experiments it reads)."""

    note = ""

    def runs(self, name: str, req: Request) -> list:
        """The RunSpecs of `name` for `req`; a --tasks/--methods name outside the experiment is an error."""
        runs = plan(name, req.profile, req.seeds, req.tasks, req.methods, here=req.here, built=req.built)
        _check_selection(name, runs, req.tasks, req.methods)
        return runs

    def jobs(self, name: str, req: Request) -> list[Job]:
        """One train_job per planned run, under req.runs, each carrying the config its plan built."""
        return [train_job(r, req.runs) for r in self.runs(name, req)]

    def collect(self, name: str, req: Request, runs=None) -> Path:
        """<results>/<name>.csv from every run that has logged an evaluation (runs: these RunSpecs
        instead of the whole plan), finished, unfinished or failed; those not finished are named."""
        from harness.rundir import RunDir
        from reproduce.results.collect import ResultsError, collect

        if runs is None:  # with no --seeds, every seed that has logged here, not only the profile's first N
            found = seeds_on_disk(req.runs, req.profile)
            runs = self.runs(name, req if req.seeds is not None or found <= SEEDS[req.profile]
                             else replace(req, seeds=found))
        done = [r for r in runs if RunDir(r.run_dir(req.runs)).is_done()]
        taken = [r for r in runs if (RunDir(r.run_dir(req.runs)) / RunDir.EVAL).exists()]
        if not taken:
            kept = Path(req.results) / f"{name}.csv"
            raise ResultsError(f"none of the {len(runs)} runs of {name} has logged an evaluation under {req.runs}/ (e.g. "
                               f"{runs[0].run_dir(req.runs) if runs else req.runs}); nothing written"
                               f"{f', {kept} is kept' if kept.exists() else ''}. Check --runs and --profile")
        report: dict = {}
        path = collect(name, taken, root=req.runs, out=req.results, replace=req.replace, report=report)
        bad = len(report["unreadable"]) + len(report["skipped"])
        print(f"[sweep] {len(taken) - bad} of {len(taken)} runs collected into {path} ({len(done)} finished)"
              + (f"; {bad} not collected (named above): fix or remove their files and collect again" if bad else ""))
        failed = [r.run_dir(req.runs) for r in taken if r not in done and RunDir(r.run_dir(req.runs)).failure() is not None]
        partial = [r.run_dir(req.runs) for r in taken if r not in done and r.run_dir(req.runs) not in failed]
        if partial:  # their last evaluation is where they stand, not the budget's final return
            print(f"[sweep] unfinished, collected up to their last evaluation: {', '.join(map(str, partial))}")
        if failed:
            print(f"[sweep] failed, their rows kept up to their last evaluation: {', '.join(map(str, failed))}")
        return path

    def draw(self, name: str, req: Request, source=None, opts=None) -> dict[str, list[Path]]:
        """The spec's drawer on its results frame, once per profile (reproduce.figures.draw)."""
        from reproduce.figures.draw import draw_by_profile, load_frame

        frame = load_frame(name, source, results=req.results)
        return draw_by_profile(name, frame, req.figures, opts)


TRAINER_RUNS = TrainerRuns()


def seeds_on_disk(runs: str, profile: str) -> int:
    """1 + the highest seed of any run directory at `profile` under `runs` that has logged an
    evaluation (<method>/<task>/<profile>/<variant>/seed<k>/eval.csv); 0 when there is none."""
    found = [int(p.parent.name[4:]) for p in Path(runs).glob(f"*/*/{profile}/*/seed*/eval.csv")
             if p.parent.name[4:].isdigit()]
    return max(found, default=-1) + 1


def hooks_of(name: str) -> Hooks:
    """The hooks of experiment `name`: its spec's own, else TRAINER_RUNS."""
    spec = get_experiment(name)
    return load(spec.hooks) if spec.hooks else TRAINER_RUNS


def collect_and_draw(name: str, req: Request, opts=None) -> None:
    """Collect experiment `name`'s results, then draw them; a figure that cannot be drawn is one line
    on stderr (its results are written). Errors of collection are the caller's."""
    from reproduce.figures.common import PlotError
    from reproduce.results.collect import ResultsError

    hooks = hooks_of(name)
    hooks.collect(name, req)
    try:
        for figures in hooks.draw(name, req, opts=opts).values():
            print("\n".join(f"wrote {figure}" for figure in figures))
    except (ResultsError, PlotError) as err:
        print(f"reproduce plot: error: {err}", file=sys.stderr)


def _check_selection(name: str, runs, tasks, methods) -> None:
    """A --tasks/--methods name that is registered but not part of the experiment is an error too."""
    have_methods, have_tasks = members(name)
    for what, chosen, have in (("method", methods, have_methods), ("task", tasks, have_tasks)):
        bad = [c for c in chosen or () if c not in have]
        if bad:
            raise ExperimentError(f"{what} {', '.join(map(repr, bad))} is not part of {name}; its {what}s: {', '.join(have)}")
    if not runs:
        raise ExperimentError(f"--tasks/--methods leave no runs of {name}")
