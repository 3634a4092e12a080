"""Fig. 1's three experiment hooks (reproduce/hooks.py): its MINE pipeline as sweep jobs, its
results CSV, its figure.

The jobs are its cached state teacher, then one (viewpoint, seed) run each that depends on it, all
under <results>/fig1/ (reproduce.fig1.pipeline); the results are <results>/fig1.csv rebuilt from
the finished runs; the figure is fig1.png/.pdf per profile, drawn from that CSV only.
"""
from __future__ import annotations

import csv
from pathlib import Path

from reproduce.hooks import Request
from reproduce.sweep.jobs import Job


def _torch_threads(threads: int) -> None:
    if threads:
        import torch

        torch.set_num_threads(threads)


def teacher_job(profile: str, out: str, threads: int = 0) -> None:
    """Worker target: train (or load) Fig. 1's state teacher of `profile`."""
    from reproduce.fig1 import pipeline as fig1

    _torch_threads(threads)
    fig1.ensure_teacher(fig1.get_profile(profile), Path(out))


def run_job(profile: str, viewpoint: str, seed: int, out: str, threads: int = 0) -> None:
    """Worker target: one Fig. 1 (viewpoint, seed) run (reproduce.fig1.pipeline.run_one)."""
    from reproduce.fig1 import pipeline as fig1

    _torch_threads(threads)
    fig1.run_one(fig1.Fig1Run(profile, viewpoint, seed), Path(out))


class Fig1Hooks:
    """Fig. 1 through the experiment hooks; `reproduce fig1` is its own command beside them."""

    note = "its own pipeline: reproduce fig1"

    def jobs(self, name: str, req: Request, viewpoints: list[str] | None = None) -> list[Job]:
        """Its cached teacher first, then one job per (viewpoint, seed) depending on it, under
        req.results; req.seeds None: the Fig. 1 profile's own. An older teacher is refused here (it
        would count as done and fail every run that loads it)."""
        import json

        from reproduce.fig1 import pipeline as fig1

        prof = fig1.get_profile(req.profile)
        seeds = prof.seeds if req.seeds is None else req.seeds
        out = req.results
        teacher = str(fig1.teacher_dir(Path(out), req.profile))
        meta = Path(teacher) / "teacher.json"
        if meta.exists():
            from reproduce.fig1.policy import check_stored

            check_stored(meta, json.loads(meta.read_text()), prof.teacher)
        jobs = [Job(teacher, "reproduce.fig1.hooks:teacher_job", (("profile", req.profile), ("out", out)),
                    profile=req.profile, done_file="teacher.json", label=f"fig1/{req.profile}/teacher")]
        for run in fig1.plan(req.profile, seeds, viewpoints):
            jobs.append(Job(str(run.run_dir(Path(out))), "reproduce.fig1.hooks:run_job",
                            (("profile", req.profile), ("viewpoint", run.viewpoint), ("seed", run.seed), ("out", out)),
                            (teacher,), profile=req.profile, done_file="result.json",
                            label=f"fig1/{run.viewpoint}/seed{run.seed}"))
        return jobs

    def collect(self, name: str, req: Request) -> Path:
        """<results>/fig1.csv from every finished run's result.json (reproduce.fig1.pipeline.collect),
        and the viewpoints' picture the figure shows beside it (rendered once)."""
        from reproduce.fig1 import pipeline as fig1

        rows = fig1.collect(Path(req.results))
        if any(r["profile"] == req.profile for r in rows):
            fig1.save_views(Path(req.results), req.profile, fig1.get_profile(req.profile).fast_render)
        path = Path(req.results) / "fig1.csv"
        print(f"[sweep] {len(rows)} finished runs collected into {path}")
        return path

    def draw(self, name: str, req: Request, source=None, opts=None) -> dict[str, list[Path]]:
        """fig1.png and .pdf per profile of the CSV: into req.figures for one profile, into
        <figures>/<profile>/ for several."""
        from reproduce.fig1 import pipeline as fig1
        from reproduce.results.collect import MissingResultsError

        path = Path(source) if source is not None else Path(req.results)
        path = path / "fig1.csv" if path.is_dir() or source is None else path
        if not path.exists():
            raise MissingResultsError(f"{path} does not exist; `reproduce fig1` creates it")
        with path.open(newline="") as fh:
            profiles = list(dict.fromkeys(r["profile"] for r in csv.DictReader(fh)))
        drawn = {}
        for profile in profiles:
            figures = Path(req.figures) if len(profiles) == 1 else Path(req.figures) / profile
            png = fig1.plot(path, figures, profile, path.parent / "fig1" / profile / "views.png")
            drawn[profile] = [png, png.with_suffix(".pdf")]
        return drawn


FIG1 = Fig1Hooks()
