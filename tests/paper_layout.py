"""Results CSVs at the paper's layout, made up but shaped like real ones: every run that
`reproduce <experiment> --profile paper` plans (8 tasks, 6 methods, 4 seeds, the ablations and
k values), each with evaluations every 50k env steps to its budget, for looking at the figures
at full size (tests/test_plots.py). Deterministic: a run's curve depends only on its directory name."""
from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import pandas as pd

from harness.envs.tasks import TASKS
from reproduce.experiments import EXPERIMENTS, plan
from reproduce.results.collect import KEY_COLUMNS, VALUE_COLUMNS, variant_label

BUDGET = 1_000_000
EVAL_EVERY = 50_000
FIG7_BUDGET = 500_000


def _curve(run, steps: np.ndarray, top: float) -> np.ndarray:
    """A saturating learning curve with seed noise, between 0 and `top`."""
    rng = np.random.default_rng(zlib.crc32(run.run_dir().encode()))
    final, rate = rng.uniform(0.3, 0.9) * top, rng.uniform(2, 6)
    noise = rng.normal(0, 0.03 * top, len(steps))
    noise[0] = 0.0
    return np.clip(final * (1 - np.exp(-rate * steps / BUDGET)) + noise, 0, top)


def experiment_frame(name: str) -> pd.DataFrame:
    """The made-up results frame of experiment `name` at profile paper, in the results CSV's columns."""
    spec = EXPERIMENTS[name]
    rows = []
    for run in plan(name, "paper"):
        budget = FIG7_BUDGET if name == "fig7" else BUDGET
        steps = np.arange(0, budget + 1, EVAL_EVERY)
        ret = _curve(run, steps, TASKS[run.task].return_normaliser)
        rng = np.random.default_rng(zlib.crc32(run.run_dir().encode()) + 1)
        pose = np.array([3.0, 90.0, -45.0]) + np.outer(steps / BUDGET, rng.normal([-1.0, 0, 15], [0.5, 20, 10]))
        for i, step in enumerate(steps):
            row = {"experiment": name, "method": run.method, "label": variant_label(run.method, run.variant),
                   "variant": run.variant, "task": run.task, "seed": run.seed, "profile": "paper", "step": int(step),
                   "return": float(ret[i])}
            if spec.source == "eval":
                row.update(return_std=0.05 * ret[i], return_min=0.9 * ret[i], return_max=1.1 * ret[i], episodes=10,
                           **{f"{p}camera_{k}": pose[i, j] for j, k in enumerate("d az el".split()) for p in ("", "final_")})
            else:
                row.update(sensor_alpha=0.1 * np.exp(-3 * step / BUDGET) + 1e-3, r_amim=-2 + step / BUDGET,
                           r_nfp=-1.8 + 0.5 * step / BUDGET, r_frm=0.6 * step / BUDGET, sensor_reward=0.2,
                           sensor_out_of_bounds=0, inverse_loss=0.35 - 0.05 * step / BUDGET,
                           motor_action_var=0.4 + 0.25 * step / BUDGET)
            rows.append(row)
    return pd.DataFrame(rows, columns=KEY_COLUMNS + VALUE_COLUMNS[spec.source])


def write_results(folder: Path, names=None) -> Path:
    """<folder>/<name>.csv for each experiment with runs of its own (default all); returns `folder`."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in names or [n for n, e in EXPERIMENTS.items() if e.cells]:
        experiment_frame(name).to_csv(folder / f"{name}.csv", index=False)
    return folder
