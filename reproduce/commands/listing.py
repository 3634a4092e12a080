"""`reproduce list`: tasks, methods, ablations, profiles and experiments (no torch, no dm_control)."""
from __future__ import annotations

import argparse

from harness.envs.tasks import format_task_table
from reproduce.experiments import EXPERIMENTS
from reproduce.hooks import hooks_of
from reproduce.registry import ABLATIONS, METHODS, PROFILES, SENSOR_FREQUENCIES, load


def format_registry() -> str:
    """Plain-text listing of methods, ablations, profiles and experiments (`reproduce list`)."""
    lines = ["methods:"]
    for m in METHODS.values():
        lines.append(f"  {m.name:<13} {m.label:<13} [{m.env_variant} camera] {m.description} ({m.paper_section}); "
                     f"presets: {', '.join(load(m.presets))}")
    lines.append("ablations (reproduce ablation --remove <name>; or reproduce train ... <override>):")
    for name, (override, text) in ABLATIONS.items():
        lines.append(f"  {name:<10} {override:<24} {text}")
    lines.append(f"sensory frequencies (Fig. 5b): k in {SENSOR_FREQUENCIES} (override sensor_every=<k>)")
    lines.append("profiles:")
    for name, text in PROFILES.items():
        lines.append(f"  {name:<10} {text}")
    lines.append("experiments (reproduce <name> [--profile ...] [--dry-run]; reproduce status <name>):")
    for e in EXPERIMENTS.values():
        note = hooks_of(e.name).note
        own = f" ({note})" if note else ""
        lines.append(f"  {e.name:<10} {e.figure:<22} {e.description}{own}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="reproduce list", description=__doc__)
    parser.add_argument("what", nargs="?", choices=("all", "tasks", "methods", "suite"), default="all",
                        help="suite: every dm_control suite task, the paper's and the others (loads dm_control)")
    args = parser.parse_args(argv)
    if args.what == "suite":
        from harness.envs.suite import suite_names
        from harness.envs.tasks import get_task

        print(format_task_table([get_task(name) for name in suite_names()]))
        return 0
    if args.what in ("all", "tasks"):
        print("tasks:")
        print(format_task_table())
    if args.what == "all":
        print()
    if args.what in ("all", "methods"):
        print(format_registry())
    return 0
