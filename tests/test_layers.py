"""The house plan: the layer contracts hold (import-linter, pyproject's [tool.importlinter]), and a run
directory made by the code before the shared harness moved out of moser/ resumes after it."""
from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from moser.config import PAPER_LITERAL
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
    assert "5 kept, 0 broken" in done.stdout


FIXTURE_MACHINE = json.loads((PREMOVE / "env.json").read_text())
"""The machine that computed the fixture: an AMX Xeon (bf16 flags amx_bf16, avx512_bf16; precision
auto, so bf16), 2 torch threads."""
EXACT_ANYWHERE = {"step", "episode", "length", "updates", "episodes"}
"""Columns whose values are bookkeeping, the same on every machine."""
CROSS_MACHINE_RTOL = 0.1
"""Tolerance of a number computed here against the same number computed on the fixture's machine.
The only such number that differs is the step-250 evaluation return: an untrained policy over 125
Jaco steps whose actions differ in their last bits between CPU kernels (measured: 0.4517 on an EPYC
with avx512_bf16, in fp32 and in bf16 alike; 0.4616 on another EPYC; the fixture's 0.4646)."""


def _machine(env: dict) -> str:
    flags = ", ".join(env.get("cpu_bf16_flags") or []) or "none"
    return f"bf16 flags {flags}, auto precision {env.get('auto_precision')}, {env.get('torch_threads')} threads"


def assert_rows_match_another_machine(here: list[dict], there: list[dict], what: str) -> None:
    """The same columns (but those no fixture row filled: other methods' metrics, which the trainer
    named before agents owned their columns) and bookkeeping exactly; every number within
    CROSS_MACHINE_RTOL of the fixture's."""
    where = f"{what}: computed here ({_machine(environment_info_here())}) against the fixture ({_machine(FIXTURE_MACHINE)})"
    unfilled = {k for k in (there[0] if there else {}) if not any(r[k] for r in there)}
    for mine, theirs in zip(here, there):
        assert set(mine) <= set(theirs) and set(theirs) - set(mine) <= unfilled, (
            f"{where}: columns differ: {sorted(set(mine) ^ set(theirs))}")
    for mine, theirs in zip(here, there, strict=True):
        for key, value in mine.items():
            if key in EXACT_ANYWHERE or not theirs[key] or not value:
                assert value == theirs[key], f"{where}: {key} {value!r} != {theirs[key]!r} (must be exact anywhere)"
            else:
                assert math.isclose(float(value), float(theirs[key]), rel_tol=CROSS_MACHINE_RTOL, abs_tol=1e-6), (
                    f"{where}: {key} at step {mine['step']} is {value}, fixture {theirs[key]} (rtol {CROSS_MACHINE_RTOL})")


def environment_info_here() -> dict:
    from harness.machine import CPU_BF16_FLAGS, cpu_flags, planned_precision

    return {"cpu_bf16_flags": [f for f in CPU_BF16_FLAGS if f in cpu_flags()], "auto_precision": planned_precision("auto", "cpu"),
            "torch_threads": 2}


def test_a_run_from_before_the_move_resumes_exactly(tmp_path: Path):
    """Resume the pre-move run to env step 500, and train the same run with today's code to 250 and
    then on to 500.

    - The resumed run keeps the fixture's own rows exactly and adds the one at 500.
    - Today's code to 250 writes the fixture's rows: bookkeeping exactly, numbers within
      CROSS_MACHINE_RTOL (the fixture was computed on another CPU: FIXTURE_MACHINE).
    - Both runs at 500 are computed here, so they must be identical: at the fixture's step 250 no
      update has run (seed_env_steps=400), so its checkpoint holds only seeded initial weights and
      random-action data, which every machine computes alike; the resume must lose or change nothing.
    """
    old = tmp_path / "old"
    shutil.copytree(PREMOVE, old)
    resumed = run_train(*ARGS, "total_env_steps=500", "--run-dir", str(old))
    assert "[resume]" in resumed.stdout and "from env step 250" in resumed.stdout, resumed.stdout[-2000:]
    assert "keeps the defaults it was saved with" in resumed.stdout  # the fixture predates learning math 3
    fresh = tmp_path / "fresh"  # the same run: the fixture's config, whose defaults are paper-literal's now
    run_train(*ARGS, *PAPER_LITERAL, "total_env_steps=250", "--run-dir", str(fresh))
    for name in ("train.csv", "eval.csv"):
        assert rows(old / name)[: len(rows(PREMOVE / name))] == rows(PREMOVE / name), f"{name}: the resume changed a kept row"
        assert_rows_match_another_machine(rows(fresh / name), rows(PREMOVE / name), name)
    run_train(*ARGS, *PAPER_LITERAL, "total_env_steps=500", "--run-dir", str(fresh))
    for name in ("train.csv", "eval.csv"):
        kept, new = rows(old / name)[-1], rows(fresh / name)[-1]
        # The old run keeps the columns it started with (other methods' metrics, empty); every value the same.
        assert {k: v for k, v in kept.items() if k in new} == new, name
        assert set(new) <= set(kept) and not any(kept[k] for k in set(kept) - set(new)), name
    assert [int(r["step"]) for r in rows(old / "eval.csv")] == [0, 250, 500]
    assert [int(r["step"]) for r in rows(fresh / "eval.csv")] == [0, 250, 500]
