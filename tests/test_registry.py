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


@pytest.mark.parametrize("given, expected", [(None, "PASSIVE"), ("ACTIVE", "ACTIVE")])
def test_entry_point_sets_passive_openmp_waiting_unless_set(given, expected):
    import os

    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if given is not None:
        env["OMP_WAIT_POLICY"] = given
    code = "import reproduce.cli, os, sys; print(os.environ['OMP_WAIT_POLICY'], 'torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert out.split() == [expected, "False"]  # set before torch could have read it
