"""`reproduce claims`: the paper's claims, each with the runs that test it and a verdict computed
from their CSVs by one stated rule (RULE below; docs/claims.md; the statistics: verdicts.py).

    reproduce claims                                    # results/evidence, profile small
    reproduce claims --runs runs --profile paper
    reproduce claims --next                             # the runs that would settle the most, ranked
    reproduce claims --next --write-queue               # ... written to scripts/evidence_queue.txt

Runs are read from the run-directory layout <runs>/<method>/<task>/<profile>/<variant>/seed<k>
(eval.csv, env.json, DONE). Writes results/claims.csv and paper_figures/claims.md (not with --next).
Writes nothing when no finished run is found (an empty, missing or mistyped --runs), nor a table with
fewer runs behind a claim than the claims.csv it replaces, unless --replace: a typo never replaces a result.
Imports neither torch nor dm_control: the table is drawn from CSVs in seconds.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from reproduce.analyses import verdicts as V
from reproduce.analyses.rules import (CODES, FAILS, HOLDS, NOT_RUN, SHORT, UNSURE, Arm, Need, Verdict,  # noqa: F401
                                      aggregate_verdict, aim, combine, coverage, decided, fewest_seeds, improvement,
                                      load_runs, no_finished_run, per_seed, power_note, score_matrix, short,
                                      task_verdict, used_runs)
from reproduce.experiments import DMC_TASKS, JACO_TASKS, PROFILES

RULE = (
    "Verdict rule. Only finished runs (DONE) count; per run, 'final' is its last evaluation's mean return and "
    "'mean' its mean over all evaluations. Per task, A vs B: the difference of the seed means with Welch's 95% t "
    "interval, for final and for mean. 'holds' when both intervals lie on the claimed side of 0; 'does not hold' when "
    "the final interval lies wholly on the other side; otherwise 'not enough evidence'. Below "
    f"{V.MIN_SEEDS} seeds a side: 'not enough seeds' (at 2 a side no test is valid without assuming the returns' "
    f"shape). 'Nears': two one-sided tests, both intervals inside +-{V.NEAR:.0f} return; fails when the final interval "
    "lies wholly outside. Under the null (the two methods' seeds from one distribution) the rule says 'holds' or "
    "'does not hold' in at most 5% of cases at 3, 5 and 10 seeds a side (tests/test_claims_calibration.py). A claim "
    "over several tasks holds when it holds on every task, does not hold when it fails on any, else not enough "
    "evidence. Aggregates: rliable's probability of improvement P(A > B) and the IQM difference on return / task "
    "maximum, stratified-bootstrap 95% intervals over tasks and seeds; 'holds' when the P interval lies above 0.5 and "
    "the IQM-difference interval above 0, 'does not hold' when the P interval lies below 0.5; below "
    f"{V.AGG_MIN_SEEDS} seeds a side on every task 'not enough seeds' (the bootstrap is anti-conservative there). "
    "'not run': a method or variant the claim needs has no finished run. Power: the seeds a side at which Welch's "
    f"test finds the paper's own difference with power {V.POWER:.0%} (alpha {V.ALPHA}, noncentral t), and the "
    "smallest difference the current seeds find.")


@dataclass(frozen=True)
class Claim:
    """One claim of the paper (or of this reproduction): its quote, where it is, and its judge."""

    id: str
    text: str
    source: str
    kind: str
    paper: str
    command: str
    judge: Callable[[pd.DataFrame], Verdict]


# ----------------------------------------------------------------------------- judges
def better_on_tasks(a: Arm, b: Arm, tasks, with_aggregate: bool = False, mode: str = "better"):
    """A judge: `a` better than (or near) `b` on each of `tasks` (and over them, with rliable: then
    the aggregate decides)."""
    def judge(frame: pd.DataFrame) -> Verdict:
        parts, verdicts, powers, needs = [], [], [], []
        for task in tasks:
            sa, sb = per_seed(frame, a, task), per_seed(frame, b, task)
            v, text = task_verdict(sa, sb, mode)
            verdicts.append(v)
            if v != NOT_RUN:
                parts.append(f"{task}: {v}, {text}")
            if not decided(v):
                note, seeds = power_note(a, b, sa, sb, task, mode)
                powers.append(note)
                needs.append(Need((a, b), (task,), seeds, f"{a.name} vs {b.name} on {task}"))
        verdict = combine(verdicts)
        if with_aggregate:
            agg, text, n = aggregate_verdict(frame, a, b, tasks)
            if agg != NOT_RUN:
                parts.append(f"aggregate: {agg}, {text}")
                verdict = agg
            needs = [] if decided(agg) else [_aggregate_need(frame, a, b, tasks)]
            powers += [_aggregate_note(n) for n in needs]
        return Verdict(verdict, "; ".join(parts), used_runs(frame, (a, b), tasks), "; ".join(powers), tuple(needs))
    return judge


def _aggregate_need(frame: pd.DataFrame, a: Arm, b: Arm, tasks) -> Need:
    """What an undecided aggregate comparison asks for: the rule's seed count on every task, or one
    seed more than it has."""
    return Need((a, b), tuple(tasks), aim(fewest_seeds(frame, (a, b), tasks), V.AGG_MIN_SEEDS),
                f"{a.name} vs {b.name} over {len(tasks)} tasks")


def _aggregate_note(need: Need) -> str:
    """The power column's entry for an aggregate comparison (no power analysis: the rule's count)."""
    a, b = need.arms
    return (f"aggregate {a.name} vs {b.name}: asks for {need.seeds} seeds a side on every task "
            f"(verdicts from {V.AGG_MIN_SEEDS})")


def aggregate_only(a: Arm, bs: tuple[Arm, ...], tasks):
    """A judge: `a` better than each of `bs` over `tasks` (rliable)."""
    def judge(frame: pd.DataFrame) -> Verdict:
        parts, verdicts, needs = [], [], []
        for b in bs:
            v, text, _ = aggregate_verdict(frame, a, b, tasks)
            verdicts.append(v)
            if v != NOT_RUN:
                parts.append(f"vs {b.name}: {v}, {text}")
            if not decided(v):
                needs.append(_aggregate_need(frame, a, b, tasks))
        return Verdict(combine(verdicts), "; ".join(parts), used_runs(frame, (a, *bs), tasks),
                       "; ".join(map(_aggregate_note, needs)), tuple(needs))
    return judge


def mixed(judges: list[Callable[[pd.DataFrame], Verdict]]):
    """A judge combining several (every part must hold)."""
    def judge(frame: pd.DataFrame) -> Verdict:
        out = [j(frame) for j in judges]
        return Verdict(combine([v.verdict for v in out]), " | ".join(v.ours for v in out if v.ours),
                       frozenset().union(*(v.run_dirs for v in out)), " | ".join(v.power for v in out if v.power),
                       tuple(n for v in out for n in v.needs))
    return judge


def _sided(ci, n: int) -> str:
    """A t interval's verdict: holds above 0, does not hold below, 'not enough seeds' below MIN_SEEDS."""
    return short(V.MIN_SEEDS) if n < V.MIN_SEEDS else CODES[int(V.side(ci))]


