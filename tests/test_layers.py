"""The house plan: the layer contracts hold (import-linter, pyproject's [tool.importlinter]), and a run
directory made by the code before the shared harness moved out of moser/ resumes after it."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from runtools import rows, run_train

ROOT = Path(__file__).resolve().parents[1]
PREMOVE = Path(__file__).parent / "fixtures" / "premove_run"
"""A MOSER smoke run on jaco_reach_top_left stopped at its checkpoint at env step 250, written by
the tree of commit b01e9ba (moser/trainer.py, moser/replay.py, ...): config.json, env.json, the CSVs,
checkpoint.pt and its replay chunk."""
ARGS = ["--task", "jaco_reach_top_left", "--preset", "smoke", "--seed", "0", "checkpoint_every_env_steps=250"]


def test_layer_contracts_hold():
    lint = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    if not Path(lint).exists():
        pytest.skip("import-linter is not installed (pip install -e '.[dev]')")
    done = subprocess.run([lint, "--config", str(ROOT / "pyproject.toml")], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "4 kept, 0 broken" in done.stdout


def test_a_run_from_before_the_move_resumes_exactly(tmp_path: Path):
    """Resume the pre-move run to env step 500, and train the same run with today's code to 250 and
    then on to 500: every row identical (CPU), so the move changed no computation and no file."""
    old = tmp_path / "old"
    shutil.copytree(PREMOVE, old)
    resumed = run_train(*ARGS, "total_env_steps=500", "--run-dir", str(old))
    assert "[resume]" in resumed.stdout and "from env step 250" in resumed.stdout, resumed.stdout[-2000:]
    fresh = tmp_path / "fresh"
    run_train(*ARGS, "total_env_steps=250", "--run-dir", str(fresh))
    for name in ("train.csv", "eval.csv"):  # today's code to 250 writes what the old code wrote
        assert rows(fresh / name) == rows(PREMOVE / name), name
    run_train(*ARGS, "total_env_steps=500", "--run-dir", str(fresh))
    for name in ("train.csv", "eval.csv"):
        assert rows(old / name) == rows(fresh / name), name
    assert [int(r["step"]) for r in rows(old / "eval.csv")] == [0, 250, 500]
