"""What MOSER's sensory SAC was rewarded with: the structure of the rewards in a run's sensory replay.

Each row of the sensory replay (moser/sensory_sac.py) is one sensory block: the camera state
before it, the sensory action, and r^s as the world model of that moment scored it. Rows are
stored in collection order, `blocks_per_episode` to an episode. `reward_structure` splits the
reward variance into a between-episode part (the episode's mean reward, which moves as the world
model trains) and a within-episode part (what the camera pose can change within one model's
lifetime), and correlates the within-episode part with each pose coordinate. `reproduce viewmap`
reports it beside the maps (docs/viewpoints.md).
"""
from __future__ import annotations

import numpy as np

POSE_AXES = ("d", "az", "el")


def reward_structure(replay: dict, blocks_per_episode: int) -> dict | None:
    """Variance shares and within-episode correlations of a sensory replay's rewards.

    replay: the SensoryReplay state ({'size', 'data': {'obs', 'reward', ...}}); obs is the
    min-max normalised camera pose before the block. Only whole episodes count. Returns None
    when the replay holds fewer than two whole episodes.
    between_share = var(episode means) / var(reward); within_share = 1 - between_share;
    within_corr[axis] = Pearson correlation of (reward - its episode mean) with
    (pose[axis] - its episode mean); between_corr[axis] = that of the episode means (a camera that
    drifts while the model, and so the reward, improves makes this large without the pose
    mattering); nan where either side does not vary.
    """
    size = int(replay["size"])
    episodes = size // blocks_per_episode
    if episodes < 2:
        return None
    n = episodes * blocks_per_episode
    reward = np.asarray(replay["data"]["reward"][:n], np.float64).reshape(episodes, blocks_per_episode)
    pose = np.asarray(replay["data"]["obs"][:n], np.float64).reshape(episodes, blocks_per_episode, -1)
    total = reward.var()
    means = reward.mean(1, keepdims=True)
    between = float(means.var() / total) if total > 0 else float("nan")
    r_res = (reward - means).ravel()
    p_res = (pose - pose.mean(1, keepdims=True)).reshape(n, -1)
    pose_means = pose.mean(1)
    corr, between_corr = {}, {}
    for i, axis in enumerate(POSE_AXES):
        corr[axis] = _pearson(p_res[:, i], r_res)
        between_corr[axis] = _pearson(pose_means[:, i], means.ravel())
    first, last = reward[0].mean(), reward[-1].mean()
    return {"blocks": n, "episodes": episodes, "blocks_per_episode": blocks_per_episode,
            "reward_std": float(np.sqrt(total)), "between_share": between, "within_share": 1 - between,
            "within_corr": corr, "between_corr": between_corr, "first_episode_mean": float(first), "last_episode_mean": float(last)}


def _pearson(x: np.ndarray, y: np.ndarray) -> float:
    return float(np.corrcoef(x, y)[0, 1]) if x.std() > 0 and y.std() > 0 else float("nan")


def describe(structure: dict) -> str:
    """One line for the console."""
    c, b = structure["within_corr"], structure["between_corr"]
    return (f"sensory replay: {structure['episodes']} episodes x {structure['blocks_per_episode']} blocks; "
            f"r^s episode mean {structure['first_episode_mean']:.3g} (first) -> {structure['last_episode_mean']:.3g} "
            f"(last); {100 * structure['between_share']:.0f}% of its variance is between episodes; "
            f"within an episode r^s correlates with d {c['d']:+.2f}, az {c['az']:+.2f}, el {c['el']:+.2f}; "
            f"episode means with d {b['d']:+.2f}, az {b['az']:+.2f}, el {b['el']:+.2f}")
