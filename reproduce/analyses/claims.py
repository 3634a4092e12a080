"""`reproduce claims`: the paper's claims, each with the runs that test it and a verdict computed
from their CSVs by one stated rule (RULE below; docs/claims.md).

    reproduce claims                                    # results/evidence, profile small
    reproduce claims --runs runs --profile paper

Runs are read from the run-directory layout <runs>/<method>/<task>/<profile>/<variant>/seed<k>
(eval.csv, env.json, DONE). Writes results/claims.csv and paper_figures/claims.md. Imports neither
torch nor dm_control: the table is drawn from CSVs in seconds.
"""
from __future__ import annotations

import argparse
import json
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from reproduce.experiments import DMC_TASKS, JACO_TASKS, PROFILES

HOLDS, FAILS, UNSURE, NOT_RUN = "holds", "does not hold", "not enough evidence", "not run"
REPS, SEED, NEAR = 2000, 0, 100.0
RULE = (
    "Verdict rule. Only finished runs (DONE) count; per run, 'final' is its last evaluation's mean return and "
    "'mean' its mean over all evaluations. Per task, A vs B: the difference of the seed means with a 95% percentile "
    f"bootstrap CI ({REPS} resamples of each method's seeds, seed {SEED}), for final and mean. 'holds' when both CIs "
    "lie on the claimed side of 0; 'does not hold' when the final CI lies wholly on the other side; otherwise 'not "
    "enough evidence' (also with fewer than 2 seeds a side). 'Nears' means both CIs inside +-100 return. A claim over "
    "several tasks holds when it holds on every task, does not hold when it fails on any, else not enough evidence. "
    "Aggregates: rliable's probability of improvement P(A > B) and the IQM difference on return / task maximum, "
    "stratified-bootstrap 95% CIs over tasks and seeds; 'holds' when the P CI lies above 0.5 and the IQM-difference CI "
    "above 0, 'does not hold' when the P CI lies below 0.5. 'not run': a method or variant the claim needs has no "
    "finished run. With two seeds the intervals are wide: 'not enough evidence' is the expected verdict, never a "
    "rounding of one.")


@dataclass(frozen=True)
class Arm:
    """One side of a comparison: a method and its variant label ('' = default)."""

    method: str
    variant: str = ""

    @property
    def name(self) -> str:
        return self.method + (f" ({self.variant})" if self.variant else "")


@dataclass
class Verdict:
    verdict: str
    ours: str
    run_dirs: frozenset[str] = frozenset()
    """The finished runs the verdict read."""


@dataclass(frozen=True)
class Claim:
    id: str
    text: str
    source: str
    kind: str
    paper: str
    command: str
    judge: Callable[[pd.DataFrame], Verdict]


