"""Fig. 4: rliable aggregates (IQM, mean, median, optimality gap) on the four Jaco reach tasks,
with 95% stratified-bootstrap confidence intervals over seeds.

Scores: the final evaluation of each run (its mean return over evaluation episodes, so the
bootstrap resamples seeds, never episodes), divided by the task's maximum return
(harness.envs.tasks return_normaliser: 1000 DMC, 250 Jaco). `np.random` is seeded before every
estimate (rliable's StratifiedBootstrap draws from the global generator), so the figure and its
numbers regenerate identically.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from harness.envs.tasks import TASKS
from reproduce.experiments import JACO_TASKS
from reproduce.figures.common import (Options, PlotError, empty_panel, final_rows, label_colours, plt, profile_note, save, suptitle,
                                      write_table)

METRICS = ("Median", "IQM", "Mean", "Optimality Gap")
MIN_SPAN = 0.1
"""The narrowest normalised-score axis a Fig. 4 panel gets (scores lie in [0, 1])."""


def score_matrices(frame: pd.DataFrame, tasks: tuple[str, ...] = JACO_TASKS) -> tuple[dict, list[str]]:
    """{label: normalised final scores [seeds x tasks]} and notes on what was left out.

    A method is kept with the seeds that have a final evaluation on every task; a method lacking
    a task entirely is left out (the stratified bootstrap needs the same tasks for all)."""
    final = final_rows(frame[frame["task"].isin(tasks)])
    scores, notes = {}, []
    for label, part in final.groupby("label", sort=False):
        table = part.pivot_table(index="seed", columns="task", values="return", aggfunc="mean")
        missing = [t for t in tasks if t not in table.columns]
        if missing:
            notes.append(f"{label}: no runs on {', '.join(missing)}")
            continue
        complete = table[list(tasks)].dropna()
        if len(complete) < len(table):
            notes.append(f"{label}: {len(table) - len(complete)} seed(s) without every task left out")
        if len(complete):
            scores[label] = complete.to_numpy() / np.array([TASKS[t].return_normaliser for t in tasks])
    return scores, notes


def _rliable():
    """rliable's library and metrics modules; PlotError naming the extra when it is missing."""
    try:
        from rliable import library, metrics
    except ImportError as err:
        raise PlotError(f"Fig. 4 needs rliable ({err}); install it with: pip install -e '.[plots]'") from None
    return library, metrics


def interval_estimates(scores: dict, reps: int = 2000, seed: int = 0) -> pd.DataFrame:
    """Point estimates and 95% stratified-bootstrap CIs: rows (label, metric, point, low, high)."""
    rly, metrics = _rliable()

    def aggregate(x: np.ndarray) -> np.ndarray:  # in METRICS order
        return np.array([metrics.aggregate_median(x), metrics.aggregate_iqm(x), metrics.aggregate_mean(x),
                         metrics.aggregate_optimality_gap(x)])

    rows = []
    for label, matrix in scores.items():
        np.random.seed(seed)  # StratifiedBootstrap.update_indices uses the global np.random
        with warnings.catch_warnings():  # arch's notice that random_state will become `generator`
            warnings.simplefilter("ignore", FutureWarning)
            point, interval = rly.get_interval_estimates({label: matrix}, aggregate, reps=reps,
                                                         random_state=np.random.RandomState(seed))
        for i, metric in enumerate(METRICS):
            rows.append({"label": label, "metric": metric, "point": float(point[label][i]),
                         "ci_low": float(interval[label][0, i]), "ci_high": float(interval[label][1, i]),
                         "runs": matrix.shape[0], "tasks": matrix.shape[1], "reps": reps})
    return pd.DataFrame(rows, columns=["label", "metric", "point", "ci_low", "ci_high", "runs", "tasks", "reps"])


def score_limits(low, high, min_span: float = MIN_SPAN) -> tuple[float, float]:
    """x-limits of a normalised-score panel: the CIs' range widened to at least `min_span` about its
    centre, kept inside [0, 1] when the data are, plus a 5% margin each side. Equal scores (a zero-width
    CI) would otherwise autoscale to a range of 1e-14 around them, and bars would touch the frame."""
    lo, hi = float(np.nanmin(low)), float(np.nanmax(high))
    span = max(hi - lo, min_span)
    a = (lo + hi - span) / 2
    if lo >= 0 and a < 0:
        a = 0.0
    elif hi <= 1 and a + span > 1:
        a = 1.0 - span
    return a - 0.05 * span, a + 1.05 * span


def fig4(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """Fig. 4: one panel per metric, one horizontal 95% CI bar per method with its point estimate;
    the numbers also go to fig4.md and fig4.csv."""
    scores, notes = score_matrices(frame)
    est = interval_estimates(scores, opts.reps, opts.seed)
    colours = label_colours(frame)
    labels = list(scores)
    fig, axes = plt.subplots(1, len(METRICS), figsize=(3.2 * len(METRICS), 0.45 * max(len(labels), 2) + 1.6))
    for ax, metric in zip(axes, METRICS):
        if not labels:
            empty_panel(ax, "no method has runs\non all four Jaco tasks")
            continue
        rows = est[est["metric"] == metric].set_index("label")
        for y, label in enumerate(labels):
            r = rows.loc[label]
            ax.barh(y, r["ci_high"] - r["ci_low"], left=r["ci_low"], height=0.6, color=colours[label], alpha=0.75)
            ax.plot([r["point"]] * 2, [y - 0.3, y + 0.3], color="k", lw=1.5)
        ax.set_xlim(*score_limits(rows["ci_low"], rows["ci_high"]))
        ax.set_yticks(range(len(labels)), labels if ax is axes[0] else [""] * len(labels))
        ax.set_title(metric + (" (lower is better)" if metric == "Optimality Gap" else ""), fontsize=10)
        ax.set_xlabel("normalised score")
        ax.grid(axis="x", alpha=0.3)
        ax.invert_yaxis()  # the first method on top
    runs = ", ".join(f"{lab} n={m.shape[0]}" for lab, m in scores.items())
    suptitle(fig, f"Fig. 4, Jaco reach (ours, {profile_note(frame)}): 95% stratified-bootstrap CIs over seeds "
             f"({opts.reps} reps); black: point estimate; {runs}" + (f"; {'; '.join(notes)}" if notes else ""), size=9)
    paths = save(fig, out, "fig4")
    display = est.assign(value=[f"{p:.3f} [{lo:.3f}, {hi:.3f}]" for p, lo, hi in
                                zip(est["point"], est["ci_low"], est["ci_high"])])
    display = display.pivot(index="label", columns="metric", values="value").reindex(index=labels, columns=list(METRICS))
    maxima = "/".join(sorted({f"{TASKS[t].return_normaliser:g}" for t in JACO_TASKS}))
    caption = (f"Fig. 4 aggregates (ours): normalised final score (return / {maxima}), point [95% CI], "
               f"{opts.reps} bootstrap reps, np.random seed {opts.seed}.")
    return paths + write_table(display.reset_index().rename(columns={"label": "method"}), est, out, "fig4", caption)
