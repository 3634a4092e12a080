"""`reproduce train --method NAME --task TASK --preset small`: one run of any registered method.

The default method is moser. Rerunning the same command resumes from the run directory's last
checkpoint; a changed config is refused. Dotted overrides set any config field, e.g.
`model.condition=none`, `camera.pose=3,90,-45`, `camera.from_run=runs/moser/...`.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from reproduce.registry import METHODS, RunSpec, UnknownMethodError, method_config, run_method


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="reproduce train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--method", default="moser", help=f"one of {', '.join(METHODS)} (default moser)")
    p.add_argument("--task", default=None, help="task name (see `reproduce list`); default walker_walk")
    p.add_argument("--preset", "--profile", dest="preset", default="small",
                   help="paper, small, smoke, or a method's own (default small); --profile is the same option")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--run-dir", default=None, help="default runs/<method>/<task>/<preset>/default/seed<k>")
    p.add_argument("--variant", default=None,
                   help="a named override set: paper-literal (Eq. 4 as printed), startpose (a fixed camera at the task's "
                        "start pose), -amim/-nfp/-frm/-vwm, ... (docs/moser.md); the run directory says its name")
    p.add_argument("--print-config", action="store_true", help="print the resolved config and exit")
    p.add_argument("overrides", nargs="*", help="dotted overrides, e.g. model.condition=none intrinsic.amim=0")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    top = {k: v for k, v in (("task", args.task), ("seed", args.seed)) if v is not None}
    from harness.config import ConfigError, to_dict

    try:
        overrides = list(args.overrides)
        if args.variant:
            from reproduce.experiments import named_variant

            overrides = [*named_variant(args.variant, args.task or "walker_walk"), *overrides]
        cfg = method_config(args.method, args.preset, overrides, **top)
        from harness.envs import get_task

        get_task(cfg.task)
    except (ConfigError, UnknownMethodError, KeyError, ValueError) as err:  # ExperimentError is a ValueError
        print(f"reproduce train: {err}", file=sys.stderr)
        return 2
    if args.print_config:
        print(json.dumps(to_dict(cfg), indent=2))
        return 0
    run_dir = Path(args.run_dir) if args.run_dir else Path(RunSpec(args.method, cfg.task, cfg.seed, args.preset, variant=args.variant or "").run_dir())
    from harness.trainer import ConfigMismatchError, RunBusyError, RunFailedError

    try:  # the trainer takes the run's lock itself: a sweep never trains this directory meanwhile
        result = run_method(args.method, cfg, run_dir)
    except (ConfigMismatchError, RunFailedError, RunBusyError) as err:
        print(f"reproduce train: {err}", file=sys.stderr)
        return 3
    print(f"final evaluation return: {result.get('return')} (run directory {run_dir})")
    return 0
