"""`reproduce plot <experiment>`: an experiment's figures and tables from its results CSV alone.

    reproduce plot fig3                       # results/fig3.csv -> paper_figures/fig3.png, .pdf
    reproduce plot fig4 --reps 5000           # rliable bootstrap replications
    reproduce plot table1 --from results/     # a folder means <folder>/<experiment>.csv

Imports neither torch nor dm_control: the CSVs are the whole input (design decision 6). An
experiment that only reads others' runs (table1: fig3 + fig4, table2: fig5a) falls back to
their CSVs when its own is absent.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from reproduce.experiments import EXPERIMENTS, get_experiment
from reproduce.figures.common import Options, PlotError, canonical_order
from reproduce.registry import load
from reproduce.results import MissingResultsError, ResultsError, read_results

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
    return load(drawn[name])(canonical_order(frame), Path(out), opts or Options())


def main(argv: list[str] | None = None) -> int:
    """`reproduce plot <experiment> [--from CSV] [--out DIR] [--reps N]`; returns an exit code."""
    parser = argparse.ArgumentParser(prog="reproduce plot", description=__doc__.split("\n\n")[0])
    parser.add_argument("experiment", help=f"one of: {', '.join(drawers())}")
    parser.add_argument("--from", dest="source", default=None,
                        help="results CSV, or a folder holding <experiment>.csv (default results/<experiment>.csv)")
    parser.add_argument("--out", default="paper_figures", help="output folder (default paper_figures)")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap replications for Fig. 4 (default 2000)")
    parser.add_argument("--seed", type=int, default=0, help="np.random seed set before every bootstrap (default 0)")
    args = parser.parse_args(argv)
    if args.experiment not in drawers():
        print(f"reproduce plot: unknown experiment {args.experiment!r}; valid: {', '.join(drawers())}", file=sys.stderr)
        return 2
    if args.reps < 1:
        print("reproduce plot: --reps must be >= 1", file=sys.stderr)
        return 2
    try:
        frame = load_frame(args.experiment, args.source)
        paths = draw(args.experiment, frame, args.out, Options(reps=args.reps, seed=args.seed))
    except (ResultsError, PlotError) as err:
        print(f"reproduce plot: error: {err}", file=sys.stderr)
        return 2
    for path in paths:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
