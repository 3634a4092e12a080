"""Curves over training: Fig. 3 (DMC learning curves), the sensory temperature (appendix Fig. 4),
the intrinsic rewards (appendix E.4) and the harness's own comparisons (precision,
camera_variants) and checks (SUGARL's inverse model). One helper, `draw_curves`, draws every curve of the project (also Fig. 6's
camera over training): mean over seeds with a min-max band."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from reproduce.experiments import DMC_TASKS
from reproduce.figures.common import (BAND, RUN_KEYS, STEPS, Options, empty_panel, figure_legend, final_rows, fmt,
                                      label_colours, mean_std, ordered_tasks, paper_numbers, plt, profile_note, save,
                                      suptitle, task_title, write_table)

MAX_POINTS = 200
"""Above this many distinct steps (train.csv: one row per episode), runs are binned to 100 bins."""
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">")
"""One marker per line of a panel, so identical curves (precision's fp32 and bf16) stay distinguishable."""
MARKS = 8
"""About this many markers per line; each line's are shifted so that equal lines' do not coincide."""


def _markevery(points: int, index: int, lines: int):
    """Which of `points` points line `index` of `lines` marks: all of them when there are few, else
    about MARKS, starting at a different point for each line."""
    if points <= MARKS:
        return None
    stride = points // MARKS
    return (index * stride // max(lines, 1) % stride, stride)


def _binned_steps(steps: pd.Series, bins: int = 100) -> pd.Series:
    """Each step mapped to the mean step of its bin when there are many distinct steps."""
    if steps.nunique() <= MAX_POINTS:
        return steps.astype(float)
    edges = np.linspace(steps.min(), steps.max(), bins + 1)
    which = np.clip(np.searchsorted(edges, steps, side="right") - 1, 0, bins - 1)
    return steps.groupby(which).transform("mean").astype(float)


def draw_curves(ax, frame: pd.DataFrame, y: str, *, by: str = "label", colours: dict | None = None,
                order: list | None = None, title: str | None = None) -> None:
    """Draw `y` against env steps on `ax`, one line per value of column `by`.

    Each run is first averaged within a step (or step bin), then the line is the mean over
    runs (seeds) and the band spans their min and max. The legend label says n (runs). The line is
    solid where every run has a value and dashed where only some do (unfinished runs collected
    with --collect-only), so a mean of fewer seeds never passes for the mean of all. Each line has
    its own marker (MARKERS), placed apart from the other lines' markers.
    """
    data = frame.dropna(subset=[y])
    if title:
        ax.set_title(title, fontsize=10)
    if data.empty:
        empty_panel(ax, f"no {y} values")
        return
    data = data.assign(x=_binned_steps(data["step"]))
    groups = order if order is not None else list(dict.fromkeys(data[by]))
    for index, key in enumerate(groups):
        part = data[data[by] == key]
        if part.empty:
            continue
        per_run = part.groupby([*RUN_KEYS, "x"])[y].mean().reset_index()
        stats = per_run.groupby("x")[y].agg(["mean", "min", "max", "count"])
        n = per_run.groupby(RUN_KEYS).ngroups
        colour = (colours or {}).get(key)
        full = stats[stats["count"] == n]
        partial = len(full) < len(stats)
        label = f"{key} (n={n}; dashed: fewer)" if partial else f"{key} (n={n})"
        marks = {"marker": MARKERS[index % len(MARKERS)], "ms": 4, "mfc": "white", "mew": 1.0}
        if len(full):
            line, = ax.plot(full.index, full["mean"], color=colour, lw=1.6, label=label,
                            markevery=_markevery(len(full), index, len(groups)), **marks)
            colour, label = line.get_color(), "_nolegend_"
        if partial:
            line, = ax.plot(stats.index, stats["mean"], color=colour, lw=1.2, ls="--", label=label,
                            markevery=_markevery(len(stats), index, len(groups)), **marks)
        ax.fill_between(stats.index, stats["min"], stats["max"], color=line.get_color(), alpha=0.2, lw=0)
    ax.xaxis.set_major_formatter(STEPS)
    ax.set_xlabel("environment steps")
    ax.grid(alpha=0.3)


def _panels(n: int, rows: int = 1, width: float = 3.8, height: float = 3.2):
    """n columns x `rows` panels; at least 6 inches wide, so a one-task figure's title and legend fit."""
    fig, axes = plt.subplots(rows, n, figsize=(max(width * n, 6.0), height * rows + 0.8), squeeze=False)
    return fig, axes


def fig3(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """Fig. 3: return vs env steps per DMC task, one line per method; the paper's final return
    (appendix Table 1) as a dashed line in the method's colour."""
    tasks = ordered_tasks(frame, DMC_TASKS)
    colours = label_colours(frame)
    paper = paper_numbers("table1", opts.paper_tables)
    fig, axes = _panels(len(tasks))
    for ax, task in zip(axes[0], tasks):
        part = frame[frame["task"] == task]
        draw_curves(ax, part, "return", colours=colours, title=task_title(task))
        for label in dict.fromkeys(part["label"]):
            ref = paper[(paper["method"] == label) & (paper["task"] == task)]
            if len(ref):
                ax.axhline(float(ref["mean"].iloc[0]), color=colours.get(label), ls="--", lw=1, alpha=0.6)
    axes[0][0].plot([], [], "k--", lw=1, alpha=0.6, label="paper's final return (appendix Table 1)")
    axes[0][0].set_ylabel("episode return")
    figure_legend(fig, axes)
    suptitle(fig, f"Fig. 3 (ours, {profile_note(frame)}): {BAND}")
    return save(fig, out, "fig3")


def _over_training(frame: pd.DataFrame, out: Path, name: str, columns: dict[str, str], what: str) -> list[Path]:
    """Rows = `columns` (column -> y label), panels = DMC tasks, lines = labels."""
    tasks = ordered_tasks(frame, DMC_TASKS)
    colours = label_colours(frame)
    fig, axes = _panels(len(tasks), rows=len(columns), height=2.8)
    for r, (col, ylabel) in enumerate(columns.items()):
        for ax, task in zip(axes[r], tasks):
            draw_curves(ax, frame[frame["task"] == task], col, colours=colours,
                        title=task_title(task) if r == 0 else None)
            values = frame.loc[frame["task"] == task, col].dropna()
            if col == "sensor_alpha" and len(values) and values.min() > 0 and values.max() / values.min() > 20:
                ax.set_yscale("log")
        axes[r][0].set_ylabel(ylabel)
    figure_legend(fig, axes)
    suptitle(fig, f"{what} (ours, {profile_note(frame)}; train.csv, one point per episode, "
             f"binned when dense): {BAND}")
    return save(fig, out, name)


def alpha(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """The sensory SAC's temperature over training, per DMC task (appendix Fig. 4)."""
    return _over_training(frame, out, "alpha", {"sensor_alpha": "sensory SAC temperature α"},
                          "Sensory temperature over training")


def intrinsic(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """AMIM, NFP and FRM (episode means) over training, per DMC task (appendix E.4)."""
    return _over_training(frame, out, "intrinsic", {"r_amim": "AMIM reward", "r_nfp": "NFP reward",
                                                    "r_frm": "FRM reward"}, "Intrinsic rewards over training")


INVERSE_MODEL_TERMS = {"inverse_loss": "inverse-model loss", "motor_action_var": "motor-action variance"}
"""SUGARL's train.csv diagnostics: the inverse model's loss, and the batch's motor-action variance,
which is the loss of predicting the batch mean (baselines/sugarl.py)."""


def inverse_model(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """SUGARL's inverse-model loss beside the motor actions' variance over training, per task, one
    line per (label, term): a loss below the variance is an inverse model that learns more than the
    batch mean (docs/baselines.md, SUGARL)."""
    long = pd.concat([frame.assign(label=frame["label"] + ": " + name, value=frame[col])
                      for col, name in INVERSE_MODEL_TERMS.items()], ignore_index=True)
    tasks = ordered_tasks(long)
    fig, axes = _panels(len(tasks))
    for ax, task in zip(axes[0], tasks):
        draw_curves(ax, long[long["task"] == task], "value", title=task_title(task))
    axes[0][0].set_ylabel("squared error per action dimension")
    figure_legend(fig, axes)
    suptitle(fig, f"SUGARL's inverse model against predicting the mean (ours, {profile_note(frame)}; train.csv): {BAND}")
    return save(fig, out, str(frame["experiment"].iloc[0]))


def comparison(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """The harness's own comparisons (precision, camera_variants, fixed_camera): return vs env steps per task, one
    line per (method, variant), and <name>.md / .csv with each label's final return per task
    (mean ± std over seeds, and every seed's)."""
    name = str(frame["experiment"].iloc[0])
    tasks = ordered_tasks(frame)
    colours = label_colours(frame)
    fig, axes = _panels(len(tasks))
    for ax, task in zip(axes[0], tasks):
        draw_curves(ax, frame[frame["task"] == task], "return", colours=colours, title=task_title(task))
    axes[0][0].set_ylabel("episode return")
    figure_legend(fig, axes)
    suptitle(fig, f"{name} (ours, {profile_note(frame)}): {BAND}")
    paths = save(fig, out, name)
    finals = final_rows(frame)
    rows = []
    last = finals.groupby("task")["step"].max()  # each task's budget: tasks may have different ones
    for (label, task), part in finals.groupby(["label", "task"], sort=False):
        mean, std, n = mean_std(part["return"])
        # A seed that stopped short of its task's other runs (an unfinished run) says where it stopped.
        rows.append({"label": label, "task": task, "final_mean": mean, "final_std": std, "seeds": n,
                     "final_step": int(part["step"].max()),
                     "per_seed": " ".join(f"{int(s)}:{r:.1f}" + ("" if t == last[task] else f"@{int(t):,}")
                                          for s, r, t in zip(part["seed"], part["return"], part["step"]))})
    tidy = pd.DataFrame(rows)
    shown = pd.DataFrame({"method": tidy["label"], "task": tidy["task"].map(task_title),
                          "final return": [fmt(m, s) for m, s in zip(tidy["final_mean"], tidy["final_std"])],
                          "seeds": tidy["seeds"], "per seed": tidy["per_seed"]})
    tables = write_table(shown, tidy, out, name, f"{name}: final return ({profile_note(frame)}; mean ± std over seeds)")
    if not opts.quiet:
        print(tables[0].read_text())
    return paths + tables