# ----------------------------------------------------------------------------- reading runs
def load_runs(root: str | Path, profile: str = "small") -> pd.DataFrame:
    """Every evaluation row of every run under `root` (the run-directory layout) at `profile`, with
    method, task, variant, seed, done and the learning-math version(s) it trained under."""
    frames = []
    for path in sorted(Path(root).glob(f"*/*/{profile}/*/seed*/eval.csv")):
        run = path.parent
        method, task, _, variant, seed = run.relative_to(root).parts
        try:
            frame = pd.read_csv(path)
        except (pd.errors.EmptyDataError, pd.errors.ParserError, OSError) as err:
            raise ValueError(f"{path} cannot be read ({err}); fix or remove that run") from None
        if frame.empty:
            continue
        if "return" not in frame or "step" not in frame:
            raise ValueError(f"{path} has no step/return columns; it is not a run's eval.csv")
        env = {}
        if (run / "env.json").exists():
            try:
                env = json.loads((run / "env.json").read_text())
            except json.JSONDecodeError:
                env = {}
        versions = env.get("learning_math_history") or [env.get("learning_math", 1)]
        frame = frame.assign(method=method, task=task, variant="" if variant == "default" else variant,
                             seed=int(seed[4:]), done=(run / "DONE").exists(),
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


def per_seed(frame: pd.DataFrame, arm: Arm, task: str) -> pd.DataFrame:
    """One row per finished seed of `arm` on `task`: final and mean return, final camera, versions."""
    part = frame[(frame["method"] == arm.method) & (frame["variant"] == arm.variant) & (frame["task"] == task)
                 & frame["done"]]
    if part.empty:
        return pd.DataFrame(columns=["seed", "final", "mean", "d", "el", "math"])
    part = part.sort_values("step")
    return part.groupby("seed").agg(final=("return", "last"), mean=("return", "mean"), d=("final_camera_d", "last"),
                                    el=("final_camera_el", "last"), math=("math", "last")).reset_index()


# ----------------------------------------------------------------------------- statistics
def bootstrap_diff(a: np.ndarray, b: np.ndarray, reps: int = REPS, seed: int = SEED) -> tuple[float, float, float]:
    """mean(a) - mean(b) with a 95% percentile-bootstrap CI, each sample's seeds resampled on their own."""
    rng = np.random.default_rng(seed)
    draws = (a[rng.integers(0, len(a), (reps, len(a)))].mean(1) - b[rng.integers(0, len(b), (reps, len(b)))].mean(1))
    low, high = np.percentile(draws, [2.5, 97.5])
    return float(a.mean() - b.mean()), float(low), float(high)


def side(ci: tuple[float, float, float]) -> int:
    """+1 when the CI (point, low, high) lies above 0, -1 when below, 0 when it holds 0."""
    _, low, high = ci
    return 1 if low > 0 else (-1 if high < 0 else 0)


def task_verdict(a: pd.DataFrame, b: pd.DataFrame, mode: str = "better") -> tuple[str, str]:
    """The per-task rule (RULE) for 'a better than b' or 'a near b'; returns (verdict, numbers)."""
    if a.empty or b.empty:
        return NOT_RUN, ""
    fin = bootstrap_diff(a["final"].to_numpy(float), b["final"].to_numpy(float))
    mean = bootstrap_diff(a["mean"].to_numpy(float), b["mean"].to_numpy(float))
    text = (f"{a['final'].mean():.0f} vs {b['final'].mean():.0f} (diff {fin[0]:+.0f} [{fin[1]:+.0f}, {fin[2]:+.0f}]; "
            f"mean over evals diff {mean[0]:+.0f} [{mean[1]:+.0f}, {mean[2]:+.0f}]; n={len(a)}/{len(b)})")
    if len(a) < 2 or len(b) < 2:
        return UNSURE, text
    if mode == "near":
        inside = all(-NEAR < x[1] and x[2] < NEAR for x in (fin, mean))
        outside = fin[1] >= NEAR or fin[2] <= -NEAR
        return (HOLDS if inside else FAILS if outside else UNSURE), text
    if side(fin) == 1 and side(mean) == 1:
        return HOLDS, text
    return (FAILS if side(fin) == -1 else UNSURE), text


def combine(verdicts: list[str]) -> str:
    """Several tasks' verdicts into one claim's: every task holds / any fails / all not run."""
    if not verdicts or all(v == NOT_RUN for v in verdicts):
        return NOT_RUN
    if FAILS in verdicts:
        return FAILS
    return HOLDS if all(v == HOLDS for v in verdicts) else UNSURE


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


def improvement(x: np.ndarray, y: np.ndarray, reps: int = REPS, seed: int = SEED) -> dict[str, tuple[float, float, float]]:
    """rliable's probability of improvement P(X > Y) and IQM(X) - IQM(Y), each with its 95%
    stratified-bootstrap CI; x and y are (runs x tasks) normalised scores."""
    from rliable import library as rly
    from rliable import metrics

    out = {}
    funcs = {"P(A>B)": metrics.probability_of_improvement,
             "IQM diff": lambda a, b: metrics.aggregate_iqm(a) - metrics.aggregate_iqm(b)}
    for name, func in funcs.items():
        np.random.seed(seed)  # rliable's bootstrap draws from the global generator
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            point, ci = rly.get_interval_estimates({"pair": (x, y)}, func, reps=reps,
                                                   random_state=np.random.RandomState(seed))
        out[name] = (float(np.ravel(point["pair"])[0]), float(np.ravel(ci["pair"])[0]), float(np.ravel(ci["pair"])[1]))
    return out


def aggregate_verdict(frame: pd.DataFrame, a: Arm, b: Arm, tasks) -> tuple[str, str, int]:
    """The aggregate rule (RULE) for 'a better than b' over `tasks`; (verdict, numbers, seeds used)."""
    x, y = score_matrix(frame, a, tasks).dropna(), score_matrix(frame, b, tasks).dropna()
    if x.empty or y.empty:
        return NOT_RUN, "", 0
    n = min(len(x), len(y))  # rliable pairs the runs of X and Y row by row
    if n < 2:
        return UNSURE, f"{n} seed(s) with every task: too few for a CI", n
    stats = improvement(x.to_numpy()[:n], y.to_numpy()[:n])
    p, iqm = stats["P(A>B)"], stats["IQM diff"]
    text = f"P(A>B) {p[0]:.2f} [{p[1]:.2f}, {p[2]:.2f}]; IQM diff {iqm[0]:+.3f} [{iqm[1]:+.3f}, {iqm[2]:+.3f}]"
    if p[1] > 0.5 and iqm[1] > 0:
        return HOLDS, text, n
    return (FAILS if p[2] < 0.5 else UNSURE), text, n


# ----------------------------------------------------------------------------- judges
def _used(frame: pd.DataFrame, arms, tasks) -> frozenset[str]:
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


def better_on_tasks(a: Arm, b: Arm, tasks, with_aggregate: bool = False, mode: str = "better"):
    """A judge: `a` better than (or near) `b` on each of `tasks` (and over them, with rliable)."""
    def judge(frame: pd.DataFrame) -> Verdict:
        parts, verdicts = [], []
        for task in tasks:
            v, text = task_verdict(per_seed(frame, a, task), per_seed(frame, b, task), mode)
            verdicts.append(v)
            if v != NOT_RUN:
                parts.append(f"{task}: {v}, {text}")
        verdict = combine(verdicts)
        if with_aggregate:
            agg, text, _ = aggregate_verdict(frame, a, b, tasks)
            if agg != NOT_RUN:
                parts.append(f"aggregate: {agg}, {text}")
                verdict = agg
        return Verdict(verdict, "; ".join(parts), _used(frame, (a, b), tasks))
    return judge


def aggregate_only(a: Arm, bs: tuple[Arm, ...], tasks):
    """A judge: `a` better than each of `bs` over `tasks` (rliable)."""
    def judge(frame: pd.DataFrame) -> Verdict:
        parts, verdicts = [], []
        for b in bs:
            v, text, _ = aggregate_verdict(frame, a, b, tasks)
            verdicts.append(v)
            if v != NOT_RUN:
                parts.append(f"vs {b.name}: {v}, {text}")
        return Verdict(combine(verdicts), "; ".join(parts), _used(frame, (a, *bs), tasks))
    return judge


def mixed(judges: list[Callable[[pd.DataFrame], Verdict]]):
    """A judge combining several (every part must hold)."""
    def judge(frame: pd.DataFrame) -> Verdict:
        out = [j(frame) for j in judges]
        return Verdict(combine([v.verdict for v in out]), " | ".join(v.ours for v in out if v.ours),
                       frozenset().union(*(v.run_dirs for v in out)))
    return judge


def camera_judge(frame: pd.DataFrame) -> Verdict:
    """Fig. 6: final d on cheetah, walker and reacher below quadruped's; final elevation below 0 on all four."""
    moser = Arm("moser")
    seeds = {t: per_seed(frame, moser, t) for t in DMC_TASKS}
    verdicts, parts = [], []
    quad = seeds["quadruped_run"]
    for task in ("cheetah_run", "walker_walk", "reacher_easy"):
        if seeds[task].empty or quad.empty:
            verdicts.append(NOT_RUN)
            continue
        d = bootstrap_diff(quad["d"].to_numpy(float), seeds[task]["d"].to_numpy(float))
        enough = len(quad) >= 2 and len(seeds[task]) >= 2
        verdicts.append(UNSURE if not enough else {1: HOLDS, -1: FAILS, 0: UNSURE}[side(d)])
        parts.append(f"d {task} {seeds[task]['d'].mean():.2f} vs quadruped {quad['d'].mean():.2f} "
                     f"(diff {d[0]:+.2f} [{d[1]:+.2f}, {d[2]:+.2f}])")
    for task, s in seeds.items():
        if s.empty:
            verdicts.append(NOT_RUN)
            continue
        el = bootstrap_diff(np.zeros(len(s)), s["el"].to_numpy(float))  # 0 - el: > 0 when el < 0
        verdicts.append(UNSURE if len(s) < 2 else {1: HOLDS, -1: FAILS, 0: UNSURE}[side(el)])
        parts.append(f"el {task} {s['el'].mean():.1f} [{-el[2]:.1f}, {-el[1]:.1f}]")
    return Verdict(combine(verdicts), "; ".join(parts), _used(frame, (moser,), DMC_TASKS))


def degenerate_judge(frame: pd.DataFrame) -> Verdict:
    """This reproduction's finding: MOSER's camera ends degenerate (d < 1.5 against the body or d > 8 at
    the far wall; start d = 3) in most runs, and the d_min variant ends in neither while its final
    return is not below the default's."""
    default, dmin = Arm("moser"), Arm("moser", "dmin1-scale")
    parts, verdicts = [], []
    for task in DMC_TASKS:
        a, b = per_seed(frame, default, task), per_seed(frame, dmin, task)
        if a.empty:
            verdicts.append(NOT_RUN)
            continue
        bad = ((a["d"] < 1.5) | (a["d"] > 8)).mean()
        text = f"{task}: default degenerate in {bad:.0%} of {len(a)} runs"
        v = HOLDS if bad >= 0.75 and len(a) >= 2 else (FAILS if bad <= 0.25 and len(a) >= 2 else UNSURE)
        if not b.empty:
            bad_dmin = ((b["d"] < 1.5) | (b["d"] > 8)).mean()
            ret = task_verdict(b, a)[1]
            text += f", d_min variant in {bad_dmin:.0%} of {len(b)} (return {ret})"
            if bad_dmin > 0:
                v = FAILS
            else:
                lower = side(bootstrap_diff(b["final"].to_numpy(float), a["final"].to_numpy(float))) == -1
                v = FAILS if lower else (v if len(b) >= 2 else UNSURE)
        else:
            v = UNSURE if v == HOLDS else v
        verdicts.append(v)
        parts.append(text)
    return Verdict(combine(verdicts), "; ".join(parts), _used(frame, (default, dmin), DMC_TASKS))


def frequency_judge(frame: pd.DataFrame) -> Verdict:
    """Fig. 5b: k = 10 beats every other k on cheetah and walker; some k < 10 beats k = 10 on quadruped."""
    from harness.envs.tasks import TASKS

    parts, verdicts = [], []
    for task in ("cheetah_run", "walker_walk", "quadruped_run"):
        ten = Arm("moser", "" if TASKS[task].sensor_every == 10 else "k=10")
        others = [Arm("moser", f"k={k}") for k in (2, 4, 6, 8) if k != TASKS[task].sensor_every] + \
            ([Arm("moser")] if TASKS[task].sensor_every != 10 else [])
        results = [task_verdict(per_seed(frame, ten, task), per_seed(frame, o, task)) for o in others]
        run = [(o, v, t) for o, (v, t) in zip(others, results) if v != NOT_RUN]
        if not run or per_seed(frame, ten, task).empty:
            verdicts.append(NOT_RUN)
            continue
        if task == "quadruped_run":  # a higher frequency (smaller k) does better: any k beats k=10
            flipped = [task_verdict(per_seed(frame, o, task), per_seed(frame, ten, task))[0] for o, _, _ in run]
            verdicts.append(HOLDS if HOLDS in flipped else (FAILS if all(v == FAILS for v in flipped) else UNSURE))
        else:
            verdicts.append(combine([v for _, v, _ in run]))
        parts += [f"{task} k=10 vs {o.variant or 'default'}: {v}, {t}" for o, v, t in run]
    return Verdict(combine(verdicts), "; ".join(parts),
                   _used(frame, (Arm("moser"), *[Arm("moser", f"k={k}") for k in (2, 4, 6, 8, 10)]), DMC_TASKS))


def fig7_judge(frame: pd.DataFrame) -> Verdict:
    """Fig. 7: on quadruped, DreamerV2 and DrQ from MOSER's camera beat the default camera and two cameras."""
    pairs = [(Arm("dreamerv2", "moser-camera"), Arm("dreamerv2")), (Arm("dreamerv2", "moser-camera"), Arm("mb_multiview")),
             (Arm("drq", "moser-camera"), Arm("drq")), (Arm("drq", "moser-camera"), Arm("mf_multiview"))]
    return mixed([better_on_tasks(a, b, ("quadruped_run",)) for a, b in pairs])(frame)


def fig1_judge(results: Path):
    """Fig. 1: Spearman's rho between a viewpoint's MI and its return, with its bootstrap CI over seeds."""
    def judge(frame: pd.DataFrame) -> Verdict:
        path = results / "fig1.csv"
        if not path.exists():
            return Verdict(NOT_RUN, "")
        rows = pd.read_csv(path)
        if rows.empty or not {"viewpoint", "mi", "return", "seed"} <= set(rows):
            return Verdict(NOT_RUN, "")
        from reproduce.fig1.pipeline import spearman_ci

        groups = [g for _, g in rows.groupby("viewpoint")]
        rho, low, high = spearman_ci([list(g["mi"]) for g in groups], [list(g["return"]) for g in groups])
        verdict = UNSURE if not np.isfinite(low) else (HOLDS if low > 0 else (FAILS if high < 0 else UNSURE))
        profiles = ",".join(sorted(set(rows.get("profile", pd.Series(["?"])).astype(str))))
        return Verdict(verdict, f"Spearman {rho:.2f} [{low:.2f}, {high:.2f}] over {len(groups)} viewpoints, "
                                f"{rows['seed'].nunique()} seeds, {len(rows)} runs (profile {profiles}; results/fig1.csv)")
    return judge


# ----------------------------------------------------------------------------- the claims
def paper_numbers(table: str, labels: tuple[str, ...], tasks) -> str:
    """The paper's mean returns of `labels` on `tasks` (results/paper_tables.csv: appendix Tables 1-2)."""
    from reproduce.figures.common import PAPER_TABLES

    ref = pd.read_csv(PAPER_TABLES)
    ref = ref[(ref["table"] == table) & ref["method"].isin(labels)]
    parts = []
    for task in tasks:
        row = ref[ref["task"] == task].set_index("method")["mean"]
        if len(row):
            parts.append(f"{task} " + " vs ".join(f"{row[lab]:.0f}" for lab in labels if lab in row))
    return "; ".join(parts)


_RUN = "reproduce train --preset small --method {m} --task {t} --seed {s}"
_QUEUE = "bash scripts/evidence_lanes.sh start  (scripts/evidence_queue.txt lists these runs)"


def claims(results: Path = Path("results")) -> list[Claim]:
    """The paper's claims (and this reproduction's own findings), in the order of docs/claims.md."""
    moser, dv2, dmc = Arm("moser"), Arm("dreamerv2"), DMC_TASKS
    t1 = lambda *labels, tasks=dmc: paper_numbers("table1", labels, tasks)  # noqa: E731
    ablations = [("vwm", "w/o VWM"), ("amim", "w/o AMIM"), ("nfp", "w/o NFP"), ("frm", "w/o FRM")]
    return [
        Claim("fixed_camera", "MOSER enhances performance in tasks with single fixed-camera observations", "§5.2, §6",
              "per task and aggregate", "DreamerV2 on camera 0 is not in Table 1 (the paper's Fig. 7: quadruped only)",
              _QUEUE + "; or reproduce fixed_camera --profile small", better_on_tasks(moser, dv2, dmc, with_aggregate=True)),
        Claim("sugarl", "MOSER exceeds SUGARL across all tested environments by actively selecting the best viewpoints", "§5.2, Table 1", "per task", t1("MOSER", "SUGARL"),
              "reproduce fig3 --profile small --methods moser sugarl", better_on_tasks(moser, Arm("sugarl"), dmc)),
        Claim("mf_multiview", "It also surpasses the MF-multiview in four environments", "§5.2, Table 1", "per task", t1("MOSER", "MF-multiview"),
              "reproduce fig3 --profile small --methods moser mf_multiview",
              better_on_tasks(moser, Arm("mf_multiview"), dmc)),
        Claim("mb_multiview", "[MOSER] rivals the model-based multi-view method in nearly all tasks", "§5.2, Table 1",
              "per task: within 100 on walker, quadruped and reacher; below on cheetah_run", t1("MOSER", "MB-multiview"), "reproduce fig3 --profile small --methods moser mb_multiview",
              mixed([better_on_tasks(moser, Arm("mb_multiview"), ("walker_walk", "quadruped_run", "reacher_easy"),
                                     mode="near"),
                     better_on_tasks(Arm("mb_multiview"), moser, ("cheetah_run",))])),
        Claim("mb_free", "without explicit sensory rewards, the MB-free method outperforms the MF-joint method", "§5.2, Table 1", "aggregate", t1("MB-free", "MF-joint"),
              "reproduce fig3 --profile small --methods mb_free mf_joint",
              aggregate_only(Arm("mb_free"), (Arm("mf_joint"),), dmc)),
        Claim("ablations", "Removing any one will result in decreased performance", "§5.3, Table 2", "per task",
              paper_numbers("table2", ("MOSER", *[lab for _, lab in ablations]), dmc),
              "reproduce fig5a --profile small",
              mixed([better_on_tasks(moser, Arm("moser", f"-{name}"), dmc) for name, _ in ablations])),
        Claim("frequency", "agents prefer high sensory action frequency ... in complex environments such as Quadruped Run. In contrast, in ... Cheetah Run and Walker Walk, changing camera parameters every 10 steps leads to optimal performance", "§5.3, Fig. 5b",
              "per task", "Fig. 5b curves (no table)", "reproduce fig5b --profile small", frequency_judge),
        Claim("camera", "Cameras are positioned closer to the agent in tasks like Cheetah Run, Walker Walk, and Reacher "
              "Easy compared to Quadruped Run ... Elevation angles, consistently negative", "§5.4, Fig. 6", "final camera per run", "Fig. 6 (no table)",
              _QUEUE + "; or reproduce fig6 --profile small", camera_judge),
        Claim("fig7", "all methods exhibit performance gains ... with camera parameters selected by MOSER ... the "
              "performances of both algorithms surpass that of human-defined multiviews", "§5.5, Fig. 7 (Quadruped Run)", "per budget (here: the profile's final step)", "Fig. 7 curves (no table)",
              "reproduce fig7 --profile small", fig7_judge),
        Claim("jaco", "the MOSER method outperforms all other methods with fixed camera observation inputs, including single-view and multi-view, on Jaco Arm", "Fig. 4, Table 1", "aggregate",
              t1("MOSER", "SUGARL", "MB-free", "MF-joint", "MB-multiview", "MF-multiview", tasks=("jaco_arm",)),
              "reproduce fig4 --profile small",
              aggregate_only(moser, tuple(Arm(m) for m in ("sugarl", "mb_free", "mf_joint", "mb_multiview",
                                                           "mf_multiview")), JACO_TASKS)),
        Claim("fig1", "viewpoints containing rich information about the ground-truth state benefit policy training", "§4.2 on Fig. 1",
              "Spearman with CI", "Fig. 1 (no numbers)", "reproduce fig1 --profile small", fig1_judge(results)),
        Claim("degenerate_view", "this reproduction: r^s drives the camera to a degenerate view (against the body or "
              "at the far wall), and the d_min variant avoids it without losing return", "docs/viewpoints.md",
              "final camera and return per task", "not in the paper",
              _QUEUE + "; or reproduce camera_variants --profile small", degenerate_judge),
    ]


def build_table(frame: pd.DataFrame, results: Path = Path("results")) -> pd.DataFrame:
    """One row per claim: the claim, its source, runs, seeds, tasks, our numbers, the paper's, the verdict."""
    rows = []
    for claim in claims(results):
        v = claim.judge(frame)
        runs, seeds, tasks, versions = coverage(frame, v.run_dirs)
        note = ""
        if len(versions) > 1:
            note = (f"compares runs of learning-math versions {', '.join(map(str, versions))}: "
                    "version 1 predates the reward-mask fix (docs/baselines.md)")
        rows.append({"claim": claim.id, "text": claim.text, "source": claim.source, "kind": claim.kind,
                     "verdict": v.verdict, "runs": runs, "seeds": seeds, "tasks": tasks, "ours": v.ours,
                     "paper": claim.paper, "code_versions": ",".join(map(str, versions)), "note": note,
                     "command": claim.command if v.verdict in (NOT_RUN, UNSURE) else ""})
    return pd.DataFrame(rows)


def to_markdown(table: pd.DataFrame, runs_root: str, profile: str) -> str:
    """paper_figures/claims.md: the table, then the rule as its footer."""
    lines = [f"# The paper's claims, judged from the runs in `{runs_root}` (profile `{profile}`)", "",
             "The claim column quotes the paper; 'runs' counts the finished runs the verdict read.", "",
             "| claim (quoted) | source | kind | verdict | runs (seeds, tasks) | ours | paper | to do |",
             "|---|---|---|---|---|---|---|---|"]
    for r in table.itertuples():
        cell = lambda x: str(x).replace("|", "/")  # noqa: E731
        todo = cell(r.command) + (f" ({r.note})" if r.note else "")
        lines.append(f"| \"{cell(r.text)}\" | {r.source} | {cell(r.kind)} | **{r.verdict}** | {r.runs} ({r.seeds}, {r.tasks}) | "
                     f"{cell(r.ours) or '-'} | {cell(r.paper)} | {todo or '-'} |")
    lines += ["", RULE, ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="reproduce claims", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", default="results/evidence", help="root of the run directories (default results/evidence)")
    p.add_argument("--profile", "--preset", default="small", choices=PROFILES)
    p.add_argument("--results", default="results", help="folder of claims.csv (and fig1.csv, read)")
    p.add_argument("--figures", default="paper_figures", help="folder of claims.md")
    args = p.parse_args(argv)
    from reproduce.results.collect import check_writable

    try:
        check_writable(args.results, "--results")
        check_writable(args.figures, "--figures")
        frame = load_runs(args.runs, args.profile)
        table = build_table(frame, Path(args.results)).assign(runs_root=args.runs, profile=args.profile)
    except (ValueError, OSError) as err:
        print(f"reproduce claims: error: {err}", file=sys.stderr)
        return 2
    from reproduce.results.collect import write_csv_atomic, write_text_atomic

    results, figures = Path(args.results), Path(args.figures)
    try:
        write_csv_atomic(table, results / "claims.csv")
        write_text_atomic(to_markdown(table, args.runs, args.profile), figures / "claims.md")
    except OSError as err:
        print(f"reproduce claims: error: cannot write the table ({err}); pick writable --results/--figures", file=sys.stderr)
        return 2
    for r in table.itertuples():
        print(f"{r.verdict:<20} {r.claim:<16} runs {r.runs:>3} (seeds {r.seeds}, tasks {r.tasks})  {r.text}")
    print(f"wrote {results / 'claims.csv'} and {figures / 'claims.md'}")
    return 0