def camera_judge(frame: pd.DataFrame) -> Verdict:
    """Fig. 6: final d on cheetah, walker and reacher below quadruped's (Welch); final elevation below 0
    on all four (one-sample t)."""
    moser = Arm("moser")
    seeds = {t: per_seed(frame, moser, t) for t in DMC_TASKS}
    verdicts, parts = [], []
    quad = seeds["quadruped_run"]
    for task in ("cheetah_run", "walker_walk", "reacher_easy"):
        if seeds[task].empty or quad.empty:
            verdicts.append(NOT_RUN)
            continue
        d = V.welch(quad["d"].to_numpy(float), seeds[task]["d"].to_numpy(float))
        verdicts.append(_sided(d, min(len(quad), len(seeds[task]))))
        interval = f"[{float(d[1]):+.2f}, {float(d[2]):+.2f}]" if np.isfinite(d[1]) else "[n/a]"
        parts.append(f"d {task} {seeds[task]['d'].mean():.2f} vs quadruped {quad['d'].mean():.2f} "
                     f"(diff {float(d[0]):+.2f} {interval})")
    for task, s in seeds.items():
        if s.empty:
            verdicts.append(NOT_RUN)
            continue
        el = V.one_sample(-s["el"].to_numpy(float))  # -el > 0 when el < 0
        verdicts.append(_sided(el, len(s)))
        interval = f"[{-float(el[2]):.1f}, {-float(el[1]):.1f}]" if len(s) > 1 else "[n/a]"
        parts.append(f"el {task} {s['el'].mean():.1f} {interval}")
    verdict = combine(verdicts)
    seeds_ = aim(fewest_seeds(frame, (moser,), DMC_TASKS), V.MIN_SEEDS)
    needs = () if decided(verdict) else (Need((moser,), DMC_TASKS, seeds_, "MOSER's final camera on the DMC tasks"),)
    return Verdict(verdict, "; ".join(parts), used_runs(frame, (moser,), DMC_TASKS), "", needs)


