"""Loggers beside the CSVs: the interface, the TensorBoard backend's resume (no step twice, for
TensorBoard's reader and for a plain loop over the event files), the config field, and a real run
killed and resumed with logger=tensorboard whose event files match its CSVs."""
from __future__ import annotations

import time
from pathlib import Path

import pytest

from harness.config import ConfigError, RESUMABLE_CHANGES
from harness.loggers import LOGGERS, Logger, check_logger, make_logger
from runtools import kill_after, rows, run_train

pytest.importorskip("tensorboard")
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator  # noqa: E402
from tensorboard.backend.event_processing.event_file_loader import LegacyEventFileLoader  # noqa: E402


def scalars(log_dir: Path, tag: str) -> list[tuple[int, float]]:
    """(step, value) of `tag` as TensorBoard's own reader gives them."""
    acc = EventAccumulator(str(log_dir), size_guidance={"scalars": 0, "images": 0})
    acc.Reload()
    return [(e.step, e.value) for e in acc.Scalars(tag)] if tag in acc.Tags()["scalars"] else []


def raw_steps(log_dir: Path, tag: str) -> list[int]:
    """Every step at which `tag` occurs in any event file, duplicates kept (no purging reader)."""
    return sorted(e.step for path in log_dir.glob("events.out.tfevents.*") for e in LegacyEventFileLoader(str(path)).Load()
                  if e.HasField("summary") for v in e.summary.value if v.tag == tag)


def same(logged, csv_rows) -> bool:
    """The same steps, and values equal to float32 and the CSV's six significant digits."""
    return [s for s, _ in logged] == [s for s, _ in csv_rows] and \
        [v for _, v in logged] == pytest.approx([v for _, v in csv_rows], rel=1e-5, abs=1e-12)


def _log(logger, steps, sign=1.0):
    for s in steps:
        logger.log_scalars("train", s, {"step": s, "return": sign * s, "camera_d": 3.0 + s / 1000,
                                        "kl": float("nan"), "sensor_out_of_bounds": None})


def test_a_resumed_tensorboard_log_has_each_step_once(tmp_path: Path):
    first = make_logger("tensorboard", tmp_path, None)
    _log(first, range(0, 600, 100))  # a run killed after step 500 ...
    first.close()
    time.sleep(1.1)  # event file names carry the second; the resumed file must be a new one
    second = make_logger("tensorboard", tmp_path, 300)  # ... resumed from its checkpoint at 300
    _log(second, range(400, 700, 100), sign=-1.0)  # redone work: other values, so stale ones show
    second.close()
    log_dir = tmp_path / "tensorboard"
    expected = [(0, 0.0), (100, 100.0), (200, 200.0), (300, 300.0), (400, -400.0), (500, -500.0), (600, -600.0)]
    assert scalars(log_dir, "train/return") == expected
    assert raw_steps(log_dir, "train/return") == [s for s, _ in expected]
    assert [s for s, _ in scalars(log_dir, "train/camera_d")] == [s for s, _ in expected]
    assert raw_steps(log_dir, "train/kl") == [] and raw_steps(log_dir, "train/step") == []  # NaN, None, the step itself
    # A run that starts afresh (no checkpoint) drops every old event, as the trainer drops its CSVs.
    make_logger("tensorboard", tmp_path, None).close()
    assert raw_steps(log_dir, "train/return") == []


def test_the_csv_logger_writes_nothing_and_the_field_is_checked(tmp_path: Path, monkeypatch):
    logger = make_logger("csv", tmp_path, None)
    assert type(logger) is Logger
    _log(logger, [0, 100])
    logger.log_video("eval", 0, [])
    logger.close()
    assert list(tmp_path.iterdir()) == []
    assert set(LOGGERS) == {"csv", "tensorboard"} and "logger" in RESUMABLE_CHANGES
    from moser.config import make_config

    assert make_config("smoke").logger == "csv"
    assert make_config("smoke", ["logger=tensorboard"]).logger == "tensorboard"
    with pytest.raises(ConfigError, match="logger='wandb' is not one of csv, tensorboard"):
        make_config("smoke", ["logger=wandb"])
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "tensorboard" else real(name, *a))
    with pytest.raises(ValueError, match=r"pip install 'moser-repro\[tensorboard\]'"):
        check_logger("tensorboard")


def test_a_killed_and_resumed_run_logs_each_step_once(tmp_path: Path):
    """jaco smoke: episodes of 250 env steps, checkpoints at 250 and 750. Killed once the train row
    at 500 is logged (after the checkpoint at 250), resumed: the event files hold every train and
    eval step once, with the CSVs' values, and a video per evaluation."""
    args = ["--task", "jaco_reach_top_left", "--preset", "smoke", "logger=tensorboard", "save_video=true",
            "--run-dir", str(tmp_path)]
    kill_after("| train | step      500", *args, delay=0.2)
    log_dir = tmp_path / "tensorboard"
    assert 500 in raw_steps(log_dir, "train/return")  # logged before the kill: the resume must drop it
    resumed = run_train(*args)
    assert "from env step 250" in resumed.stdout, resumed.stdout[-2000:]
    train, evals = rows(tmp_path / "train.csv"), rows(tmp_path / "eval.csv")
    assert raw_steps(log_dir, "train/return") == [250, 500, 750, 1000, 1250] == [int(r["step"]) for r in train]
    assert same(scalars(log_dir, "train/return"), [(int(r["step"]), float(r["return"])) for r in train])
    assert raw_steps(log_dir, "eval/return") == [0, 750, 1250] == [int(r["step"]) for r in evals]
    assert same(scalars(log_dir, "eval/final_camera_d"), [(int(r["step"]), float(r["final_camera_d"])) for r in evals])
    assert raw_steps(log_dir, "train/camera_az") == [250, 500, 750, 1000, 1250]
    assert raw_steps(log_dir, "eval/video") == [0, 750, 1250]
    acc = EventAccumulator(str(log_dir), size_guidance={"images": 0})
    acc.Reload()
    gif = acc.Images("eval/video")[0].encoded_image_string
    assert gif[:6] in (b"GIF87a", b"GIF89a")
