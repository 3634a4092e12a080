"""Fig. 6: the camera parameters MOSER ends with per task, and the camera over training.

Final parameters: final_camera_d/az/el of each run's last evaluation (the pose at the end of
each evaluation episode, averaged over episodes), then mean ± std over seeds. Over training:
camera_d/az/el of every evaluation (the mean pose over all evaluation agent steps). Angles are
in degrees (the paper's Fig. 6 prints radians; the table gives both).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from reproduce.figures.bars import grouped_bars, series_of
from reproduce.figures.common import (BAND, ERRORBARS, Options, figure_legend, final_rows, mean_std, ordered_tasks,
                                      plt, profile_note, save, suptitle, task_title, write_table)
from reproduce.figures.curves import draw_curves

AXES = {"d": "distance d", "az": "azimuth (deg)", "el": "elevation (deg)"}


def _moser_only(frame: pd.DataFrame) -> pd.DataFrame:
    """MOSER's default runs when present, else every run in `frame`."""
    mine = frame[(frame["method"] == "moser") & (frame["variant"] == "")]
    return mine if len(mine) else frame


def fig6(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """fig6.png (final camera parameters per task), fig6_training.png (camera over training),
    fig6.md / fig6.csv (the final parameters)."""
    frame = _moser_only(frame)
    final = final_rows(frame)
    tasks = ordered_tasks(final)
    note = profile_note(frame)

    fig, axes = _rows(max(6.0, 1.0 * len(tasks) + 2))
    for ax, (key, name) in zip(axes, AXES.items()):
        values = {t: list(g[f"final_camera_{key}"]) for t, g in final.groupby("task")}
        grouped_bars(ax, [task_title(t) for t in tasks], [series_of(values, tasks, name, "#d62728")],
                     title=f"final {name}", ylabel=name)
    suptitle(fig, f"Fig. 6 (ours, {note}): camera pose at the end of the last evaluation's episodes; {ERRORBARS}")
    paths = save(fig, out, "fig6")

    colours = {t: plt.get_cmap("tab10")(i % 10) for i, t in enumerate(tasks)}
    shown = frame.assign(task=[task_title(t) for t in frame["task"]])
    fig, axes = _rows(10.0)
    for ax, (key, name) in zip(axes, AXES.items()):
        draw_curves(ax, shown, f"camera_{key}", by="task", colours={task_title(t): c for t, c in colours.items()},
                    order=[task_title(t) for t in tasks], title=f"{name} over training")
        ax.set_ylabel(name)
        if ax is not axes[-1]:
            ax.set_xlabel("")
    figure_legend(fig, axes)
    suptitle(fig, f"Camera over training (ours, {note}; mean pose over each evaluation): {BAND}")
    paths += save(fig, out, "fig6_training")

    rows, display = [], []
    for task in tasks:
        part = final[final["task"] == task]
        stats = {key: mean_std(part[f"final_camera_{key}"]) for key in AXES}
        rows.append({"task": task, "seeds": stats["d"][2], "final_step": int(part["step"].max()),
                     **{f"{k}_{s}": v for k, (m, sd, _) in stats.items() for s, v in (("mean", m), ("std", sd))},
                     "az_rad": np.deg2rad(stats["az"][0]), "el_rad": np.deg2rad(stats["el"][0])})
        display.append({"task": task_title(task), "d": _f(*stats["d"][:2]), "azimuth (deg)": _f(*stats["az"][:2]),
                        "elevation (deg)": _f(*stats["el"][:2]),
                        "(d, az, el) rad": f"({stats['d'][0]:.2f}, {np.deg2rad(stats['az'][0]):.2f}, "
                                           f"{np.deg2rad(stats['el'][0]):.2f})",
                        "seeds": stats["d"][2]})
    caption = f"Fig. 6 camera parameters (ours, {note}): mean ± std over seeds of the final pose."
    return paths + write_table(pd.DataFrame(display), pd.DataFrame(rows), out, "fig6", caption)


def _rows(width: float):
    """A figure of one row per camera axis (d, az, el) sharing the x axis: a grid that reads at the
    report's width, where three panels side by side made an 8-task strip 26 inches wide."""
    fig, axes = plt.subplots(len(AXES), 1, figsize=(width, 2.4 * len(AXES) + 0.9), sharex=True)
    return fig, list(axes)


def _f(mean: float, std: float) -> str:
    if not np.isfinite(mean):
        return "–"
    return f"{mean:.2f}" if not np.isfinite(std) else f"{mean:.2f} ± {std:.2f}"