def degenerate_judge(frame: pd.DataFrame) -> Verdict:
    """This reproduction's finding: MOSER's camera ends degenerate (d < 1.5 against the body or d > 8 at
    the far wall; start d = 3) in most runs, and the d_min variant ends in neither while its final
    return is not below the default's."""
    # Runs of the earlier default, which is the paper-literal variant (Eq. 4's -H(posterior): docs/moser.md).
    default, dmin = Arm("moser", "paper-literal"), Arm("moser", "paper-literal-dmin1-scale")
    parts, verdicts = [], []
    for task in DMC_TASKS:
        a, b = per_seed(frame, default, task), per_seed(frame, dmin, task)
        if a.empty:
            verdicts.append(NOT_RUN)
            continue
        bad = ((a["d"] < 1.5) | (a["d"] > 8)).mean()
        text = f"{task}: default degenerate in {bad:.0%} of {len(a)} runs"
        enough = len(a) >= V.MIN_SEEDS
        v = (HOLDS if bad >= 0.75 else FAILS if bad <= 0.25 else UNSURE) if enough else short(V.MIN_SEEDS)
        if not b.empty:
            bad_dmin = ((b["d"] < 1.5) | (b["d"] > 8)).mean()
            ret = task_verdict(b, a)[1]
            text += f", d_min variant in {bad_dmin:.0%} of {len(b)} (return {ret})"
            if bad_dmin > 0:
                v = FAILS
            else:
                lower = min(len(a), len(b)) >= V.MIN_SEEDS and int(V.side(V.welch(b["final"], a["final"]))) == -1
                v = FAILS if lower else (v if len(b) >= V.MIN_SEEDS else short(V.MIN_SEEDS))
        else:
            v = UNSURE if v == HOLDS else v
        verdicts.append(v)
        parts.append(text)
    verdict = combine(verdicts)
    arms = (default, dmin)
    needs = () if decided(verdict) else (Need(arms, DMC_TASKS, aim(fewest_seeds(frame, arms, DMC_TASKS), V.MIN_SEEDS),
                                              "MOSER and its d_min variant on the DMC tasks"),)
    return Verdict(verdict, "; ".join(parts), used_runs(frame, arms, DMC_TASKS), "", needs)


def frequency_judge(frame: pd.DataFrame) -> Verdict:
    """Fig. 5b: k = 10 beats every other k on cheetah and walker; some k < 10 beats k = 10 on quadruped."""
    from harness.envs.tasks import TASKS

    parts, verdicts, needs = [], [], []
    for task in ("cheetah_run", "walker_walk", "quadruped_run"):
        ten = Arm("moser", "" if TASKS[task].sensor_every == 10 else "k=10")
        others = [Arm("moser", f"k={k}") for k in (2, 4, 6, 8) if k != TASKS[task].sensor_every] + \
            ([Arm("moser")] if TASKS[task].sensor_every != 10 else [])
        results = [task_verdict(per_seed(frame, ten, task), per_seed(frame, o, task)) for o in others]
        run = [(o, v, t) for o, (v, t) in zip(others, results) if v != NOT_RUN]
        if not run or per_seed(frame, ten, task).empty:
            verdicts.append(NOT_RUN)
            needs.append(Need((ten, *others), (task,), V.MIN_SEEDS, f"sensory frequencies on {task}"))
            continue
        if task == "quadruped_run":  # a higher frequency (smaller k) does better: any k beats k=10
            flipped = [task_verdict(per_seed(frame, o, task), per_seed(frame, ten, task))[0] for o, _, _ in run]
            verdicts.append(HOLDS if HOLDS in flipped else (FAILS if all(v == FAILS for v in flipped)
                                                            else combine([v for v in flipped if v != FAILS])))
        else:
            verdicts.append(combine([v for _, v, _ in run]))
        parts += [f"{task} k=10 vs {o.variant or 'default'}: {v}, {t}" for o, v, t in run]
        if not decided(verdicts[-1]):
            arms = (ten, *others)
            seeds_ = aim(fewest_seeds(frame, arms, (task,)), V.MIN_SEEDS)
            needs.append(Need(arms, (task,), seeds_, f"sensory frequencies on {task}"))
    return Verdict(combine(verdicts), "; ".join(parts),
                   used_runs(frame, (Arm("moser"), *[Arm("moser", f"k={k}") for k in (2, 4, 6, 8, 10)]), DMC_TASKS),
                   needs=tuple(needs))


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


