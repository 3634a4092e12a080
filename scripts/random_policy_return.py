"""Return of the uniform-random policy (camera held at the start pose) on the evaluation
episodes a MOSER run sees: the reference a learning claim is compared against.

    python scripts/random_policy_return.py walker_walk --episodes 10 [--seed 0]
"""
from __future__ import annotations

import argparse
import json

import numpy as np

from harness.envs import make_env
from harness.trainer import episode_seed


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("task")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0, help="the run seed whose evaluation episodes to replay")
    p.add_argument("--render-quality", default="fast")
    args = p.parse_args()
    env = make_env(args.task, "active", seed=args.seed + 10_000, render_quality=args.render_quality)
    rng = np.random.default_rng(args.seed)
    returns = []
    for i in range(args.episodes):
        env.reset(seed=episode_seed(args.seed, i, evaluation=True))
        total, done = 0.0, False
        while not done:
            action = np.concatenate([rng.uniform(-1, 1, env.motor_dim), np.zeros(3)]).astype(np.float32)
            _, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
        returns.append(total)
    env.close()
    print(json.dumps({"task": args.task, "episodes": args.episodes, "mean": float(np.mean(returns)),
                      "std": float(np.std(returns)), "returns": [round(r, 1) for r in returns]}))


if __name__ == "__main__":
    main()
