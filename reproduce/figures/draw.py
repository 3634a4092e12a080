"""An experiment's figures and tables from its results CSV alone (`reproduce plot`: reproduce/commands/plot.py).

Imports neither torch nor dm_control: the CSVs are the whole input (docs/extending.md, "A new experiment"). An
experiment that only reads others' runs (table1: fig3 + fig4, table2: fig5a) falls back to
their CSVs when its own is absent.
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from reproduce.experiments import EXPERIMENTS, PROFILES, get_experiment
from reproduce.figures.common import Options, PlotError, canonical_order
from reproduce.registry import load
from reproduce.results.collect import MissingResultsError, ResultsError, read_results

def drawers() -> dict[str, str]:
    """Experiment -> its spec's drawer, 'module:function(frame, out_dir, Options) -> list[Path]'
    (registered experiments included)."""
    return {e.name: e.drawer for e in EXPERIMENTS.values() if e.drawer}


def results_path(name: str, source: str | Path | None = None, results: str | Path = "results") -> Path:
    """The CSV `reproduce plot NAME --from SOURCE` reads: SOURCE itself, <SOURCE>/<NAME>.csv for a
    folder, or <results>/<NAME>.csv."""
    if source is None:
        return Path(results) / f"{name}.csv"
    source = Path(source)
    return source / f"{name}.csv" if source.is_dir() else source


def load_frame(name: str, source: str | Path | None = None, results: str | Path = "results") -> pd.DataFrame:
    """The results frame of experiment `name` (ResultsError naming the file when missing or bad)."""
    exp = get_experiment(name)
    path = results_path(name, source, results)
    if path.exists() or not exp.reads or (source is not None and not Path(source).is_dir()):
        return read_results(path, name)
    folder = path.parent
    others = [folder / f"{other}.csv" for other in exp.reads]
    if not all(p.exists() for p in others):
        raise MissingResultsError(f"{path} does not exist, nor do all of {', '.join(map(str, others))}; "
                                  f"`reproduce {name}` creates it")
    return pd.concat([read_results(p, other) for p, other in zip(others, exp.reads)], ignore_index=True)


def draw(name: str, frame: pd.DataFrame, out: str | Path = "paper_figures", opts=None) -> list[Path]:
    """Draw experiment `name` from `frame` into folder `out`; returns the files written."""
    drawn = drawers()
    if name not in drawn:
        raise PlotError(f"no figure or table is drawn for experiment {name!r}; drawn: {', '.join(drawn)}")
    if frame.empty:
        raise PlotError(f"the results frame of {name!r} has no rows; give the frame `reproduce {name} "
                        f"--collect-only` writes (results/{name}.csv)")
    return load(drawn[name])(canonical_order(frame), Path(out), opts or Options())


def draw_by_profile(name: str, frame: pd.DataFrame, out: str | Path = "paper_figures", opts=None) -> dict[str, list[Path]]:
    """draw, once per profile of `frame` (paper, small, smoke, then others), so that runs of different
    budgets are never pooled as seeds of one curve: into `out` itself for a single profile, into
    <out>/<profile>/ for several. Returns profile -> the files written."""
    present = set(map(str, frame["profile"])) if "profile" in frame.columns else {""}
    profiles = [p for p in reversed(PROFILES) if p in present] + sorted(present - set(PROFILES))
    if len(profiles) == 1:
        return {profiles[0]: draw(name, frame, out, opts)}
    return {p: draw(name, frame[frame["profile"].astype(str) == p], Path(out) / p, opts) for p in profiles}
