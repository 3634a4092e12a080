"""Bar charts of final performance: Fig. 5a (ablations), Fig. 5b (sensory-action frequency) and
Fig. 7 (Quadruped Run camera settings). One helper, `grouped_bars`, draws them all (and Fig. 6's
final camera parameters): mean over seeds with ±1 std error bars."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.colors import to_hex

from reproduce.experiments import DMC_TASKS
from reproduce.figures.common import (ERRORBARS, STEPS, Options, empty_panel, figure_legend, final_rows,
                                      label_colours, mean_std, ordered_tasks, paper_numbers, plt, profile_note,
                                      save, suptitle, task_title)
from reproduce.registry import ABLATIONS, METHODS, SENSOR_FREQUENCIES


@dataclass
class Series:
    """One bar per category: mean and std over seeds, n seeds, and optional paper values."""

    label: str
    colour: str
    means: list[float]
    stds: list[float]
    ns: list[int]
    paper: list[float] = field(default_factory=list)


def series_of(values: dict, categories: list, label: str, colour: str, paper=None) -> Series:
    """A Series from {category: per-seed values}; categories without values give no bar."""
    stats = [mean_std(values.get(c, [])) for c in categories]
    return Series(label, colour, [s[0] for s in stats], [s[1] for s in stats], [s[2] for s in stats],
                  list(paper) if paper is not None else [])


def grouped_bars(ax, categories: list[str], series: list[Series], *, title: str | None = None,
                 ylabel: str = "final episode return", paper_label: str = "paper") -> None:
    """Draw one group of bars per category, one bar per series, ±1 std error bars; the paper's
    values (where a series has them) as black diamonds on the same bars."""
    if title:
        ax.set_title(title, fontsize=10)
    if not series or all(not np.isfinite(m) for s in series for m in s.means):
        empty_panel(ax, "no runs")
        return
    width = 0.8 / len(series)
    x = np.arange(len(categories))
    for i, s in enumerate(series):
        pos = x - 0.4 + width * (i + 0.5)
        n = sorted({k for k in s.ns if k})
        n_text = "not run yet" if not n else "n=" + (f"{n[0]}-{n[-1]}" if len(n) > 1 else str(n[0]))
        ax.bar(pos, s.means, width * 0.9, yerr=[0 if not np.isfinite(e) else e for e in s.stds],
               color=s.colour, capsize=2, error_kw={"lw": 0.8}, label=f"{s.label} ({n_text})")
        if s.paper:
            ax.plot(pos, s.paper, "kD", ms=4, ls="none")
    if any(s.paper for s in series):
        ax.plot([], [], "kD", ms=4, ls="none", label=paper_label)
    ax.set_xticks(x, categories, rotation=20 if len(categories) > 4 else 0, fontsize=8)
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)


def _bar_figure(series: list[Series], categories: list[str], note: str, name: str, out: Path,
                title: str) -> list[Path]:
    fig, ax = plt.subplots(figsize=(max(6.0, 1.6 * len(categories) + 2), 4.2))
    grouped_bars(ax, [task_title(c) for c in categories], series, paper_label="paper (appendix Table 2)")
    figure_legend(fig, [ax], ncol=6)
    suptitle(fig, f"{title} (ours, {note}): {ERRORBARS}")
    return save(fig, out, name)


def fig5a(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """Fig. 5a: final return per DMC task of MOSER and its four ablations, the paper's Table 2
    values as diamonds."""
    final = final_rows(frame)
    tasks = ordered_tasks(final, DMC_TASKS)
    order = ["", *(f"-{a}" for a in ABLATIONS)]
    variants = [v for v in order if v in set(final["variant"])] + sorted(set(final["variant"]) - set(order))
    colours, paper = label_colours(final), paper_numbers("table2", opts.paper_tables)
    series = []
    for v in variants:
        part = final[final["variant"] == v]
        label = part["label"].iloc[0]
        ref = {r.task: r.mean for r in paper[paper["method"] == label].itertuples()}
        values = {t: list(g["return"]) for t, g in part.groupby("task")}
        series.append(series_of(values, tasks, label, colours[label], [ref.get(t, np.nan) for t in tasks]))
    return _bar_figure(series, tasks, profile_note(frame), "fig5a", out, "Fig. 5a, ablations")


def fig5b(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """Fig. 5b: final return per DMC task for each sensory-action frequency k."""
    final = final_rows(frame)
    tasks = ordered_tasks(final, DMC_TASKS)
    ks = sorted(set(final["variant"]), key=lambda v: int(v[2:]) if v[:2] == "k=" and v[2:].isdigit() else 10**9)
    lo, hi = min(SENSOR_FREQUENCIES), max(SENSOR_FREQUENCIES)
    series = []
    for i, v in enumerate(ks):
        part = final[final["variant"] == v]
        values = {t: list(g["return"]) for t, g in part.groupby("task")}
        k = int(v[2:]) if v[:2] == "k=" and v[2:].isdigit() else hi
        shade = plt.get_cmap("viridis")(0.1 + 0.8 * (k - lo) / (hi - lo))  # the same colour for k in every figure
        series.append(series_of(values, tasks, part["label"].iloc[0], to_hex(shade)))
    return _bar_figure(series, tasks, profile_note(frame), "fig5b", out,
                       "Fig. 5b, sensory action every k motor actions")


FIG7_FAMILIES = {
    "DreamerV2": [("dreamerv2", ""), ("dreamerv2", "moser-camera"), ("mb_multiview", "")],
    "DrQ": [("drq", ""), ("drq", "moser-camera"), ("mf_multiview", "")],
}
FIG7_SETTINGS = ("default camera", "MOSER camera", "two cameras")
FIG7_SETTING_COLOURS = ("#7f7f7f", "#d62728", "#2ca02c")
PAPER_CHECKPOINTS = (100_000, 250_000, 500_000)


def checkpoints(frame: pd.DataFrame) -> list[int]:
    """Fig. 7's steps: 100K/250K/500K when every run reached 500K; else 20%, 50% and 100% of the
    shortest run's last step, each snapped to the nearest evaluation step in the data."""
    last = int(frame.groupby(["method", "variant", "seed"])["step"].max().min())
    if last >= PAPER_CHECKPOINTS[-1]:
        return list(PAPER_CHECKPOINTS)
    steps = np.array(sorted(set(frame["step"])))
    return list(dict.fromkeys(int(steps[np.abs(steps - f * last).argmin()]) for f in (0.2, 0.5, 1.0)))


