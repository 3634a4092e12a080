"""`reproduce`: the command line of moser-repro.

Each subcommand lives in its own module and is imported only when called, so `reproduce list`,
`reproduce status`, `reproduce plot` and every `--dry-run` need neither torch nor dm_control.
`reproduce <experiment>` (fig3, table1, ...: reproduce/experiments.py) runs that experiment's
sweep (reproduce/commands/experiment.py).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

# Before anything imports torch: OpenMP threads that spin while waiting (GNU OpenMP's default)
# slowed a two-thread update 10-50x whenever another process was busy on these 2 cores (two
# sweep workers, a test run). At one thread (the `small` default) nothing waits, so nothing
# changes there. An explicit OMP_WAIT_POLICY in the environment wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

# name -> ("module:function", one-line help). Each function takes argv (list[str]) and returns
# an exit code.
COMMANDS: dict[str, tuple[str, str]] = {
    "list": ("reproduce.commands.listing:main", "tasks, methods, presets and experiments"),
    "train": ("reproduce.commands.train:main", "train one run of any method (--method, default moser; resumes)"),
    "ablation": ("reproduce.commands.ablation:main", "MOSER default + one ablation on the DMC tasks: --remove vwm|amim|nfp|frm (Table 2)"),
    "paper": ("reproduce.commands.paper:main", "every experiment of the paper, each run once: --dry-run plans hours, "
              "memory and disk per experiment and in total"),
    "status": ("reproduce.commands.experiment:status_main", "each run of an experiment: done / running / stopped / failed"),
    "plot": ("reproduce.commands.plot:main", "figures and tables of an experiment from its CSV only"),
    "claims": ("reproduce.analyses.claims:main", "the paper's claims, each with its runs and a verdict computed from their CSVs"),
    "report": ("reproduce.commands.report:main", "one static HTML page with every figure and table, ours beside the paper's"),
    "smoke": ("reproduce.commands.smoke:main", "a smoke MOSER run that ends in a figure of its return and camera path"),
    "fig1": ("reproduce.commands.experiment:fig1_main", "Fig. 1: MINE mutual information per viewpoint on Walker2d "
             "(with --workers/--backend/--dry-run: through the sweep runner)"),
    "mine": ("harness.mine:main", "estimate I(X;Y) with MINE for arrays saved in .npy/.npz files"),
    "views": ("harness.envs.viewgrid:main", "PNG grid of every task from a few camera poses"),
    "rescore": ("reproduce.analyses.rescore:main", "score a run's checkpoint again with the learned camera and with the "
                "camera held at the start pose (no training): <run>/rescore.csv"),
    "camera-course": ("reproduce.analyses.camera_course:main", "where a run's camera went, bin by bin, beside its "
                      "evaluation returns (Markdown; --csv)"),
    "viewmap": ("reproduce.analyses.viewmap:main", "a MOSER run's intrinsic rewards (and MINE) over a grid of fixed camera poses"),
}


def register_command(name: str, target: str, help_text: str, replace: bool = False) -> None:
    """Add `reproduce NAME` running 'module:function(argv) -> exit code' (an analysis, a tool);
    plugin modules call it (reproduce/plugins.py, docs/extending.md)."""
    if ":" not in target:
        raise ValueError(f"command {name!r}: target must be 'module:function', got {target!r}")
    if name in COMMANDS and not replace and COMMANDS[name][0] != target:
        raise ValueError(f"command {name!r} exists already; pick another name or pass replace=True")
    COMMANDS[name] = (target, help_text)


def _usage() -> str:
    from reproduce.experiments import EXPERIMENTS

    width = max(len(n) for n in [*COMMANDS, *EXPERIMENTS])
    lines = ["usage: reproduce <command> [options]", "", "commands:"]
    lines += [f"  {name:<{width}}  {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "experiments (reproduce <experiment> [--profile smoke|small|paper] [--dry-run] [--workers N] "
              "[--backend local|slurm] ...):"]
    lines += [f"  {e.name:<{width}}  {e.figure}: {e.description}" for e in EXPERIMENTS.values() if e.name not in COMMANDS]
    lines += ["", "`reproduce <command> --help` shows a command's options; `reproduce --version` the version."]
    return "\n".join(lines)


DEBUG_ENV = "REPRODUCE_DEBUG"
"""Set (to anything but 0) to see the traceback of an error instead of its one line; or pass --debug."""


def one_line(err: BaseException) -> str:
    """An error as one line: its message (its type's name where it has none), newlines folded."""
    text = " ".join(str(err).split()) or type(err).__name__
    if isinstance(err, KeyError) and text.startswith("'") and text.endswith("'"):
        text = text[1:-1]  # KeyError's quotes around the message
    return text


def _one_line_usage_errors() -> None:
    """argparse prints its whole usage block above an error; here every error is one line, with
    where to look for the options (each command's --help still shows the usage)."""
    def error(self: argparse.ArgumentParser, message: str):
        self.exit(2, f"{self.prog}: error: {message} (`{self.prog} --help` lists the options)\n")

    argparse.ArgumentParser.error = error  # this process is the command line: its parsers all behave so


def _dispatch(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        from reproduce.plugins import load_plugins

        load_plugins()  # the usage lists plugins' commands and experiments too
        print(_usage())
        return 0
    if argv[0] in ("--version", "-V"):
        from reproduce import version

        print(f"reproduce (moser-repro) {version()}")
        return 0
    name, rest = argv[0], argv[1:]
    from reproduce.experiments import EXPERIMENTS
    from reproduce.plugins import load_plugins

    load_plugins()  # after the registries exist, before any name is looked up in them

    if name in EXPERIMENTS and name not in COMMANDS:
        from reproduce.commands.experiment import main as experiment_main

        return int(experiment_main(argv) or 0)
    if name not in COMMANDS:
        print(f"reproduce: unknown command {name!r}. Known: {', '.join(COMMANDS)}; experiments: "
              f"{', '.join(e for e in EXPERIMENTS if e not in COMMANDS)}", file=sys.stderr)
        return 2
    target, _ = COMMANDS[name]
    module_name, func_name = target.split(":")
    func = getattr(importlib.import_module(module_name), func_name)
    return int(func(rest) or 0)


def main(argv: list[str] | None = None) -> int:
    """Dispatch `reproduce <command> ...` to the command's module, inside the one error boundary:
    any error becomes `reproduce <command>: error: <one line>` and exit 2 (with --debug or
    REPRODUCE_DEBUG=1 the traceback instead); a reader that closed the pipe (`| head`) ends the
    output quietly; Ctrl-C says how to resume. Results and run directories are left as they were:
    every writer of theirs replaces files atomically."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv or os.environ.get(DEBUG_ENV, "0") not in ("", "0")
    argv = [a for a in argv if a != "--debug"]
    command = argv[0] if argv and not argv[0].startswith("-") else ""
    prefix = f"reproduce {command}".rstrip()
    _one_line_usage_errors()
    try:
        code = _dispatch(argv)
        sys.stdout.flush()  # a closed pipe shows here, inside the boundary
        return code
    except BrokenPipeError:
        try:  # nothing more can be written to stdout; keep Python's exit flush from failing too
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except OSError:
            pass
        return 0
    except KeyboardInterrupt:
        if debug:
            raise
        print(f"{prefix}: interrupted; rerun the same command to resume (runs continue from their checkpoints)",
              file=sys.stderr)
        return 130
    except SystemExit:
        raise
    except Exception as err:  # noqa: BLE001 - the one boundary: every error is one line
        if debug:
            raise
        hint = "" if isinstance(err, (ValueError, OSError, LookupError, RuntimeError, MemoryError)) else \
            f" ({type(err).__name__}; rerun with --debug for the traceback)"
        print(f"{prefix}: error: {one_line(err)}{hint}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
