"""`reproduce list`: tasks, methods, ablations, profiles and experiments (no torch, no dm_control)."""
from __future__ import annotations

import argparse

from moser.envs.tasks import format_task_table
from reproduce.registry import format_registry


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="reproduce list", description=__doc__)
    parser.add_argument("what", nargs="?", choices=("all", "tasks", "methods"), default="all")
    args = parser.parse_args(argv)
    if args.what in ("all", "tasks"):
        print("tasks:")
        print(format_task_table())
    if args.what == "all":
        print()
    if args.what in ("all", "methods"):
        print(format_registry())
    return 0
