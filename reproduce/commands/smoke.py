"""`reproduce smoke`: one smoke MOSER run, then a figure of its return and camera path.

The run directory is the one `reproduce train --preset smoke` uses, runs/moser/<task>/smoke/default/seed<k>
(not committed); rerunning resumes or, once finished, only redraws the figure.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    """`reproduce smoke [--task T] [--seed S] [--preset P] [--runs DIR] [--figure PNG]`."""
    parser = argparse.ArgumentParser(prog="reproduce smoke", description=__doc__)
    parser.add_argument("--task", default="walker_walk")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--preset", "--profile", dest="preset", default="smoke", help="smoke (default), small or paper")
    parser.add_argument("--runs", "--out", dest="runs", default="runs", help="root of the run directories (default runs)")
    parser.add_argument("--figure", default=None, help="default paper_figures/<preset>_moser_<task>.png")
    args = parser.parse_args(argv)
    from reproduce.figures.run_summary import plot_run
    from reproduce.registry import RunSpec, method_config, run_method

    cfg = method_config("moser", args.preset, task=args.task, seed=args.seed)
    from harness.envs import get_task

    get_task(cfg.task)
    run_dir = Path(RunSpec("moser", cfg.task, cfg.seed, args.preset).run_dir(args.runs))
    result = run_method("moser", cfg, run_dir)
    figure = Path(args.figure or f"paper_figures/{args.preset}_moser_{args.task}.png")
    plot_run(run_dir, figure, title=f"MOSER {args.preset} run: {args.task}, seed {args.seed}")
    print(f"final evaluation return {float(result.get('return', 'nan')):.1f}; figure {figure}; run {run_dir}")
    return 0
