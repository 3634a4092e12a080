"""One run at a glance: return curves, the camera parameters over training, and the camera path
of the latest evaluation episode. Reads only train.csv, eval.csv and camera_path.csv (harness.rundir.RunDir).
"""
from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib.pyplot as plt  # noqa: E402

from harness.rundir import RunDir, RunFileError  # noqa: E402
from reproduce.figures.common import stable_metadata  # noqa: E402


class RunLogError(ValueError):
    """A run directory whose CSVs are missing or malformed."""


def _read(rd: RunDir, name: str, needed: tuple[str, ...]):
    """One of the run's CSVs (RunDir.rows), needed; RunLogError naming it when absent or malformed."""
    try:
        frame = rd.rows(name, needed)
    except RunFileError as err:
        raise RunLogError(str(err)) from None
    if frame is None:
        what = "is empty" if (rd / name).exists() else "does not exist"
        raise RunLogError(f"{rd / name} {what}; is this a run directory?")
    return frame


def plot_run(run_dir: str | Path, out: str | Path, title: str | None = None) -> Path:
    """Draw the run summary of `run_dir` to `out` (PNG; a PDF is written beside it)."""
    rd, out = RunDir(run_dir), Path(out)
    train = _read(rd, RunDir.TRAIN, ("step", "return", "camera_d", "camera_az", "camera_el"))
    evals = _read(rd, RunDir.EVAL, ("step", "return", "return_std"))
    try:
        path = rd.camera_path()
    except RunFileError as err:
        raise RunLogError(str(err)) from None

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    ax = axes[0]
    ax.plot(train["step"], train["return"], color="0.6", lw=1, label="training episode")
    ax.plot(evals["step"], evals["return"], "o-", color="C0", label="evaluation (mean)")
    ax.fill_between(evals["step"], evals["return"] - evals["return_std"], evals["return"] + evals["return_std"],
                    color="C0", alpha=0.2, lw=0, label="evaluation ± 1 std over episodes")
    ax.set(xlabel="environment steps", ylabel="episode return", title="return")
    ax.legend(fontsize=8)

    ax = axes[1]
    for col, label, color in (("camera_az", "azimuth (deg)", "C1"), ("camera_el", "elevation (deg)", "C2")):
        ax.plot(train["step"], train[col], color=color, label=label)
    ax.set(xlabel="environment steps", ylabel="degrees", title="camera over training (episode means)")
    twin = ax.twinx()
    twin.plot(train["step"], train["camera_d"], color="C3", ls="--", label="distance")
    twin.set_ylabel("distance")
    handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    ax.legend(handles, [h.get_label() for h in handles], fontsize=8)

    ax = axes[2]
    if path is not None and len(path):
        ax.plot(path["t"], path["camera_az"], color="C1", label="azimuth (deg)")
        ax.plot(path["t"], path["camera_el"], color="C2", label="elevation (deg)")
        twin = ax.twinx()
        twin.plot(path["t"], path["camera_d"], color="C3", ls="--", label="distance")
        twin.set_ylabel("distance")
        handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
        ax.legend(handles, [h.get_label() for h in handles], fontsize=8)
        step = int(path["eval_step"].iloc[0]) if "eval_step" in path.columns else None
        ax.set_title(f"camera path, first evaluation episode at step {step:,}" if step is not None else "camera path")
    else:
        ax.set_title("camera path (no evaluation yet)")
    ax.set(xlabel="agent step in episode", ylabel="degrees")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    fig.savefig(out.with_suffix(".pdf"), metadata=stable_metadata(out.with_suffix(".pdf")))
    plt.close(fig)
    return out
