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

from reproduce.registry import METHODS, RunSpec, UnknownMethodError, get_method, load, method_config


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="reproduce train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--method", default="moser", help=f"one of {', '.join(METHODS)} (default moser)")
    p.add_argument("--task", default=None, help="task name (see `reproduce list`); default walker_walk")
    p.add_argument("--preset", default="small", help="paper, small, smoke, or a method's own (default small)")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--run-dir", default=None, help="default runs/<method>/<task>/<preset>/default/seed<k>")
    p.add_argument("--print-config", action="store_true", help="print the resolved config and exit")
    p.add_argument("overrides", nargs="*", help="dotted overrides, e.g. model.condition=none intrinsic.amim=0")
    return p


def run_method(method: str, cfg, run_dir: str | Path, quiet: bool = False) -> dict:
    """Train (or resume) one run of a registered method; returns its last evaluation row."""
    from harness.trainer import train

    spec = get_method(method)
    return train(cfg, run_dir, quiet=quiet, make_agent=load(spec.agent), env_variant=spec.env_variant)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    top = {k: v for k, v in (("task", args.task), ("seed", args.seed)) if v is not None}
    from harness.config import ConfigError, to_dict

    try:
        cfg = method_config(args.method, args.preset, args.overrides, **top)
        from harness.envs import get_task

        get_task(cfg.task)
    except (ConfigError, UnknownMethodError, KeyError, ValueError) as err:
        print(f"reproduce train: {err}", file=sys.stderr)
        return 2
    if args.print_config:
        print(json.dumps(to_dict(cfg), indent=2))
        return 0
    run_dir = Path(args.run_dir) if args.run_dir else Path(RunSpec(args.method, cfg.task, cfg.seed, args.preset).run_dir())
    from harness.trainer import ConfigMismatchError, RunFailedError
    from harness.runlock import LOCK, run_lock

    run_dir.mkdir(parents=True, exist_ok=True)
    # The sweep's lock: a sweep (or a second `reproduce train`) never trains this directory at
    # the same time, and `reproduce status` shows it as running.
    with run_lock(run_dir) as locked:
        if not locked:
            print(f"reproduce train: another process is training {run_dir} (it holds {run_dir / LOCK})",
                  file=sys.stderr)
            return 3
        try:
            result = run_method(args.method, cfg, run_dir)
        except (ConfigMismatchError, RunFailedError) as err:
            print(f"reproduce train: {err}", file=sys.stderr)
            return 3
    print(f"final evaluation return: {result.get('return')} (run directory {run_dir})")
    return 0
