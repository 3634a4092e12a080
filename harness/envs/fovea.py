"""FovealEnv: SUGARL's sensory setting (§5.1's SUGARL baseline): a fovea on the fixed camera.

The camera never moves. The sensory action moves a square crop window (the fovea) over the task's
fixed-camera frame and everything outside it is zeroed, as active-gym's `FixedFovealEnv` with
`mask_out=True` (elicassion/active-gym active_gym/fov_env.py), which SUGARL's DMC agent uses
(elicassion/sugarl agent/drqv2_dmc_sugarl.py). Per agent step, in this order:

    1. the motor action for action_repeat control steps (rewards summed), one render;
    2. the sensory action a^s in [-1, 1]^2 moves the fovea (rows, then columns):
         relative  each axis to {-1, 0, +1} at threshold 0.5, times (obs_size - fov_size) // 4 px
         absolute  loc = rint((a^s + 1) / 2 * (obs_size - fov_size))
       and the location is clipped to the frame (top-left corner in [0, obs_size - fov_size]);
    3. the frame stack [f_{t-2}, f_{t-1}, f_t] (zeros before the episode's first frame) is masked
       outside the fovea at its new location: S_t;
    4. the observation is the persistence-of-vision memory max(S_t, S_{t-1}, S_{t-2}) over the
       episode so far (sugarl common/pvm_buffer.py, mode stack_max).

Frames are the fixed camera's, at obs_size x obs_size, grey by default: SUGARL's env converts the
RGB render with OpenCV's COLOR_BGR2GRAY, so its weights are 0.114 R + 0.587 G + 0.299 B (kept).
The fovea starts at the top-left corner each episode (fov_init_loc 0). The sensory action applies
on every step (SUGARL has no sensory period). Observation: {"pixels": (frame_stack * C, S, S)
uint8, "camera": zeros(3)}; info["fovea_loc"] is the (row, col) of the fovea's top-left corner.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces

FOVEA_MODES = ("relative", "absolute")
RELATIVE_STEPS = 4
"""A relative move is (obs_size - fov_size) // RELATIVE_STEPS px per axis (sugarl's
--sensory-action-x-size / -y-size, both 4)."""
_GREY_WEIGHTS = np.array([0.114, 0.587, 0.299])  # OpenCV BGR2GRAY applied to an RGB frame (R, G, B)


@dataclass(frozen=True)
class FoveaSettings:
    """The fovea variant's settings, with SUGARL's DMC defaults (agent/drqv2_dmc_sugarl.py argparse)."""

    size: int = 50
    """Side of the square fovea in pixels (--fov-size; scripts/dmc_20.sh, dmc_30.sh, dmc_50.sh run 20, 30, 50)."""
    mode: str = "relative"
    """'relative' (--sensory-action-mode default: discrete shifts) or 'absolute' (a^s is the location)."""
    obs_size: int = 84
    """Side of the fixed-camera frame (OBSERVATION_SIZE = (84, 84))."""
    grey: bool = True
    """Grey frames (active-gym DMCEnvArgs grey=True); False keeps RGB (3 channels a frame)."""
    frame_stack: int = 3
    """Frames per observation (--frame-stack 3)."""
    pvm_stack: int = 3
    """Masked stacks merged by element-wise max (--pvm-stack 3)."""


def fovea_pixel_shape(settings: FoveaSettings) -> tuple[int, int, int]:
    """The fovea variant's observation: frame_stack frames of 1 (grey) or 3 channels, obs_size square."""
    return ((1 if settings.grey else 3) * settings.frame_stack, settings.obs_size, settings.obs_size)


def check_fovea(settings: FoveaSettings) -> FoveaSettings:
    """Refuse an invalid fovea before anything is built; returns the settings unchanged."""
    def positive_int(name: str, value, low: int = 1) -> None:
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < low:
            raise ValueError(f"fovea.{name} must be an int >= {low}; got {value!r}")

    positive_int("obs_size", settings.obs_size, 8)
    positive_int("size", settings.size)
    if settings.size >= settings.obs_size:
        raise ValueError(f"fovea.size {settings.size} must be smaller than the frame (fovea.obs_size "
                         f"{settings.obs_size}): a fovea covering the whole frame is the fixed camera (--method drq)")
    if settings.mode not in FOVEA_MODES:
        raise ValueError(f"fovea.mode must be one of {FOVEA_MODES}; got {settings.mode!r}")
    if not isinstance(settings.grey, bool):
        raise ValueError(f"fovea.grey must be true or false; got {settings.grey!r}")
    positive_int("frame_stack", settings.frame_stack)
    positive_int("pvm_stack", settings.pvm_stack)
    return settings


def move_fovea(loc: np.ndarray, action: np.ndarray, mode: str, obs_size: int, fov_size: int) -> np.ndarray:
    """The fovea's new top-left (row, col) after sensory action `action` in [-1, 1]^2 (module docstring)."""
    room = obs_size - fov_size
    a = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
    if mode == "absolute":
        new = np.rint((a + 1.0) / 2.0 * room)
    else:
        step = room // RELATIVE_STEPS
        new = np.asarray(loc) + np.where(a > 0.5, 1, np.where(a < -0.5, -1, 0)) * step
    return np.clip(new, 0, room).astype(np.int64)


