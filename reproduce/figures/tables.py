"""Appendix Tables 1 and 2: our final returns (mean ± std over seeds) beside the paper's.

Final return of a run = its last evaluation (mean over that evaluation's episodes); the cell is
the mean and sample std (ddof=1) over seeds. Table 1's 'Jaco Arm' column is, per seed, the mean
over the four Jaco reach tasks, then mean ± std over seeds (the paper reports one Jaco column).
Each table goes to <name>.md (Markdown, also printed) and <name>.csv (tidy numbers).
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from reproduce.experiments import DMC_TASKS, JACO_TASKS, TABLE1_METHODS
from reproduce.figures.common import (Options, final_rows, fmt, mean_std, paper_numbers, profile_note, task_title,
                                      write_table)
from reproduce.registry import ABLATIONS, METHODS

JACO_ARM = "jaco_arm"


def per_seed_finals(frame: pd.DataFrame, jaco_column: bool = False) -> pd.DataFrame:
    """Final returns with columns label, task, seed, return, step (one row per run); with
    `jaco_column`, the Jaco reach tasks folded into one 'jaco_arm' task (per seed, the mean over
    the four reach tasks; a seed missing one of them is left out of that column)."""
    final = final_rows(frame)[["label", "task", "seed", "return", "step"]]
    if not jaco_column:
        return final
    jaco = final[final["task"].isin(JACO_TASKS)]
    folded = jaco.groupby(["label", "seed"], sort=False).agg(
        {"return": "mean", "step": "max", "task": "nunique"}).reset_index()
    folded = folded[folded.pop("task") == len(JACO_TASKS)]  # a seed counts only with all four reach tasks
    return pd.concat([final[~final["task"].isin(JACO_TASKS)], folded.assign(task=JACO_ARM)], ignore_index=True)


def compare(finals: pd.DataFrame, rows: list[str], tasks: list[str], paper: pd.DataFrame, table: str) -> pd.DataFrame:
    """Tidy comparison: one row per (label, task) with ours (mean, std, seeds, final step) and the paper's."""
    present = list(dict.fromkeys(finals["label"]))
    out = []
    for label in rows + [lab for lab in present if lab not in rows]:
        for task in tasks:
            part = finals[(finals["label"] == label) & (finals["task"] == task)]
            mean, std, n = mean_std(part["return"])
            ref = paper[(paper["method"] == label) & (paper["task"] == task)]
            out.append({"table": table, "method": label, "task": task, "ours_mean": mean, "ours_std": std,
                        "ours_seeds": n, "final_step": int(part["step"].max()) if n else None,
                        "paper_mean": float(ref["mean"].iloc[0]) if len(ref) else float("nan"),
                        "paper_std": float(ref["std"].iloc[0]) if len(ref) else float("nan")})
    return pd.DataFrame(out)


def display(tidy: pd.DataFrame) -> pd.DataFrame:
    """The Markdown layout: a row per method, 'ours' and 'paper' columns per task."""
    rows = []
    for label, part in tidy.groupby("method", sort=False):
        row = {"method": label}
        for r in part.itertuples():
            row[f"{task_title(r.task)} ours"] = fmt(r.ours_mean, r.ours_std)
            row[f"{task_title(r.task)} paper"] = fmt(r.paper_mean, r.paper_std, exact=True)
        rows.append(row)
    return pd.DataFrame(rows)


def _table(frame: pd.DataFrame, out: Path, opts: Options, name: str, title: str, rows: list[str],
           tasks: list[str], jaco_column: bool) -> list[Path]:
    tidy = compare(per_seed_finals(frame, jaco_column), rows, tasks, paper_numbers(name, opts.paper_tables), name)
    shown = display(tidy)
    caption = (f"{title}: final return, ours ({profile_note(frame)}; mean ± std over seeds) beside the paper's "
               f"(4 seeds, 1M steps DMC).")
    paths = write_table(shown, tidy, out, name, caption)
    if not opts.quiet:
        print(paths[0].read_text())
    return paths


def table1(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """Appendix Table 1: every method x (four DMC tasks + Jaco Arm)."""
    frame = frame[frame["variant"] == ""]
    rows = [METHODS[m].label for m in TABLE1_METHODS]
    return _table(frame, out, opts, "table1", "Table 1", rows, [*DMC_TASKS, JACO_ARM], jaco_column=True)


def table2(frame: pd.DataFrame, out: Path, opts: Options = Options()) -> list[Path]:
    """Appendix Table 2: MOSER and its ablations on the four DMC tasks."""
    frame = frame[frame["method"] == "moser"]
    rows = [METHODS["moser"].label] + [text.split(":")[0] for _, text in ABLATIONS.values()]
    return _table(frame, out, opts, "table2", "Table 2", rows, list(DMC_TASKS), jaco_column=False)
