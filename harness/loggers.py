"""Loggers beside the run's CSVs: the trainer hands each a copy of what it writes to train.csv and
eval.csv, and the evaluation videos. The CSVs stay the source of truth; a logger is a view of them.

    logger=csv          the CSVs alone (Logger: does nothing)
    logger=tensorboard  also <run>/tensorboard/ event files (TensorBoardLogger; the `tensorboard` extra)

Another backend is one small class: subclass Logger, add it to LOGGERS. A resumed run gives the
logger the env step of its checkpoint, and the logger must drop what it logged after that step (the
trainer redoes that work), as the trainer trims the CSVs.
"""
from __future__ import annotations

import importlib.util
import io
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

LOGGERS = {"csv": "harness.loggers:Logger", "tensorboard": "harness.loggers:TensorBoardLogger"}
"""RunConfig.logger value -> 'module:Class' of its backend."""


class Logger:
    """The logger interface, and the `csv` backend: the trainer writes the CSVs itself, so nothing here.

    `run_dir` is the run directory; `resume_step` the env step of the checkpoint a resumed run
    continues from (drop anything logged after it), or None for a run that starts afresh (drop all).
    """

    def __init__(self, run_dir: str | Path, resume_step: int | None = None):
        self.run_dir, self.resume_step = Path(run_dir), resume_step

    def log_scalars(self, kind: str, step: int, row: dict[str, Any]) -> None:
        """One CSV row of `kind` ('train' or 'eval') at env step `step`."""

    def log_video(self, kind: str, step: int, frames: list[np.ndarray]) -> None:
        """An evaluation video: frames of (H, W, 3) uint8."""

    def close(self) -> None:
        """Flush and release what the logger holds."""


def check_logger(name: str) -> None:
    """ValueError, saying what to do, for an unknown logger or one whose package is not installed."""
    if name not in LOGGERS:
        raise ValueError(f"logger={name!r} is not one of {', '.join(LOGGERS)}")
    if name == "tensorboard" and importlib.util.find_spec("tensorboard") is None:
        raise ValueError("logger=tensorboard needs the tensorboard package: pip install 'moser-repro[tensorboard]' "
                         "(or use logger=csv)")


def make_logger(name: str, run_dir: str | Path, resume_step: int | None) -> Logger:
    """The backend called `name` for `run_dir` (see Logger for resume_step)."""
    import importlib

    check_logger(name)
    module, _, cls = LOGGERS[name].partition(":")
    return getattr(importlib.import_module(module), cls)(run_dir, resume_step)


def _numbers(row: dict[str, Any]):
    """(column, float) for each finite number of a CSV row (a fixed MJCF view's NaN camera is left out)."""
    for key, value in row.items():
        if isinstance(value, (bool, np.bool_)) or key == "step":
            continue
        if isinstance(value, (int, float, np.integer, np.floating)) and math.isfinite(float(value)):
            yield key, float(value)


class TensorBoardLogger(Logger):
    """Scalars `<kind>/<column>` (the camera pose is train/camera_d, _az, _el and eval/camera_*,
    eval/final_camera_*) and evaluation videos `<kind>/video` (animated GIF images) in
    <run>/tensorboard/, flushed after every call so a kill loses nothing the CSVs have.

    On resume the event files are rewritten without the events after `resume_step`, so no step
    appears twice for any reader (TensorBoard, EventAccumulator, a plain event-file loop).
    """

    FOLDER = "tensorboard"

    def __init__(self, run_dir: str | Path, resume_step: int | None = None):
        super().__init__(run_dir, resume_step)
        from tensorboard.summary.writer.event_file_writer import EventFileWriter

        self.log_dir = self.run_dir / self.FOLDER
        self.log_dir.mkdir(parents=True, exist_ok=True)
        kept = self._trim(resume_step)
        self._writer = EventFileWriter(str(self.log_dir))
        for event in kept:
            self._writer.add_event(event)
        self._writer.flush()
        # Only now, with the kept events on disk in the new file, do the old files go.
        for path in self._old:
            path.unlink(missing_ok=True)

    def _trim(self, resume_step: int | None) -> list:
        """The summary events of the existing files at steps <= resume_step, one per (tag, step): the
        latest file's, so a kill between writing the new file and removing the old ones is harmless."""
        from tensorboard.backend.event_processing.event_file_loader import LegacyEventFileLoader

        self._old = sorted(self.log_dir.glob("events.out.tfevents.*"))
        if resume_step is None:
            return []
        latest: dict[tuple[str, int], Any] = {}
        for path in self._old:
            for event in LegacyEventFileLoader(str(path)).Load():  # the protos as written
                if not event.HasField("summary") or event.step > resume_step:
                    continue
                for value in event.summary.value:
                    latest[(value.tag, event.step)] = (event.wall_time, value)
        from tensorboard.compat.proto.event_pb2 import Event
        from tensorboard.compat.proto.summary_pb2 import Summary

        return [Event(wall_time=wall, step=step, summary=Summary(value=[value]))
                for (_, step), (wall, value) in sorted(latest.items(), key=lambda kv: (kv[0][1], kv[0][0]))]

    def _add(self, step: int, values: list) -> None:
        from tensorboard.compat.proto.event_pb2 import Event
        from tensorboard.compat.proto.summary_pb2 import Summary

        self._writer.add_event(Event(wall_time=time.time(), step=int(step), summary=Summary(value=values)))
        self._writer.flush()

    def log_scalars(self, kind: str, step: int, row: dict[str, Any]) -> None:
        """Each finite number of the row as the scalar `<kind>/<column>` at env step `step`."""
        from tensorboard.compat.proto.summary_pb2 import Summary

        self._add(step, [Summary.Value(tag=f"{kind}/{key}", simple_value=value) for key, value in _numbers(row)])

    def log_video(self, kind: str, step: int, frames: list[np.ndarray]) -> None:
        """The frames as one animated GIF image `<kind>/video` (TensorBoard's images tab plays it)."""
        import imageio.v2 as imageio
        from tensorboard.compat.proto.summary_pb2 import Summary

        buf = io.BytesIO()
        imageio.mimsave(buf, [np.asarray(f, np.uint8) for f in frames], format="GIF", duration=0.04)
        height, width = np.asarray(frames[0]).shape[:2]
        image = Summary.Image(height=height, width=width, colorspace=3, encoded_image_string=buf.getvalue())
        self._add(step, [Summary.Value(tag=f"{kind}/video", image=image)])

    def close(self) -> None:
        """Flush and close the event file."""
        self._writer.close()