def mask_outside(frames: np.ndarray, loc: np.ndarray, fov_size: int) -> np.ndarray:
    """`frames` (..., H, W) with every pixel outside the fov_size square at `loc` set to 0."""
    out = np.zeros_like(frames)
    r, c = int(loc[0]), int(loc[1])
    out[..., r:r + fov_size, c:c + fov_size] = frames[..., r:r + fov_size, c:c + fov_size]
    return out


def to_grey(rgb: np.ndarray) -> np.ndarray:
    """(3, H, W) uint8 RGB -> (1, H, W) uint8 with SUGARL's (BGR2GRAY-on-RGB) weights."""
    grey = np.tensordot(_GREY_WEIGHTS, rgb.astype(np.float64), axes=(0, 0))
    return np.clip(np.rint(grey), 0, 255).astype(np.uint8)[None]


class FovealEnv(gym.Env):
    """A fovea over a fixed-camera CameraEnv (see the module docstring); built by make_env(..., 'fovea')."""

    metadata = {"render_modes": []}

    def __init__(self, base, settings: FoveaSettings):
        self.base, self.settings = base, check_fovea(settings)
        self.task, self.motor_dim, self.sensor_dim, self.sensor_every = base.task, base.motor_dim, 2, 1
        self.variant = "fovea"
        self.observation_space = spaces.Dict({
            "pixels": spaces.Box(0, 255, fovea_pixel_shape(settings), np.uint8),
            "camera": spaces.Box(0.0, 1.0, (3,), np.float32),
        })
        self.action_space = spaces.Box(-1.0, 1.0, (self.motor_dim + 2,), np.float32)
        self._seed = base._seed
        self.action_space.seed(self._seed)
        self.loc = np.zeros(2, np.int64)
        self._frames: deque = deque(maxlen=settings.frame_stack)
        self._pvm: deque = deque(maxlen=settings.pvm_stack)

    @property
    def sensor_due(self) -> bool:
        """Every step moves the fovea."""
        return True

    @property
    def view_label(self) -> str:
        return f"fovea {self.settings.size}px on {self.base.view_label}"

    def _frame(self, pixels: np.ndarray) -> np.ndarray:
        return to_grey(pixels) if self.settings.grey else pixels

    def _observe(self, pixels: np.ndarray) -> dict:
        self._frames.append(self._frame(pixels))
        self._pvm.append(mask_outside(np.concatenate(list(self._frames)), self.loc, self.settings.size))
        return {"pixels": np.maximum.reduce(list(self._pvm)), "camera": np.zeros(3, np.float32)}

    def _info(self, info: dict) -> dict:
        return {**info, "fovea_loc": self.loc.copy(), "sensor_applied": True, "sensor_out_of_bounds": False,
                "sensor_terminal": False, "sensor_delta": np.zeros(2, np.float32)}

    def reset(self, *, seed: int | None = None, options=None):
        """Start an episode: the fovea at the top-left corner, empty frame stack and PVM."""
        super().reset(seed=seed)  # gymnasium's np_random, as the API asks (the fovea itself draws nothing)
        obs, info = self.base.reset(seed=seed, options=options)
        if seed is not None:
            self.action_space.seed(int(seed))
        self.loc = np.zeros(2, np.int64)
        self._frames.clear()
        self._pvm.clear()
        blank = np.zeros_like(self._frame(obs["pixels"]))
        for _ in range(self.settings.frame_stack - 1):  # active-gym fills the stack with zeros
            self._frames.append(blank)
        return self._observe(obs["pixels"]), self._info(info)

    def step(self, action):
        """Motor action, one render, then the fovea moves and masks the new frame stack."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.motor_dim + 2,):
            raise ValueError(f"{self.task.name} (fovea): action must have shape ({self.motor_dim + 2},) = "
                             f"{self.motor_dim} motor + 2 fovea; got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or inf: {a}")
        obs, reward, terminated, truncated, info = self.base.step(a[:self.motor_dim])
        before = self.loc.copy()
        self.loc = move_fovea(self.loc, a[self.motor_dim:], self.settings.mode, self.settings.obs_size, self.settings.size)
        info = self._info(info)
        info["sensor_delta"] = (self.loc - before).astype(np.float32)
        return self._observe(obs["pixels"]), reward, terminated, truncated, info

    def render_view(self, pose=None, camera=None, size: int = 64) -> np.ndarray:
        """An extra full frame (no fovea), as CameraEnv.render_view."""
        return self.base.render_view(pose=pose, camera=camera, size=size)

    def close(self):
        self.base.close()

    def __repr__(self) -> str:
        s = self.settings
        return f"FovealEnv({self.task.name!r}, size={s.size}, mode={s.mode!r}, obs={s.obs_size})"
