"""`reproduce`: the command line of moser-repro.

Each subcommand lives in its own module and is imported only when called, so `reproduce list`
and `reproduce plot` need neither torch nor dm_control.
"""
from __future__ import annotations

import importlib
import sys

# name -> ("module:function", one-line help). Each function takes argv (list[str]) and returns
# an exit code.
COMMANDS: dict[str, tuple[str, str]] = {
    "list": ("reproduce.listing:main", "tasks, methods, presets and experiments"),
    "train": ("reproduce.train:main", "train one run of any method (--method, default moser; resumes)"),
    "ablation": ("reproduce.ablation:main", "one MOSER ablation run: --remove vwm|amim|nfp|frm (Fig. 5a)"),
    "smoke": ("reproduce.smoke:main", "a smoke MOSER run that ends in a figure of its return and camera path"),
    "fig1": ("reproduce.fig1:main", "Fig. 1: MINE mutual information per viewpoint on Walker2d"),
    "mine": ("moser.mine:main", "estimate I(X;Y) with MINE for arrays saved in .npy/.npz files"),
    "views": ("moser.envs.viewgrid:main", "PNG grid of every task from a few camera poses"),
}


def _usage() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = ["usage: reproduce <command> [options]", "", "commands:"]
    lines += [f"  {name:<{width}}  {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "`reproduce <command> --help` shows a command's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Dispatch `reproduce <command> ...` to the command's module."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"reproduce: unknown command {name!r}. Known: {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    target, _ = COMMANDS[name]
    module_name, func_name = target.split(":")
    func = getattr(importlib.import_module(module_name), func_name)
    return int(func(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
