"""The rule `reproduce claims` applies to runs: reading the run directories, the per-task and
aggregate verdicts on their seeds (the statistics: verdicts.py), and the power behind an undecided
one. The claims themselves, and the command, are claims.py. Imports neither torch nor dm_control.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from harness.rundir import RunDir, scan
from reproduce.analyses import verdicts as V

HOLDS, FAILS, UNSURE, NOT_RUN = "holds", "does not hold", "not enough evidence", "not run"
SHORT = "not enough seeds"
CODES = {V.HOLDS_C: HOLDS, V.FAILS_C: FAILS, V.UNSURE_C: UNSURE}


def short(seeds: int) -> str:
    """The verdict below the rule's seed count: 'not enough seeds (needs N a side)'."""
    return f"{SHORT} (needs {seeds} a side)"


def decided(verdict: str) -> bool:
    """Whether a verdict settles its claim (holds or does not hold)."""
    return verdict in (HOLDS, FAILS)


@dataclass(frozen=True)
class Arm:
    """One side of a comparison: a method and its variant label ('' = default)."""

    method: str
    variant: str = ""

    @property
    def name(self) -> str:
        """'moser', 'moser (-amim)': how the table names it."""
        return self.method + (f" ({self.variant})" if self.variant else "")


@dataclass(frozen=True)
class Need:
    """What an undecided comparison asks for: `seeds` finished seeds of every arm on every task
    (None: more than the power analysis can reach), and why that many."""

    arms: tuple[Arm, ...]
    tasks: tuple[str, ...]
    seeds: int | None
    why: str


@dataclass
class Verdict:
    """One claim's verdict, the numbers behind it and what would settle it."""

    verdict: str
    ours: str
    run_dirs: frozenset[str] = frozenset()
    """The finished runs the verdict read."""
    power: str = ""
    """Per undecided task: the seeds that would find the paper's difference, and what the seeds find now."""
    needs: tuple[Need, ...] = ()


# ----------------------------------------------------------------------------- reading runs
RUN_GLOB = "*/*/{profile}/*/seed*/eval.csv"
"""Where load_runs looks under the root: <method>/<task>/<profile>/<variant>/seed<k>/eval.csv."""


def load_runs(root: str | Path, profile: str = "small") -> pd.DataFrame:
    """Every evaluation row of every run under `root` (the run-directory layout) at `profile`, with
    method, task, variant, seed, done and the learning-math version(s) it trained under."""
    frames = []
    for run in scan(root, profile, holding=RunDir.EVAL):  # RUN_GLOB's directories, read through harness.rundir
        path, key = run / RunDir.EVAL, run.layout()
        frame = run.rows(RunDir.EVAL, numbers=())  # RunFileError, a ValueError naming the file, where unreadable
        if frame is None:
            raise ValueError(f"{path} cannot be read (it is empty); fix or remove that run")
        if frame.empty:
            continue
        if "return" not in frame or "step" not in frame:
            raise ValueError(f"{path} has no step/return columns; it is not a run's eval.csv")
        env = run.environment() or {}
        versions = env.get("learning_math_history") or [env.get("learning_math", 1)]
        frame = frame.assign(method=key.method, task=key.task, variant=key.variant, seed=key.seed, done=run.is_done(),
                             math=",".join(str(v) for v in versions), run_dir=str(run))
        frames.append(frame)
    columns = ["method", "task", "variant", "seed", "step", "return", "final_camera_d", "final_camera_el", "done",
               "math", "run_dir"]
    if not frames:
        return pd.DataFrame(columns=columns)
    out = pd.concat(frames, ignore_index=True)
    for col in ("final_camera_d", "final_camera_el"):
        if col not in out:
            out[col] = np.nan
    return out[columns]