def value_at(run: pd.DataFrame, step: int) -> float:
    """A run's return at its last evaluation at or before `step` (NaN if none)."""
    before = run[run["step"] <= step]
    return float(before.loc[before["step"].idxmax(), "return"]) if len(before) else float("nan")


def fig7(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """Fig. 7: Quadruped Run returns of DreamerV2 and DrQ at three budgets with the default
    camera, MOSER's camera and two cameras (MB-/MF-multiview)."""
    frame = frame[frame["task"] == "quadruped_run"]
    wanted = {pair for pairs in FIG7_FAMILIES.values() for pair in pairs}
    keep = frame[[(m, v) in wanted for m, v in zip(frame["method"], frame["variant"])]]
    fig, axes = plt.subplots(1, len(FIG7_FAMILIES), figsize=(11, 4.2), squeeze=False)
    steps = checkpoints(keep) if len(keep) else []
    for ax, (family, pairs) in zip(axes[0], FIG7_FAMILIES.items()):
        series = []
        for setting, colour, (method, variant) in zip(FIG7_SETTINGS, FIG7_SETTING_COLOURS, pairs):
            runs = keep[(keep["method"] == method) & (keep["variant"] == variant)]
            values = {s: [value_at(r, s) for _, r in runs.groupby("seed")] for s in steps}
            series.append(series_of(values, steps, f"{setting} ({METHODS[method].label})", colour))
        grouped_bars(ax, [STEPS(s) for s in steps], series, title=family, ylabel="episode return")
        ax.set_xlabel("environment steps")
    figure_legend(fig, axes, ncol=2)  # below the panels, off the bars: a column per family
    note = profile_note(keep) if len(keep) else "no runs"
    suptitle(fig, f"Fig. 7, Quadruped Run (ours, {note}): {ERRORBARS}")
    return save(fig, out, "fig7")
