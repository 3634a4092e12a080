"""Registries and the `reproduce` command line (no training)."""
from __future__ import annotations

import subprocess
import sys

import pytest

from reproduce import cli
from reproduce.experiments import EXPERIMENTS, plan
from reproduce.registry import ABLATIONS, METHODS, RunSpec, load, method_config


def test_registry_targets_resolve():
    for method in METHODS.values():
        assert callable(load(method.agent)) and isinstance(load(method.presets), dict)
        for preset in ("paper", "small", "smoke"):
            method_config(method.name, preset)
    for name in EXPERIMENTS:  # every experiment plans runs of registered methods, each directory once
        runs = plan(name, "smoke")
        assert len({r.run_dir() for r in runs}) == len(runs)
    for name, (target, _) in cli.COMMANDS.items():
        assert callable(load(target)), name


def test_ablation_overrides_are_valid_configs():
    from moser.config import make_config

    for override, _ in ABLATIONS.values():
        make_config("smoke", [override])
    assert RunSpec("moser", "walker_walk", 2, "small", ("intrinsic.amim=0",), "-amim").run_dir() == \
        "runs/moser/walker_walk/small/-amim/seed2"


def test_list_imports_neither_torch_nor_dm_control():
    code = ("import sys; from reproduce.cli import main; main(['list']); "
            "bad = [m for m in ('torch', 'dm_control', 'mujoco') if m in sys.modules]; "
            "assert not bad, bad")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "walker_walk" in done.stdout and "moser" in done.stdout and "fig1" in done.stdout


def test_unknown_command_and_ablation(capsys):
    assert cli.main(["frobnicate"]) == 2
    assert "Known:" in capsys.readouterr().err
    assert cli.main(["ablation", "--remove", "everything"]) == 2
    assert "vwm, amim, nfp, frm" in capsys.readouterr().err
    assert cli.main([]) == 0


@pytest.mark.parametrize("argv", [["train", "--help"], ["ablation", "--help"]])
def test_help_exits_cleanly(argv):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 0