def no_finished_run(frame: pd.DataFrame, root: str | Path, profile: str) -> str | None:
    """Why `frame` (load_runs of `root` at `profile`) can judge nothing, in one line naming the folder
    and the glob it was read with; None when it holds a finished run (DONE beside its eval.csv)."""
    if len(frame) and frame["done"].any():
        return None
    where = f"{root}/{RUN_GLOB.format(profile=profile)}"
    if not Path(root).is_dir():
        return f"{root} is not a folder (looked for {where} with a DONE beside it)"
    found = frame["run_dir"].nunique() if len(frame) else 0
    return (f"no finished run under {root}/: looked for {where} with a DONE beside it"
            + (f" and found {found} unfinished" if found else ", found none"))


def per_seed(frame: pd.DataFrame, arm: Arm, task: str) -> pd.DataFrame:
    """One row per finished seed of `arm` on `task`: final and mean return, final camera, versions."""
    part = frame[(frame["method"] == arm.method) & (frame["variant"] == arm.variant) & (frame["task"] == task)
                 & frame["done"]]
    if part.empty:
        return pd.DataFrame(columns=["seed", "final", "mean", "d", "el", "math"])
    part = part.sort_values("step")
    return part.groupby("seed").agg(final=("return", "last"), mean=("return", "mean"), d=("final_camera_d", "last"),
                                    el=("final_camera_el", "last"), math=("math", "last")).reset_index()


# ----------------------------------------------------------------------------- per-task rule
def _ci(ci) -> str:
    """'+125 [-799, +1048]'; the interval is 'n/a' with one seed on a side."""
    point, low, high = (float(v) for v in ci)
    return f"{point:+.0f} " + (f"[{low:+.0f}, {high:+.0f}]" if np.isfinite(low) else "[n/a]")


def task_verdict(a: pd.DataFrame, b: pd.DataFrame, mode: str = "better") -> tuple[str, str]:
    """The per-task rule (RULE; verdicts.better_codes / near_codes) for 'a better than b' or 'a near
    b' from their per_seed() rows; returns (verdict, numbers)."""
    if a.empty or b.empty:
        return NOT_RUN, ""
    fa, fb, ma, mb = (s[c].to_numpy(float) for s, c in ((a, "final"), (b, "final"), (a, "mean"), (b, "mean")))
    text = (f"{fa.mean():.0f} vs {fb.mean():.0f} (diff {_ci(V.welch(fa, fb))}; mean over evals diff "
            f"{_ci(V.welch(ma, mb))}; n={len(fa)}/{len(fb)})")
    code = int((V.better_codes if mode == "better" else V.near_codes)(fa, fb, ma, mb))
    return (short(V.MIN_SEEDS) if code == V.SHORT_C else CODES[code]), text


def combine(verdicts: list[str]) -> str:
    """Several tasks' verdicts into one claim's: every task holds / any fails / all not run; where
    the rest are short of seeds (or not run), 'not enough seeds' with the most any part needs."""
    if not verdicts or all(v == NOT_RUN for v in verdicts):
        return NOT_RUN
    if FAILS in verdicts:
        return FAILS
    if all(v == HOLDS for v in verdicts):
        return HOLDS
    shorts = [v for v in verdicts if v.startswith(SHORT)]
    if shorts and all(v.startswith(SHORT) or v in (HOLDS, NOT_RUN) for v in verdicts):
        return max(shorts, key=lambda v: int(v.split("needs ")[1].split()[0]) if "needs " in v else 0)
    return UNSURE


# ----------------------------------------------------------------------------- power
PAPER_LABELS = {"moser": "MOSER", "sugarl": "SUGARL", "mb_free": "MB-free", "mf_joint": "MF-joint",
                "mb_multiview": "MB-multiview", "mf_multiview": "MF-multiview"}
ABLATION_LABELS = {"vwm": "w/o VWM", "amim": "w/o AMIM", "nfp": "w/o NFP", "frm": "w/o FRM"}


