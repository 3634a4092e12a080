"""MOSER's real entry point on the smoke preset: end to end, kill -9 and resume, determinism,
refused config changes, non-finite losses, bad input."""
from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from moser.train import main as train_main

TIMING = {"wall_s", "steps_per_s"}  # the only columns allowed to differ between identical runs
SMOKE = ["--task", "walker_walk", "--preset", "smoke", "--seed", "3"]


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(fh)]


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "reproduce", "train", *args]


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory) -> Path:
    """One uninterrupted smoke run through the real console entry point."""
    run = tmp_path_factory.mktemp("ref") / "run"
    done = subprocess.run(_cli(*SMOKE, "--run-dir", str(run)), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return run


def test_smoke_run_writes_the_run_directory(reference_run: Path):
    for name in ("config.json", "env.json", "train.csv", "eval.csv", "checkpoint.pt", "DONE"):
        assert (reference_run / name).exists(), name
    train, evals = _rows(reference_run / "train.csv"), _rows(reference_run / "eval.csv")
    assert [int(r["step"]) for r in train] == [1000, 2000]
    assert [int(r["step"]) for r in evals] == [0, 1000, 2000]  # final performance = last evaluation
    # The sensory policy acted and was rewarded by the world model in the second episode.
    second = train[1]
    assert float(second["r_amim"]) <= 0 and float(second["r_nfp"]) < -11000 and second["sensor_alpha"]
    assert int(second["updates"]) > 0 and float(second["model_loss"]) > 0
    # Evaluation moves the camera: the sensory policy acts in evaluation episodes.
    assert any(abs(float(r["final_camera_d"]) - 3.0) > 1e-3 for r in evals)


def test_kill_and_resume_gives_the_same_rows(reference_run: Path, tmp_path: Path):
    run = tmp_path / "run"
    proc = subprocess.Popen(_cli(*SMOKE, "--run-dir", str(run)), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 300
    # Kill -9 during the second episode: after the first episode's checkpoint was written.
    while time.time() < deadline:
        if (run / "train.csv").exists() and len(_rows(run / "train.csv")) >= 1 and (run / "checkpoint.pt").exists():
            break
        if proc.poll() is not None:
            pytest.fail(f"run ended before it could be killed: {proc.stderr.read().decode()[-2000:]}")
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (run / "DONE").exists()
    resumed = subprocess.run(_cli(*SMOKE, "--run-dir", str(run)), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "[resume]" in resumed.stdout
    # Same rows as the uninterrupted run: none lost, none duplicated, identical values (CPU).
    assert _rows(run / "train.csv") == _rows(reference_run / "train.csv")
    assert _rows(run / "eval.csv") == _rows(reference_run / "eval.csv")
    # Rerunning a finished run does nothing.
    again = subprocess.run(_cli(*SMOKE, "--run-dir", str(run)), capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "[done]" in again.stdout
    assert _rows(run / "eval.csv") == _rows(reference_run / "eval.csv")


def test_changed_config_is_refused(reference_run: Path, capsys):
    code = train_main([*SMOKE, "--run-dir", str(reference_run), "model.deter=64"])
    assert code == 3
    err = capsys.readouterr().err
    assert "different config" in err and "model.deter" in err


def test_bad_input_is_refused(tmp_path: Path, capsys):
    assert train_main(["--task", "walker_run", "--preset", "smoke", "--run-dir", str(tmp_path / "a")]) == 2
    assert "known tasks" in capsys.readouterr().err
    assert train_main(["--preset", "giant", "--run-dir", str(tmp_path / "b")]) == 2
    assert "paper, small, smoke" in capsys.readouterr().err
    assert train_main(["--preset", "smoke", "--run-dir", str(tmp_path / "c"), "intrinsic.amim_form=entropy"]) == 2
    assert "posterior_entropy" in capsys.readouterr().err


def test_non_finite_loss_stops_and_keeps_the_checkpoint(tmp_path: Path, capsys):
    # An absurd learning rate drives the world model to inf/NaN within a few updates.
    run = tmp_path / "run"
    code = train_main([*SMOKE, "--run-dir", str(run), "model.lr=1e12", "model.grad_clip=1e30", "updates_per_train=20"])
    assert code == 3
    assert "non-finite" in (run / "FAILED").read_text() or "nan" in (run / "FAILED").read_text().lower()
    assert "last good checkpoint" in capsys.readouterr().err
    assert (run / "checkpoint.pt").exists() and not (run / "DONE").exists()
