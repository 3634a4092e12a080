"""Registries and the `reproduce` command line (no training)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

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


def test_no_two_planned_runs_of_the_paper_share_a_resolved_config():
    """Every experiment at every profile, planned together: distinct run directories must train
    distinct configs (Fig. 5b's k equal to a task's own k is fig3's default run, not a second one).
    camera.from_run stays part of the key: the camera it names is only known once its source ends."""
    from harness.config import resolved_dict
    from reproduce.experiments import EXPERIMENTS, plan
    from reproduce.registry import method_config

    for profile in ("smoke", "small", "paper"):
        runs = {r.run_dir(): r for name in EXPERIMENTS for r in plan(name, profile)}
        seen: dict[str, str] = {}
        for run_dir, run in runs.items():
            source = [o for o in run.overrides if o.startswith("camera.from_run=")]
            planned = [o for o in run.overrides if o not in source]
            cfg = resolved_dict(method_config(run.method, profile, planned, task=run.task, seed=run.seed))
            key = json.dumps([run.method, cfg, source], sort_keys=True)
            assert key not in seen, f"{profile}: {run_dir} and {seen[key]} train the same config"
            seen[key] = run_dir
    fig5b = {r.setting: r for r in plan("fig5b", "smoke") if r.task == "cheetah_run"}
    assert fig5b["k=10"].run_dir() == "runs/moser/cheetah_run/smoke/default/seed0"  # cheetah's own k is 10
    assert "k=10" not in {r.variant for r in plan("fig5b", "smoke") if r.task == "cheetah_run"}


def test_a_reused_run_shows_its_setting_in_the_results(tmp_path):
    import pandas as pd

    from reproduce.experiments import plan
    from reproduce.results.collect import collect

    runs = [r for r in plan("fig5b", "smoke") if r.task == "cheetah_run" and r.shown_variant in ("k=10", "k=2")]
    for run in runs:
        d = Path(run.run_dir(str(tmp_path / "runs")))
        d.mkdir(parents=True)
        (d / "eval.csv").write_text("step,return\n0,1\n1000,2\n")
    tidy = pd.read_csv(collect("fig5b", runs, root=str(tmp_path / "runs"), out=str(tmp_path / "results")))
    assert sorted(set(tidy["variant"])) == ["k=10", "k=2"] and sorted(set(tidy["label"])) == ["k=10", "k=2"]
