"""`reproduce smoke`: one smoke MOSER run, then a figure of its return and camera path.

The run directory is runs/smoke/moser_<task>_seed<k> (not committed); rerunning resumes or, once finished,
only redraws the figure.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="reproduce smoke", description=__doc__)
    parser.add_argument("--task", default="walker_walk")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--preset", default="smoke", help="smoke (default), small or paper")
    parser.add_argument("--out", default="runs/smoke", help="folder for the run directory")
    parser.add_argument("--figure", default=None, help="default paper_figures/<preset>_moser_<task>.png")
    args = parser.parse_args(argv)
    from harness.config import ConfigError
    from moser.config import make_config
    from harness.trainer import train
    from moser.train import build_agent
    from reproduce.figures.run_summary import plot_run

    try:
        cfg = make_config(args.preset, task=args.task, seed=args.seed)
        from harness.envs import get_task

        get_task(cfg.task)
    except (ConfigError, KeyError, ValueError) as err:
        print(f"reproduce smoke: {err}", file=sys.stderr)
        return 2
    run_dir = Path(args.out) / f"moser_{args.task}_seed{args.seed}"
    result = train(cfg, run_dir, build_agent)
    figure = Path(args.figure or f"paper_figures/{args.preset}_moser_{args.task}.png")
    plot_run(run_dir, figure, title=f"MOSER {args.preset} run: {args.task}, seed {args.seed}")
    print(f"final evaluation return {float(result.get('return', 'nan')):.1f}; figure {figure}; run {run_dir}")
    return 0
