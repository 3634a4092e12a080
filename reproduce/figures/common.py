"""What every figure and table module shares: task titles, final performance per run, the
paper's reference numbers, colours, and saving PNG + PDF. Reads only CSVs (no torch)."""
from __future__ import annotations

import os
import textwrap
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import EngFormatter  # noqa: E402

from reproduce.experiments import DMC_TASKS, JACO_TASKS  # noqa: E402
from reproduce.registry import METHODS  # noqa: E402

PAPER_TABLES = Path(__file__).resolve().parents[2] / "results" / "paper_tables.csv"
"""The paper's appendix Tables 1 and 2 (columns table, method, task, mean, std)."""
RUN_KEYS = ["method", "variant", "task", "seed", "profile"]
"""The columns naming one run in a results CSV."""
STEPS = EngFormatter(sep="")
"""Tick formatter for env steps: 100k, 1M."""
BAND = "line: mean over seeds; shaded: min-max over seeds"
ERRORBARS = "bars: mean over seeds; error bars: ±1 std over seeds (sample std)"


class PlotError(ValueError):
    """A figure that cannot be drawn: an unknown experiment, or a missing optional dependency."""


@dataclass(frozen=True)
class Options:
    """Settings shared by every drawer."""

    reps: int = 2000
    """Bootstrap replications for the rliable confidence intervals."""
    seed: int = 0
    """np.random seed set before every bootstrap estimate."""
    paper_tables: Path = PAPER_TABLES
    quiet: bool = False
    """Do not print tables to stdout."""


def task_title(task: str) -> str:
    """'cheetah_run' -> 'Cheetah Run', 'jaco_reach_top_left' -> 'Jaco Top Left', 'jaco_arm' -> 'Jaco Arm'."""
    return task.replace("_reach", "").replace("_", " ").title()


def ordered_tasks(frame: pd.DataFrame, suite: tuple[str, ...] = DMC_TASKS + JACO_TASKS) -> list[str]:
    """Tasks present in `frame`, in the paper's order (registry order), others after."""
    present = list(dict.fromkeys(frame["task"]))
    return [t for t in suite if t in present] + [t for t in present if t not in suite]


def method_colour(method: str, fallback: str = "0.3") -> str:
    """The registry colour of `method`."""
    return METHODS[method].colour if method in METHODS else fallback


def label_colours(frame: pd.DataFrame) -> dict[str, str]:
    """Colour per label: a method's own colour for its default variant, tab10 for variants, skipping
    the colours of the methods in `frame` (tab10's red is MOSER's: w/o NFP drew in MOSER's red)."""
    taken = {matplotlib.colors.to_hex(method_colour(m)) for m in frame["method"].unique()}
    free = [c for c in plt.get_cmap("tab10").colors[1:] if matplotlib.colors.to_hex(c) not in taken]
    colours, cycle = {}, iter(free * 3)
    for (method, variant, label), _ in frame.groupby(["method", "variant", "label"], sort=False):
        if label not in colours:
            colours[label] = method_colour(method) if not variant else matplotlib.colors.to_hex(next(cycle))
    return colours


def canonical_order(frame: pd.DataFrame) -> pd.DataFrame:
    """`frame` stably sorted by the registry's method order, so every legend and table agrees."""
    rank = {name: i for i, name in enumerate(METHODS)}
    return frame.sort_values("method", key=lambda col: col.map(lambda m: rank.get(m, len(rank))),
                             kind="stable").reset_index(drop=True)


def final_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """The last evaluation of each run (its largest step), in `frame`'s order: final performance."""
    idx = frame.groupby(RUN_KEYS, dropna=False)["step"].idxmax()
    return frame.loc[sorted(idx.values)].reset_index(drop=True)


def mean_std(values) -> tuple[float, float, int]:
    """(mean, sample std with ddof=1, n) of finite values; std is NaN for n < 2."""
    arr = np.asarray([v for v in values if np.isfinite(v)], dtype=float)
    if arr.size == 0:
        return float("nan"), float("nan"), 0
    return float(arr.mean()), float(arr.std(ddof=1)) if arr.size > 1 else float("nan"), int(arr.size)


