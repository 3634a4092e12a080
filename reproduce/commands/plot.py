"""`reproduce plot <experiment>`: an experiment's figures and tables from its results CSV alone.

    reproduce plot fig3                       # results/fig3.csv -> paper_figures/fig3.png, .pdf
    reproduce plot fig4 --reps 5000           # rliable bootstrap replications
    reproduce plot table1 --from results/     # a folder means <folder>/<experiment>.csv

Imports neither torch nor dm_control (reproduce/figures/draw.py does the drawing).
"""
from __future__ import annotations

import argparse
import sys

from reproduce.experiments import EXPERIMENTS
from reproduce.figures.common import Options, PlotError
from reproduce.hooks import Request, hooks_of
from reproduce.results.collect import ResultsError, check_writable


def main(argv: list[str] | None = None) -> int:
    """`reproduce plot <experiment> [--from CSV] [--out DIR] [--reps N]`; returns an exit code."""
    parser = argparse.ArgumentParser(prog="reproduce plot", description=__doc__.split("\n\n")[0])
    parser.add_argument("experiment", help=f"one of: {', '.join(EXPERIMENTS)}")
    parser.add_argument("--from", dest="source", default=None,
                        help="results CSV, or a folder holding <experiment>.csv (default results/<experiment>.csv)")
    parser.add_argument("--out", default="paper_figures", help="output folder (default paper_figures)")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap replications for Fig. 4 (default 2000)")
    parser.add_argument("--seed", type=int, default=0, help="np.random seed set before every bootstrap (default 0)")
    args = parser.parse_args(argv)
    if args.experiment not in EXPERIMENTS:
        print(f"reproduce plot: unknown experiment {args.experiment!r}; valid: {', '.join(EXPERIMENTS)}", file=sys.stderr)
        return 2
    if args.reps < 1:
        print("reproduce plot: --reps must be >= 1", file=sys.stderr)
        return 2
    try:
        check_writable(args.out, "--out")  # before the CSV is read and the figures drawn
        drawn = hooks_of(args.experiment).draw(args.experiment, Request(figures=args.out), args.source,
                                               Options(reps=args.reps, seed=args.seed))
    except (ResultsError, PlotError) as err:
        print(f"reproduce plot: error: {err}", file=sys.stderr)
        return 2
    if len(drawn) > 1:
        print(f"the results hold profiles {', '.join(drawn)}: each is drawn apart, in {args.out}/<profile>/")
    for path in (p for paths in drawn.values() for p in paths):
        print(f"wrote {path}")
    return 0