_QUEUE = "reproduce claims --next --write-queue; bash scripts/evidence_lanes.sh start"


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
        Claim("camera_question", "this reproduction asks the paper's main claim of the camera itself: MOSER as its "
              "authors ran it beats the same world model and motor policy with the camera held at MOSER's start pose",
              "docs/moser.md, The camera question", "per task and aggregate", "not in the paper",
              _QUEUE + "; or reproduce camera_question --profile small",
              better_on_tasks(moser, Arm("dreamerv2", "startpose"), dmc, with_aggregate=True)),
        Claim("degenerate_view", "this reproduction: under Eq. 4 as printed (the paper-literal variant, learning math 2's "
              "default), r^s drives the camera to a degenerate view (against the body or "
              "at the far wall), and the d_min variant avoids it without losing return", "docs/viewpoints.md",
              "final camera and return per task", "not in the paper",
              _QUEUE + "; or reproduce camera_variants --profile small", degenerate_judge),
    ]


def judge_all(frame: pd.DataFrame, results: Path = Path("results")) -> list[tuple[Claim, Verdict]]:
    """Every claim with its verdict on `frame`."""
    return [(claim, claim.judge(frame)) for claim in claims(results)]


def build_table(frame: pd.DataFrame, results: Path = Path("results"), judged=None) -> pd.DataFrame:
    """One row per claim: the claim, its source, runs, seeds, tasks, our numbers, the power behind an
    undecided verdict, the paper's numbers, the verdict. judged: judge_all's output, when at hand."""
    rows = []
    for claim, v in judged if judged is not None else judge_all(frame, results):
        runs, seeds, tasks, versions = coverage(frame, v.run_dirs)
        note = ""
        if len(versions) > 1:
            note = (f"compares runs of learning-math versions {', '.join(map(str, versions))}: "
                    "version 1 predates the reward-mask fix (docs/baselines.md)")
        rows.append({"claim": claim.id, "text": claim.text, "source": claim.source, "kind": claim.kind,
                     "verdict": v.verdict, "runs": runs, "seeds": seeds, "tasks": tasks, "ours": v.ours,
                     "power": v.power, "paper": claim.paper, "code_versions": ",".join(map(str, versions)), "note": note,
                     "command": "" if decided(v.verdict) else claim.command})
    return pd.DataFrame(rows)


