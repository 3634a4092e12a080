"""Evaluation episodes (§5.1's protocol): the one loop the trainer's evaluations and `reproduce
rescore` share, under either camera protocol (RunConfig.eval_camera).

'learned': the sensory policy acts (deterministically), the paper's protocol. 'start': the camera
is held at the start pose (the sensory part of every action is zero, which the env applies as no
view change), what the release's evaluation measured. Each episode's env seed and the agent's
evaluation generator come from (run seed, episode index), so the same checkpoint scored twice gives
the same rows.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from harness.config import EVAL_CAMERAS

NO_POSE = np.full(3, np.nan)
"""The pose logged for an MJCF view, which has none (info['camera_pose'] is None there)."""


def camera_pose(info: dict) -> np.ndarray:
    """The step's free-camera pose (d, az, el), NaN for an MJCF view."""
    pose = info.get("camera_pose")
    return NO_POSE if pose is None else np.asarray(pose, np.float64)


@dataclass
class Evaluation:
    """What one evaluation's episodes produced."""

    returns: list[float]
    poses: list[np.ndarray]
    """The camera pose after every agent step of every episode."""
    finals: list[np.ndarray]
    """Each episode's final camera pose."""
    path: list[np.ndarray] = field(default_factory=list)
    """The first episode's camera path."""
    states: list[np.ndarray] = field(default_factory=list)
    """The first episode's physics states (after the reset and after each step)."""
    actions: list[np.ndarray] = field(default_factory=list)
    """The first episode's actions."""
    frames: list[np.ndarray] = field(default_factory=list)
    """Video frames of the first episode, where a frame function was given."""

    def row(self, step: int) -> dict[str, float]:
        """The eval.csv row of these episodes at env step `step` (without wall_s)."""
        pose, final = np.mean(self.poses, axis=0), np.mean(self.finals, axis=0)
        r = self.returns
        return {"step": step, "return": float(np.mean(r)), "return_std": float(np.std(r)),
                "return_min": float(np.min(r)), "return_max": float(np.max(r)), "episodes": len(r),
                "camera_d": pose[0], "camera_az": pose[1], "camera_el": pose[2],
                "final_camera_d": final[0], "final_camera_az": final[1], "final_camera_el": final[2]}


def evaluate(agent, env, seeds: list[int], camera: str = "learned", video_frame=None) -> Evaluation:
    """Deterministic episodes of `agent` on `env`, one per env seed in `seeds`, with the camera
    protocol `camera` ('learned' or 'start'); `video_frame(obs)` collects the first episode's frames."""
    if camera not in EVAL_CAMERAS:
        raise ValueError(f"eval camera {camera!r} is not one of {', '.join(EVAL_CAMERAS)}")
    motor_dim = env.unwrapped.motor_dim
    out = Evaluation([], [], [])
    for i, seed in enumerate(seeds):
        obs, info = env.reset(seed=seed)
        agent.begin_evaluation(seed)
        agent.begin_episode(obs, training=False)
        total, done, poses = 0.0, False, []
        if i == 0:
            out.states.append(info["state"])
        while not done:
            action = agent.act(obs, env.sensor_due, "eval")
            if camera == "start" and len(action) > motor_dim:
                action = action.copy()
                action[motor_dim:] = 0.0  # no view change: the camera stays where the reset put it
            obs, reward, terminated, truncated, info = env.step(action)
            agent.observe(obs, action, reward, info, training=False)
            total += reward
            poses.append(camera_pose(info))
            done = terminated or truncated
            if i == 0:
                out.states.append(info["state"])
                out.actions.append(action)
                if video_frame is not None:
                    out.frames.append(video_frame(obs))
        agent.end_episode(obs, training=False)
        if i == 0:
            out.path = poses[:]
        out.poses += poses
        out.returns.append(total)
        out.finals.append(camera_pose(info))
    return out