def fmt(mean: float, std: float = float("nan"), exact: bool = False) -> str:
    """'537 ± 64': no decimals from 100 up, one below (`exact`: as given, for the paper's
    numbers); '–' when there is no value; the mean alone when there is no std (one seed)."""
    if not np.isfinite(mean):
        return "–"
    if exact:
        one = "{:g}".format
    else:
        one = "{:.0f}".format if abs(mean) >= 100 else "{:.1f}".format
    return one(mean) if not np.isfinite(std) else f"{one(mean)} ± {one(std)}"


def paper_numbers(table: str, path: Path = PAPER_TABLES) -> pd.DataFrame:
    """Rows of the paper's `table` ('table1' or 'table2'); empty when the file is absent."""
    if not Path(path).exists():
        return pd.DataFrame(columns=["table", "method", "task", "mean", "std"])
    ref = pd.read_csv(path)
    return ref[ref["table"] == table].reset_index(drop=True)


def profile_note(frame: pd.DataFrame) -> str:
    """'profile smoke, final steps 2k-3k' for captions: how far from the paper's budget."""
    profiles = ", ".join(sorted(set(map(str, frame["profile"]))))
    last = final_rows(frame)["step"]
    span = STEPS(last.min()) if last.min() == last.max() else f"{STEPS(last.min())}-{STEPS(last.max())}"
    return f"profile {profiles}, final steps {span}"


def empty_panel(ax, text: str) -> None:
    """Mark a panel that has nothing to draw."""
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def figure_legend(fig, axes, ncol: int = 4) -> None:
    """One legend below the panels with every distinct label of `axes`."""
    handles = {}
    for ax in np.ravel(axes):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    if not handles:
        return
    renderer = fig.canvas.get_renderer()
    for columns in range(min(ncol, len(handles)), 0, -1):  # as many columns as fit the figure's width
        legend = fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=columns,
                            fontsize=8, frameon=False)
        if columns == 1 or legend.get_window_extent(renderer).width <= 0.98 * fig.bbox.width:
            return
        legend.remove()


def suptitle(fig, text: str, size: float = 10) -> None:
    """The figure's title, wrapped to the figure's width."""
    width = max(40, int(fig.get_figwidth() * 110 / size))  # about 11 characters per inch at size 10
    fig.suptitle("\n".join(textwrap.wrap(text, width)), fontsize=size)


def stable_metadata(path: Path) -> dict | None:
    """savefig metadata that keeps an unchanged figure byte-identical: no creation date in a PDF."""
    return {"CreationDate": None} if Path(path).suffix == ".pdf" else None


def save(fig, out: Path, name: str, formats: tuple[str, ...] = ("png", "pdf")) -> list[Path]:
    """Write `fig` to <out>/<name>.png and .pdf (or the given `formats`), close it, and return the paths.

    The figure legend (figure_legend) gets a strip of its own below the panels: the figure grows by
    the legend's height, so a long legend never squashes the panels (a one-task Fig. 3 with six methods).
    """
    out.mkdir(parents=True, exist_ok=True)
    bottom = 0.0
    if fig.legends:
        renderer = fig.canvas.get_renderer()
        legend_in = max(leg.get_window_extent(renderer).height for leg in fig.legends) / fig.dpi + 0.1
        fig.set_figheight(fig.get_figheight() + legend_in)
        bottom = legend_in / fig.get_figheight()
    fig.tight_layout(rect=(0, bottom, 1, 1))
    paths = [out / f"{name}.{fmt}" for fmt in formats]
    for path in paths:
        if path.suffix == ".png":
            fig.savefig(path, dpi=110)
        else:  # vector formats at matplotlib's own dpi, as before `formats` existed
            fig.savefig(path, metadata=stable_metadata(path))
    plt.close(fig)
    return paths


def markdown(frame: pd.DataFrame) -> str:
    """A GitHub Markdown table of `frame` (every cell as str)."""
    cols = [str(c) for c in frame.columns]
    rows = [[str(v) for v in row] for row in frame.itertuples(index=False)]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_table(display: pd.DataFrame, tidy: pd.DataFrame, out: Path, name: str, caption: str) -> list[Path]:
    """<name>.md (caption + Markdown of `display`) and <name>.csv (`tidy`), written to `out`."""
    from reproduce.results.collect import write_csv_atomic

    out.mkdir(parents=True, exist_ok=True)
    md, csv = out / f"{name}.md", out / f"{name}.csv"
    md.write_text(f"{caption}\n\n{markdown(display)}")
    write_csv_atomic(tidy, csv)
    return [md, csv]
