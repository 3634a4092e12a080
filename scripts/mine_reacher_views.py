"""I(image; state) of DMC reacher_easy from above vs edge-on, measured with MINE.

The reacher moves in the horizontal plane, so a camera looking straight down (el=-90) sees both
joint angles, while an edge-on camera (el=0) sees the arm as a line segment. Both views get the
*same* trajectories: same env seeds and the same uniform-random actions (state coverage matters
here, not the policy), so the two data sets share their states and differ only in the images.
S is ``info["state"]`` (qpos + qvel of the two joints).

    python scripts/mine_reacher_views.py                       # above vs edge-on, 4000 pairs each
    python scripts/mine_reacher_views.py --seeds 0 1 --samples 2000

Prints a table and writes results/mine_reacher_views.csv (plus results/bench/mine_reacher_views.json).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from harness.envs import make_env
from harness.envs.camera import RENDER_QUALITIES
from harness.rundir import atomic_write_csv
from harness.mine import MineConfig, estimate_mi

VIEWS = {
    "above": (1.0, 90.0, -90.0),   # looks straight down on the arena: the informative view
    "edge_on": (1.0, 90.0, 0.0),   # horizontal, in the arm's plane: links project onto a line
}
FIELDS = ["view", "distance", "azimuth", "elevation", "seed", "mi", "mi_std", "mi_train", "mi_unit",
          "n_samples", "n_test", "best_step", "collect_s", "mine_s", "render_quality"]


def collect(pose: tuple[float, float, float], *, samples: int, episode_steps: int, seed: int,
            render_quality: str) -> tuple[np.ndarray, np.ndarray]:
    """Images (N, 3, 64, 64) uint8 and states (N, 4) from random-action episodes at one pose."""
    env = make_env("reacher_easy", variant="fixed", seed=seed, camera_pose=pose, render_quality=render_quality)
    rng = np.random.default_rng(seed)
    imgs, states = [], []
    ep = 0
    try:
        while len(imgs) < samples:
            obs, info = env.reset(seed=seed * 10_000 + ep)  # new arm start and target per episode
            for _ in range(episode_steps):
                imgs.append(obs["pixels"])
                states.append(np.asarray(info["state"], np.float32))
                if len(imgs) >= samples:
                    break
                a = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
                obs, _, term, trunc, info = env.step(a)
                if term or trunc:
                    break
            ep += 1
    finally:
        env.close()
    return np.stack(imgs), np.stack(states)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--samples", type=int, default=4000, help="(image, state) pairs per view")
    p.add_argument("--episode-steps", type=int, default=200, help="steps per random-action episode")
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--steps", type=int, default=1500, help="MINE steps")
    p.add_argument("--batch-size", type=int, default=128)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--render-quality", default="paper", choices=RENDER_QUALITIES)
    p.add_argument("--device", default="auto")
    p.add_argument("--out", default="results")
    a = p.parse_args(argv)

    # The image settings of reproduce fig1's small preset (bounded critic: see docs/fig1.md).
    cfg = MineConfig(steps=a.steps, batch_size=a.batch_size, lr=a.lr, eval_every=100, weight_decay=1e-4,
                     t_bound=5.0, device=a.device)
    rows = []
    for seed in a.seeds:
        for view, pose in VIEWS.items():
            t0 = time.perf_counter()
            x, s = collect(pose, samples=a.samples, episode_steps=a.episode_steps, seed=seed,
                           render_quality=a.render_quality)
            t_collect = time.perf_counter() - t0
            print(f"{view:8s} seed {seed}: {len(x)} pairs collected in {t_collect:.0f} s; fitting MINE", flush=True)
            r = estimate_mi(x, s, config=cfg, seed=seed)
            rows.append({"view": view, "distance": pose[0], "azimuth": pose[1], "elevation": pose[2], "seed": seed,
                         "mi": round(r.mi, 4), "mi_std": round(r.mi_std, 4), "mi_train": round(r.mi_train, 4),
                         "mi_unit": "nats", "n_samples": len(x), "n_test": r.n_test, "best_step": r.best_step,
                         "collect_s": round(t_collect, 1), "mine_s": round(r.wall_s, 1),
                         "render_quality": a.render_quality})
            print(f"{view:8s} seed {seed}: I(O;S) = {r.mi:.3f} +- {r.mi_std:.3f} nats "
                  f"(train {r.mi_train:.3f}; {r.wall_s:.0f} s)", flush=True)
    out = Path(a.out)
    (out / "bench").mkdir(parents=True, exist_ok=True)
    atomic_write_csv(out / "mine_reacher_views.csv", FIELDS, rows)
    tmp = out / "bench" / "mine_reacher_views.json.tmp"
    from harness.precision import machine_info

    tmp.write_text(json.dumps({"machine": machine_info(), "config": cfg.__dict__, "samples": a.samples, "episode_steps": a.episode_steps,
                               "rows": rows}, indent=1))
    os.replace(tmp, out / "bench" / "mine_reacher_views.json")
    print("\n| view | (d, az, el) | seed | I(O;S) nats | pairs |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['view']} | ({r['distance']}, {r['azimuth']}, {r['elevation']}) | {r['seed']} | "
              f"{r['mi']:.3f} ± {r['mi_std']:.3f} | {r['n_samples']} |")
    print(f"\nwrote {out / 'mine_reacher_views.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
