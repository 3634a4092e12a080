"""MINE on correlated Gaussians: estimate vs the exact I = -(d/2) log(1 - rho^2) nats.

X, Y in R^d with unit variances and corr(X_i, Y_i) = rho (independent across i). For each
(d, rho) the script draws ``--n`` pairs, fits MINE (harness.mine.estimate_mi) and reports the
held-out DV estimate next to the truth.

    python scripts/mine_gaussian_table.py                 # d in 1 2 5 10, rho in .2 .5 .8 .9
    python scripts/mine_gaussian_table.py --d 1 2 --rho 0.5 --steps 1000

Writes results/mine_gaussian.csv (one row per case) and results/bench/mine_gaussian.json
(the same rows plus wall times, settings and the machine).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import torch

from harness.rundir import atomic_write_csv
from harness.mine import MineConfig, estimate_mi, gaussian_pairs

FIELDS = ["d", "rho", "true_mi", "mine_mi", "mine_std", "abs_err", "rel_err", "mi_train",
          "n_pairs", "n_test", "steps", "batch_size", "best_step", "wall_s", "unit"]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--d", type=int, nargs="+", default=[1, 2, 5, 10])
    p.add_argument("--rho", type=float, nargs="+", default=[0.0, 0.2, 0.5, 0.8, 0.9])
    p.add_argument("--n", type=int, default=20000, help="pairs per case (80%% train, 10%% val, 10%% test)")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--lr", type=float, default=5e-4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto")
    p.add_argument("--out", default="results", help="folder for mine_gaussian.csv and bench/")
    a = p.parse_args(argv)

    cfg = MineConfig(steps=a.steps, batch_size=a.batch_size, lr=a.lr, seed=a.seed, device=a.device, eval_every=200)
    rows = []
    t_all = time.perf_counter()
    for d in a.d:
        for rho in a.rho:
            x, y, true = gaussian_pairs(a.n, d, rho, seed=1000 * d + int(100 * rho) + a.seed)
            r = estimate_mi(x, y, config=cfg)
            rows.append({
                "d": d, "rho": rho, "true_mi": round(true, 4), "mine_mi": round(r.mi, 4),
                "mine_std": round(r.mi_std, 4), "abs_err": round(r.mi - true, 4),
                "rel_err": round((r.mi - true) / true, 3) if true > 0 else "",
                "mi_train": round(r.mi_train, 4), "n_pairs": a.n, "n_test": r.n_test, "steps": a.steps,
                "batch_size": a.batch_size, "best_step": r.best_step, "wall_s": round(r.wall_s, 2), "unit": "nats",
            })
            print(f"d={d:<3d} rho={rho:<4} true={true:7.4f}  MINE={r.mi:7.4f} +- {r.mi_std:.4f} nats  "
                  f"({r.wall_s:5.1f} s)", flush=True)
    out = Path(a.out)
    from harness.precision import machine_info

    (out / "bench").mkdir(parents=True, exist_ok=True)
    atomic_write_csv(out / "mine_gaussian.csv", FIELDS, rows)
    bench = {
        "what": "MINE (held-out DV, bias-corrected gradient) on correlated Gaussians",
        "config": cfg.__dict__ | {"n_pairs": a.n},
        "total_wall_s": round(time.perf_counter() - t_all, 1),
        "machine": {**machine_info(), "python": sys.version.split()[0], "threads": torch.get_num_threads()},
        "rows": rows,
    }
    tmp = out / "bench" / "mine_gaussian.json.tmp"
    tmp.write_text(json.dumps(bench, indent=1))
    os.replace(tmp, out / "bench" / "mine_gaussian.json")
    print()
    print("| d | rho | true I (nats) | MINE (nats) | error |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['d']} | {r['rho']} | {r['true_mi']:.4f} | {r['mine_mi']:.4f} ± {r['mine_std']:.4f} "
              f"| {r['abs_err']:+.4f} |")
    print(f"\nwrote {out / 'mine_gaussian.csv'} and {out / 'bench' / 'mine_gaussian.json'} "
          f"({bench['total_wall_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
