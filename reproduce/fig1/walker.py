"""Walker2d (gymnasium ``Walker2d-v5``) seen from a fixed tracking camera, for Fig. 1.

Why not gymnasium's own renderer: ``Walker2d-v5`` takes ``default_camera_config`` (distance,
azimuth, elevation, trackbodyid), but its offscreen viewer resets the camera to
``mjCAMERA_FREE`` on every render, and a free camera ignores ``trackbodyid``; the walker then
walks out of the picture after a few metres. So the env runs with ``render_mode=None`` and we
keep one ``mujoco.Renderer`` with an ``mjCAMERA_TRACKING`` camera built from the same four fields
(the camera follows the subtree centre of mass of ``trackbodyid``; body 1 is the torso, whose
subtree is the whole walker). One render per agent step, one renderer per env.

Camera convention (MuJoCo): the camera looks along (cos el cos az, cos el sin az, sin el) at the
tracked point. The walker moves along +x in the x-z plane, so az=90 is a side view, az=0 looks
from behind along the direction of travel (edge-on), el=-90 looks straight down.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

# Before mujoco is imported (lazily, in WalkerCam, so that plotting needs neither mujoco nor
# gymnasium); a value the user set wins.
os.environ.setdefault("MUJOCO_GL", "egl")

ENV_ID = "Walker2d-v5"
STATE_DIM = 17  # the policy observation of Walker2d-v5 (qpos without rootx, and qvel)
TRUE_STATE_DIM = 18  # qpos (9) + qvel (9): the "true state" S of Fig. 1
ACTION_DIM = 6


@dataclass(frozen=True)
class Viewpoint:
    """One fixed camera of Fig. 1 (MuJoCo free-camera angles, tracking the walker)."""

    name: str
    """Short id, used in run-directory names and the figure."""
    distance: float
    """Metres from the tracked point."""
    azimuth: float
    """Degrees; 90 = side view of the x-z plane of motion, 0 = from behind."""
    elevation: float
    """Degrees; negative looks down, -90 straight down, 0 horizontal."""
    trackbodyid: int = 1
    """Body whose subtree centre of mass the camera follows (1 = torso = whole walker)."""
    note: str = ""
    """Why this view is expected to be informative or poor."""

    def camera_config(self) -> dict[str, float]:
        """The four default_camera_config fields."""
        return {"distance": self.distance, "azimuth": self.azimuth, "elevation": self.elevation,
                "trackbodyid": self.trackbodyid}


# Ordered from the view we expect to carry most state information to the least.
VIEWPOINTS: tuple[Viewpoint, ...] = (
    Viewpoint("side_close", 2.5, 90.0, -10.0, note="side view filling the frame: every joint angle visible"),
    Viewpoint("side", 4.0, 90.0, -20.0, note="gymnasium's default Walker2d geometry (side, slightly above)"),
    Viewpoint("oblique", 4.0, 135.0, -25.0, note="three-quarter view: joint angles foreshortened"),
    Viewpoint("far", 15.0, 90.0, -20.0, note="side view from far away: the walker spans a few pixels"),
    Viewpoint("above", 4.0, 90.0, -90.0, note="straight down: heights and leg angles project onto a line"),
    Viewpoint("behind", 4.0, 0.0, -5.0, note="edge-on from behind: the plane of motion collapses, legs overlap"),
)
VIEWPOINTS_BY_NAME = {v.name: v for v in VIEWPOINTS}


class WalkerCam:
    """Walker2d-v5 plus a persistent 64x64 tracking camera.

    ``reset``/``step`` return the 17-d policy observation, the true state (qpos+qvel, 18-d) and,
    when ``render`` is on, the uint8 (3, H, W) image from the viewpoint.
    """

    def __init__(self, viewpoint: Viewpoint | None = None, *, size: int = 64, fast_render: bool = True,
                 max_episode_steps: int = 1000) -> None:
        import gymnasium as gym
        import mujoco

        self.env = gym.make(ENV_ID, max_episode_steps=max_episode_steps)
        self.model = self.env.unwrapped.model
        self.data = self.env.unwrapped.data
        self.viewpoint = viewpoint
        self.renderer: "mujoco.Renderer | None" = None
        if viewpoint is not None:
            self.renderer = mujoco.Renderer(self.model, size, size)
            if fast_render:  # ~8x cheaper on CPU (llvmpipe); see docs/fig1.md
                self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
                self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            cam.trackbodyid = viewpoint.trackbodyid
            cam.distance, cam.azimuth, cam.elevation = viewpoint.distance, viewpoint.azimuth, viewpoint.elevation
            self.camera = cam
        self.action_space = self.env.action_space

    def true_state(self) -> np.ndarray:
        """qpos + qvel (18,), float32."""
        return np.concatenate([self.data.qpos, self.data.qvel]).astype(np.float32)

    def image(self) -> np.ndarray | None:
        """The current frame, uint8 (3, H, W), or None without a viewpoint."""
        if self.renderer is None:
            return None
        self.renderer.update_scene(self.data, camera=self.camera)
        return np.ascontiguousarray(self.renderer.render().transpose(2, 0, 1))

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        obs, _ = self.env.reset(seed=seed)
        return obs.astype(np.float32), self.true_state(), self.image()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, float, bool, bool]:
        obs, r, term, trunc, _ = self.env.step(np.clip(action, -1.0, 1.0))
        return obs.astype(np.float32), self.true_state(), self.image(), float(r), bool(term), bool(trunc)

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
        self.env.close()

    def __enter__(self) -> "WalkerCam":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def viewpoint_strip(viewpoints: tuple[Viewpoint, ...] = VIEWPOINTS, *, seed: int = 0, steps: int = 12,
                    fast_render: bool = False) -> np.ndarray:
    """One HxW frame per viewpoint of the same walker pose, side by side (H, 6W, 3) uint8."""
    frames = []
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, ACTION_DIM))
    for vp in viewpoints:
        with WalkerCam(vp, fast_render=fast_render) as env:
            env.reset(seed=seed)
            for a in actions:
                env.step(a)
            frames.append(env.image().transpose(1, 2, 0))  # type: ignore[union-attr]
    return np.concatenate(frames, axis=1)