def _label(arm: Arm) -> str | None:
    """The arm's row label in the paper's appendix tables (None: not in them)."""
    if not arm.variant:
        return PAPER_LABELS.get(arm.method)
    if arm.method == "moser" and arm.variant.startswith("-"):
        return ABLATION_LABELS.get(arm.variant[1:])
    return None


def paper_pair(a: Arm, b: Arm, task: str) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """((mean, std) of a, (mean, std) of b) on `task` from one appendix table (results/paper_tables.csv:
    Table 1 first, then Table 2), or None where the paper has no row for both."""
    from reproduce.figures.common import PAPER_TABLES

    la, lb = _label(a), _label(b)
    if la is None or lb is None:
        return None
    ref = pd.read_csv(PAPER_TABLES)
    for table in ("table1", "table2"):
        rows = ref[(ref["table"] == table) & (ref["task"] == task)].set_index("method")
        if la in rows.index and lb in rows.index:
            return tuple((float(rows.at[lab, "mean"]), float(rows.at[lab, "std"])) for lab in (la, lb))
    return None


def power_note(arm_a: Arm, arm_b: Arm, a: pd.DataFrame, b: pd.DataFrame, task: str,
               mode: str = "better") -> tuple[str, int | None]:
    """(text, seeds a side to aim for) for an undecided comparison of a and b on `task`: the seeds at
    which the rule reaches the verdict the paper's own difference implies, with power POWER at the
    observed spread (a side with fewer than 2 seeds takes the paper's sd, else the other side's), and
    the smallest difference (for 'near': margin) the current seeds find. Without a paper number the
    aim is the rule's minimum (one seed more where it has that); None: more than 1000 a side."""
    have = min(len(a), len(b))
    aim_ = aim(have, V.MIN_SEEDS)
    paper = paper_pair(arm_a, arm_b, task)
    ours = [float(s["final"].std(ddof=1)) if len(s) >= 2 else None for s in (a, b)]
    spread = []
    for i, sd in enumerate(ours):
        if sd is not None:
            spread.append((sd, "ours"))
        elif paper:
            spread.append((paper[i][1], "paper"))
        elif ours[1 - i] is not None:
            spread.append((ours[1 - i], "the other side's"))
    head = f"{arm_a.name} vs {arm_b.name} on {task} (n={len(a)}/{len(b)}): "
    if len(spread) < 2 or not all(sd > 0 for sd, _ in spread):
        return head + "no spread to plan from yet" + ("" if paper else "; paper: no number"), aim_
    (sa, wa), (sb, wb) = spread
    parts = [f"sd {sa:.0f}/{sb:.0f} ({wa}/{wb})"]
    if paper:
        delta = paper[0][0] - paper[1][0]
        n = V.seeds_needed(delta, sa, sb, mode)
        goal = "" if mode == "better" else (f" to show it within +-{V.NEAR:.0f}" if abs(delta) < V.NEAR
                                            else f" to show it beyond +-{V.NEAR:.0f}")
        parts.append(f"paper {delta:+.0f} ({paper[0][0]:.0f} vs {paper[1][0]:.0f}) needs "
                     + (f"{n} seeds a side" if n else "more than 1000 seeds a side") + goal)
        aim_ = max(n, aim_) if n else None
    else:
        parts.append("paper: no number")
    if have >= V.MIN_SEEDS:
        found = V.detectable(sa, sb, len(a), len(b), mode)
        parts.append("now finds " + (f"+-{found:.0f}" if mode == "better" else f"a margin of +-{found:.0f}"))
    else:
        parts.append(f"now: no verdict below {V.MIN_SEEDS} a side")
    return head + "; ".join(parts), aim_


# ----------------------------------------------------------------------------- aggregate rule
def score_matrix(frame: pd.DataFrame, arm: Arm, tasks) -> pd.DataFrame:
    """(seed x task) final returns / task maximum, finished seeds only."""
    from harness.envs.tasks import TASKS  # no dm_control

    cols = {}
    for task in tasks:
        seeds = per_seed(frame, arm, task)
        if seeds.empty:  # a task without runs: no seed has every task
            return pd.DataFrame(columns=list(tasks))
        cols[task] = seeds.set_index("seed")["final"].astype(float) / TASKS[task].return_normaliser
    return pd.DataFrame(cols)


