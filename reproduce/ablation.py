"""`reproduce ablation --remove amim`: one MOSER ablation run (Fig. 5a, appendix Table 2).

The removed part comes from reproduce.registry.ABLATIONS; the run directory is
runs/moser/<task>/<preset>/-<part>/seed<k>, and rerunning resumes it.
"""
from __future__ import annotations

import argparse
import sys

from reproduce.registry import ABLATIONS, RunSpec


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="reproduce ablation", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--remove", required=True, help=f"one of {', '.join(ABLATIONS)}")
    parser.add_argument("--task", default="walker_walk")
    parser.add_argument("--preset", default="small")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("overrides", nargs="*", help="further dotted overrides")
    args = parser.parse_args(argv)
    if args.remove not in ABLATIONS:
        print(f"reproduce ablation: unknown part {args.remove!r}; valid: {', '.join(ABLATIONS)}", file=sys.stderr)
        return 2
    override, _ = ABLATIONS[args.remove]
    spec = RunSpec("moser", args.task, args.seed, args.preset, (override, *args.overrides), variant=f"-{args.remove}")
    from reproduce.train import main as train_main

    return train_main(["--task", spec.task, "--preset", spec.profile, "--seed", str(spec.seed),
                       "--run-dir", spec.run_dir(), *spec.overrides])
