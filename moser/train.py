"""Entry point of one MOSER run: `reproduce train --task reacher_easy --preset small`.

Rerunning the same command resumes from the run directory's last checkpoint.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from moser.config import PRESETS, ConfigError, MoserConfig, make_config


def build_agent(cfg: MoserConfig, motor_dim, pixel_shape, capacity, device, rng):
    """The agent factory the trainer calls (MOSER, or MB-free with intrinsic.source=env)."""
    from moser.agent import MoserAgent

    return MoserAgent(cfg, motor_dim, pixel_shape, capacity, device, rng)


def default_run_dir(cfg: MoserConfig, preset: str, method: str = "moser") -> Path:
    return Path("runs") / method / cfg.task / preset / f"seed{cfg.seed}"


def train(cfg: MoserConfig, run_dir: str | Path, quiet: bool = False) -> dict:
    """Train (or resume) one run; returns the last evaluation row."""
    from moser.trainer import Trainer

    trainer = Trainer(cfg, run_dir, build_agent, quiet=quiet)
    return trainer.run()


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="reproduce train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default=None, help="task name (see `reproduce list`); default walker_walk")
    p.add_argument("--preset", default="small", help=f"one of {', '.join(PRESETS)} (default small)")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--run-dir", default=None, help="default runs/moser/<task>/<preset>/seed<k>")
    p.add_argument("--print-config", action="store_true", help="print the resolved config and exit")
    p.add_argument("overrides", nargs="*", help="dotted overrides, e.g. model.condition=none intrinsic.amim=0")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    top = {k: v for k, v in (("task", args.task), ("seed", args.seed)) if v is not None}
    try:
        cfg = make_config(args.preset, args.overrides, **top)
        from moser.envs import get_task

        get_task(cfg.task)
    except (ConfigError, KeyError, ValueError) as err:
        print(f"reproduce train: {err}", file=sys.stderr)
        return 2
    if args.print_config:
        from moser.config import to_dict

        print(json.dumps(to_dict(cfg), indent=2))
        return 0
    run_dir = Path(args.run_dir) if args.run_dir else default_run_dir(cfg, args.preset)
    from moser.trainer import ConfigMismatchError, RunFailedError

    try:
        result = train(cfg, run_dir)
    except (ConfigMismatchError, RunFailedError) as err:
        print(f"reproduce train: {err}", file=sys.stderr)
        return 3
    print(f"final evaluation return: {result.get('return')} (run directory {run_dir})")
    return 0