def improvement(x: np.ndarray, y: np.ndarray, reps: int = V.AGG_REPS,
                seed: int = 0) -> dict[str, tuple[float, float, float]]:
    """rliable's probability of improvement P(X > Y) and IQM(X) - IQM(Y), each with its 95%
    stratified-bootstrap interval (verdicts.aggregate); x and y are (runs x tasks) normalised scores."""
    return {name: tuple(float(v) for v in ci) for name, ci in V.aggregate(x, y, reps, seed).items()}


def aggregate_verdict(frame: pd.DataFrame, a: Arm, b: Arm, tasks) -> tuple[str, str, int]:
    """The aggregate rule (RULE) for 'a better than b' over `tasks`; (verdict, numbers, seeds used:
    the fewer of the two sides' seeds with every task)."""
    x, y = score_matrix(frame, a, tasks).dropna(), score_matrix(frame, b, tasks).dropna()
    if x.empty or y.empty:
        return NOT_RUN, "", 0
    n = min(len(x), len(y))
    if n < 2:
        return short(V.AGG_MIN_SEEDS), f"{len(x)}/{len(y)} seeds with every task: too few for an interval", n
    stats = V.aggregate(x.to_numpy(), y.to_numpy())
    p, iqm = ([float(v) for v in stats[name]] for name in ("P(A>B)", "IQM diff"))
    text = (f"P(A>B) {p[0]:.2f} [{p[1]:.2f}, {p[2]:.2f}]; IQM diff {iqm[0]:+.3f} [{iqm[1]:+.3f}, {iqm[2]:+.3f}]; "
            f"n={len(x)}/{len(y)} seeds with every task")
    code = int(V.aggregate_codes(stats, len(x), len(y)))
    if code == V.SHORT_C:
        rate = V.AGG_NULL_RATE.get(n) if len(tasks) == 4 else None  # measured at 4 tasks
        text += (f"; the stratified bootstrap is anti-conservative at {n} seeds x {len(tasks)} tasks"
                 + (f" ({rate:.1%} false verdicts under the null)" if rate else "") + ", so no verdict")
        return short(V.AGG_MIN_SEEDS), text, n
    return CODES[code], text, n


# ----------------------------------------------------------------------------- coverage
def used_runs(frame: pd.DataFrame, arms, tasks) -> frozenset[str]:
    """The finished run directories of `arms` on `tasks`."""
    part = frame[frame["done"] & frame["task"].isin(tasks)]
    keep = np.zeros(len(part), bool)
    for a in arms:
        keep |= ((part["method"] == a.method) & (part["variant"] == a.variant)).to_numpy()
    return frozenset(part.loc[keep, "run_dir"])


def coverage(frame: pd.DataFrame, run_dirs: frozenset[str]) -> tuple[int, int, int, tuple[int, ...]]:
    """Runs, distinct seeds, distinct tasks and learning-math versions behind a verdict."""
    runs = frame[frame["run_dir"].isin(run_dirs)].drop_duplicates("run_dir")
    versions = tuple(sorted({int(v) for m in runs["math"] for v in str(m).split(",")}))
    return len(runs), runs["seed"].nunique(), runs["task"].nunique(), versions


def aim(have: int, floor: int) -> int:
    """Seeds a side an undecided part asks for: the rule's floor, or one more than it has."""
    return floor if have < floor else have + 1


def fewest_seeds(frame: pd.DataFrame, arms, tasks) -> int:
    """The fewest finished seeds any of `arms` has on any of `tasks`."""
    return min(len(per_seed(frame, a, t)) for a in arms for t in tasks)