def to_markdown(table: pd.DataFrame, runs_root: str, profile: str) -> str:
    """paper_figures/claims.md: the table, then the rule as its footer."""
    lines = [f"# The paper's claims, judged from the runs in `{runs_root}` (profile `{profile}`)", "",
             "The claim column quotes the paper; 'runs' counts the finished runs the verdict read.", "",
             "| claim (quoted) | source | kind | verdict | runs (seeds, tasks) | ours | power (seeds to find the paper's "
             "difference; what the seeds find now) | paper | to do |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in table.itertuples():
        cell = lambda x: str(x).replace("|", "/")  # noqa: E731
        todo = cell(r.command) + (f" ({r.note})" if r.note else "")
        lines.append(f"| \"{cell(r.text)}\" | {r.source} | {cell(r.kind)} | **{r.verdict}** | {r.runs} ({r.seeds}, {r.tasks}) | "
                     f"{cell(r.ours) or '-'} | {cell(getattr(r, 'power', '')) or '-'} | {cell(r.paper)} | {todo or '-'} |")
    lines += ["", RULE, ""]
    return "\n".join(lines)


def fewer_runs(table: pd.DataFrame, previous: Path) -> str | None:
    """Why `table` must not replace the claims table at `previous`, in one line: the claims it judges
    from fewer runs than that file did; None when none does (or there is no readable previous file)."""
    try:
        old = pd.read_csv(previous, keep_default_na=False)
        old_runs = dict(zip(old["claim"].astype(str), pd.to_numeric(old["runs"], errors="coerce")))
    except (OSError, KeyError, ValueError, pd.errors.ParserError):  # no previous table of ours: nothing to lose
        return None
    lost = [f"{r.claim} {int(old_runs[r.claim])} -> {r.runs}" for r in table.itertuples()
            if r.claim in old_runs and r.runs < old_runs[r.claim]]
    if not lost:
        return None
    was = (f" (it was read from {old['runs_root'].iloc[0]}, profile {old['profile'].iloc[0]})"
           if {"runs_root", "profile"} <= set(old) and len(old) else "")
    return (f"fewer runs behind {len(lost)} claim(s) than in {previous}{was}: {', '.join(lost)}; nothing written. "
            "Check --runs and --profile, or give --replace to write it anyway")


def main(argv: list[str] | None = None) -> int:
    """`reproduce claims [--runs DIR] [--profile P] [--replace] [--next ...]`; returns an exit code."""
    p = argparse.ArgumentParser(prog="reproduce claims", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", default="results/evidence", help="root of the run directories (default results/evidence)")
    p.add_argument("--profile", "--preset", default="small", choices=PROFILES)
    p.add_argument("--results", default="results", help="folder of claims.csv (and fig1.csv, read)")
    p.add_argument("--figures", default="paper_figures", help="folder of claims.md")
    p.add_argument("--next", action="store_true", help="print the runs that would settle the most undecided claims per "
                   "CPU-hour, ranked, with the command that trains each; writes no table")
    p.add_argument("--write-queue", nargs="?", const="scripts/evidence_queue.txt", default=None, metavar="PATH",
                   help="with --next: also write them as the evidence lanes' queue (default PATH "
                        "scripts/evidence_queue.txt, which running lanes read before each run)")
    p.add_argument("--max-seeds", type=int, default=10, help="with --next: queue no comparison that needs more seeds a side")
    p.add_argument("--lane-root", default=None, help="with --next: the lanes' run directories ($EVIDENCE_RUNS, else "
                   "/root/moser-evidence), for the commands and Fig. 7's camera sources")
    p.add_argument("--replace", action="store_true", help="write the table even where a claim has fewer runs "
                   "behind it than in the claims.csv it replaces (runs removed on purpose)")
    p.add_argument("--bench", default="results/bench", help="with --next: the benchmarks the CPU hours come from")
    args = p.parse_args(argv)
    if args.write_queue and not args.next:
        p.error("--write-queue goes with --next")
    if args.write_queue and args.profile != "small":
        p.error("--write-queue: the evidence lanes train `small` only")
    if args.max_seeds < 1:
        p.error(f"--max-seeds must be >= 1, got {args.max_seeds}")
    from reproduce.results.collect import check_writable, write_csv_atomic, write_text_atomic

    try:
        if args.next:
            return _next(args)
        check_writable(args.results, "--results")
        check_writable(args.figures, "--figures")
        results, figures = Path(args.results), Path(args.figures)
        frame = load_runs(args.runs, args.profile)
        nothing = no_finished_run(frame, args.runs, args.profile)
        if nothing:
            kept = " and ".join(str(f) for f in (results / "claims.csv", figures / "claims.md") if f.exists())
            raise ValueError(f"{nothing}; nothing written{f' ({kept} kept)' if kept else ''}. Check --runs and --profile")
        table = build_table(frame, results).assign(runs_root=args.runs, profile=args.profile)
        lost = None if args.replace else fewer_runs(table, results / "claims.csv")
        if lost:
            raise ValueError(lost)
    except (ValueError, OSError) as err:
        print(f"reproduce claims: error: {err}", file=sys.stderr)
        return 2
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


def _next(args: argparse.Namespace) -> int:
    """`reproduce claims --next [--write-queue [PATH]]` (reproduce/analyses/next_runs.py)."""
    import os

    from reproduce.analyses import next_runs

    frame = load_runs(args.runs, args.profile)
    root = args.lane_root or os.environ.get("EVIDENCE_RUNS") or next_runs.LANE_ROOT
    plan = next_runs.rank(judge_all(frame, Path(args.results)), frame, args.profile, args.max_seeds, root, args.bench)
    print(next_runs.format_plan(plan, args.profile))
    if args.write_queue:
        ready, waiting = next_runs.write_queue(plan, Path(args.write_queue))
        print(f"wrote {args.write_queue}: {ready} runs" + (f" ({waiting} more wait for their camera source)" if waiting else ""))
    return 0
