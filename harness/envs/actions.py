"""The active-vision action convention of elicassion/active-gym (used by SUGARL): a gymnasium Dict
action {"motor_action": Box, "sensory_action": Box} instead of the camera env's one flat Box.

    env = make_env("walker_walk", "active", action_format="dict")   # or DictActions(make_env(...))
    env.step({"motor_action": np.zeros(6), "sensory_action": np.zeros(3)})

The wrapper only joins the two parts into the flat action [motor, sensory] that the env takes, so a
Dict action and its flat equivalent give the same step (tests/test_envs_gym.py).
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

ACTION_FORMATS = ("flat", "dict")
KEYS = ("motor_action", "sensory_action")


class DictActions(gym.ActionWrapper):
    """A camera env (active or fovea variant) whose action is {"motor_action", "sensory_action"}."""

    def __init__(self, env):
        super().__init__(env)
        base = env.unwrapped
        self.motor_dim, self.sensor_dim = int(base.motor_dim), int(base.sensor_dim)
        if self.sensor_dim == 0:
            raise ValueError(f"action_format='dict' needs a sensory action (the active or fovea variant); "
                             f"the {base.variant!r} variant has none")
        self.action_space = spaces.Dict({
            "motor_action": spaces.Box(-1.0, 1.0, (self.motor_dim,), np.float32),
            "sensory_action": spaces.Box(-1.0, 1.0, (self.sensor_dim,), np.float32),
        })
        self.action_space.seed(int(base._seed))  # noqa: SLF001 - the same seed as the flat space

    def reset(self, *, seed=None, options=None):
        """The env's reset; a seed reseeds the Dict action space too, as the env does its own."""
        if seed is not None:
            self.action_space.seed(int(seed))
        return self.env.reset(seed=seed, options=options)

    def action(self, action) -> np.ndarray:
        """{"motor_action", "sensory_action"} -> the flat [motor, sensory] action of the env."""
        if not isinstance(action, dict) or set(action) != set(KEYS):
            got = sorted(action) if isinstance(action, dict) else type(action).__name__
            raise ValueError(f"a dict action needs exactly the keys {KEYS}; got {got}")
        parts = [np.asarray(action[k], dtype=np.float64).reshape(-1) for k in KEYS]
        for key, part, size in zip(KEYS, parts, (self.motor_dim, self.sensor_dim)):
            if part.shape != (size,):
                raise ValueError(f"{key} must have shape ({size},); got {part.shape}")
        return np.concatenate(parts)

    @property
    def sensor_due(self) -> bool:
        """As the env's: True when the next step applies the sensory action."""
        return self.env.unwrapped.sensor_due


def split_action(flat, motor_dim: int) -> dict[str, np.ndarray]:
    """The Dict action of a flat one: the inverse of DictActions.action."""
    flat = np.asarray(flat)
    return {"motor_action": flat[:motor_dim], "sensory_action": flat[motor_dim:]}
