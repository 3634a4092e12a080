"""The spherical camera: pose bookkeeping, geometry and one persistent renderer.

Convention (MuJoCo's free camera, angles in degrees):
    forward  = (cos el cos az, cos el sin az, sin el)
    position = lookat - d * forward
    up       = (-sin el cos az, -sin el sin az, cos el)      right = forward x up
So az=90, el=-45 looks along +y from the -y side, 45 degrees above the look-at point; az=0 looks
along +x (from behind a DMC runner); el<0 is above the look-at point, el>0 below it.

The pose logic (SensoryCamera, project) is pure numpy. FrameRenderer imports mujoco when built.
"""
from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from harness.envs.tasks import Bounds, Pose, check_pose, check_scale

OUT_OF_BOUNDS_MODES = ("reset", "clip")
RENDER_QUALITIES = ("paper", "paper-1k", "fast")
MAX_FRAME_SIZE = 8192
"""Largest frame side asked of the renderer: offscreen framebuffers stop at 8192-16384 px on most GL
implementations, and a larger request fails inside GL with a message that reads like a MUJOCO_GL
problem (a 100000 px request does on this machine's EGL)."""
PAPER_1K_SHADOW = 1024
"""Shadow-map side (texels) of "paper-1k"; the DMC models ask for 2048, Jaco for 4096."""


def camera_basis(azimuth: float, elevation: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, up, right) unit vectors of a free camera at (azimuth, elevation) in degrees."""
    az, el = np.deg2rad(azimuth), np.deg2rad(elevation)
    fwd = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    up = np.array([-np.sin(el) * np.cos(az), -np.sin(el) * np.sin(az), np.cos(el)])
    return fwd, up, np.cross(fwd, up)


def camera_position(pose, lookat) -> np.ndarray:
    """World position of the free camera at pose (d, az, el) looking at `lookat`."""
    d, az, el = pose
    return np.asarray(lookat, dtype=np.float64) - d * camera_basis(az, el)[0]


def project(point, pose, lookat, fovy: float = 45.0, size: int = 64) -> tuple[float, float]:
    """Pixel coordinates (u right, v down; (0, 0) is the top-left corner of the top-left pixel)
    of a world point seen by the free camera; a square image of `size` pixels, vertical field
    of view `fovy` degrees. Used by the tests to check the convention against MuJoCo."""
    fwd, up, right = camera_basis(pose[1], pose[2])
    rel = np.asarray(point, dtype=np.float64) - camera_position(pose, lookat)
    depth = rel @ fwd
    if depth <= 0:
        raise ValueError("point is behind the camera")
    focal = 0.5 * size / np.tan(np.deg2rad(fovy) / 2)
    return 0.5 * size + focal * (rel @ right) / depth, 0.5 * size - focal * (rel @ up) / depth


class SensoryCamera:
    """The agent-controlled (d, az, el) pose: start pose, bounds, scaled deltas, normalisation.

    out_of_bounds="reset" (the release's behaviour, our default): a delta that leaves the box puts
    the camera back at the start pose; "clip": the pose is clipped to the box. Either way
    `apply` returns True when the unclipped pose left the box.
    """

    def __init__(self, start_pose: Pose, bounds: Bounds, scale: float | tuple[float, float, float] = 1.0,
                 out_of_bounds: str = "reset"):
        if out_of_bounds not in OUT_OF_BOUNDS_MODES:
            raise ValueError(f"out_of_bounds must be one of {OUT_OF_BOUNDS_MODES}; got {out_of_bounds!r}")
        scale = check_scale(scale, "sensor scale")
        self.bounds = np.asarray(bounds, dtype=np.float64)          # (3, 2)
        self.start = np.asarray(check_pose(start_pose, bounds, "start pose"), dtype=np.float64)
        # One number for all axes (the release) or (distance units, degrees, degrees).
        self.scale = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,)).copy()
        self.mode = out_of_bounds
        self.pose = self.start.copy()

    def reset(self) -> None:
        """Back to the start pose."""
        self.pose = self.start.copy()

    def apply(self, delta) -> bool:
        """Add scale * delta (delta in [-1, 1]^3, scaled per axis) to the pose; return True if it left the box."""
        new = self.pose + self.scale * np.asarray(delta, dtype=np.float64)
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        out = bool(np.any(new < lo) or np.any(new > hi))
        if not out:
            self.pose = new
        elif self.mode == "reset":
            self.pose = self.start.copy()
        else:
            self.pose = np.clip(new, lo, hi)
        return out

    def normalise(self, pose=None) -> np.ndarray:
        """Min-max normalised pose in [0, 1]^3 (float32)."""
        p = self.pose if pose is None else np.asarray(pose, dtype=np.float64)
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        return np.clip((p - lo) / (hi - lo), 0.0, 1.0).astype(np.float32)


def _use_egl_if_asked(mujoco) -> None:
    """If MUJOCO_GL=egl but mujoco was imported before it was set (so MuJoCo chose GLFW, which
    fails headless), point MuJoCo's renderer at its EGL context instead. Best effort: on any
    surprise (another mujoco layout) it changes nothing and the Renderer error explains."""
    import os
    import sys

    if os.environ.get("MUJOCO_GL", "").strip().lower() != "egl" or not sys.platform.startswith("linux"):
        return
    try:
        from mujoco.rendering.classic import gl_context

        current = getattr(gl_context, "GLContext", None)
        if current is None or not current.__module__.startswith("mujoco.egl"):
            from mujoco.egl import GLContext

            gl_context.GLContext = GLContext
    except Exception:  # noqa: BLE001 - leave MuJoCo as it is
        pass


@contextmanager
def shadow_map_for(model, quality: str):
    """Around making a GL context (mujoco.Renderer): the shadow-map size `quality` renders with.

    MuJoCo reads model.vis.quality.shadowsize once, when the context is made; the model gets its
    own value back afterwards, so other renderers of the same model are not affected.
    """
    asked = model.vis.quality.shadowsize
    if quality == "paper-1k":
        model.vis.quality.shadowsize = min(asked, PAPER_1K_SHADOW)
    try:
        yield
    finally:
        model.vis.quality.shadowsize = asked


def quality_renderer(model, size: int, quality: str):
    """A mujoco.Renderer(model, size, size) that draws `quality`'s scene (see FrameRenderer).

    The one place a render quality becomes GL settings: the env's renderer and the benchmark's
    raw-physics floor (scripts/bench_env.py) both build theirs here, so they draw the same scene.
    """
    import mujoco

    with shadow_map_for(model, quality):
        renderer = mujoco.Renderer(model, size, size)
    if quality == "fast":
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    return renderer


class FrameRenderer:
    """One mujoco.Renderer + one free MjvCamera, built once and reused for every frame.

    quality "paper": the model's default scene (shadows, reflections, skybox), the look of the
    release's MovableCamera frames (bit-identical); "paper-1k": the same scene with a shadow map
    of 1024^2 texels (a 64x64 frame cannot show the 2048^2 or 4096^2 map the models ask for, and
    on a software GL the shadow pass is most of a frame's cost; scripts/bench_env.py measures how
    far its frames are from "paper"'s); "fast": shadows and reflections off.
    """

    def __init__(self, model, size: int = 64, quality: str = "paper"):
        import mujoco

        if quality not in RENDER_QUALITIES:
            raise ValueError(f"render_quality must be one of {RENDER_QUALITIES}; got {quality!r}")
        if not isinstance(size, (int, np.integer)) or size < 1:
            raise ValueError(f"image size must be a positive int; got {size!r}")
        if size > MAX_FRAME_SIZE:
            raise ValueError(f"image size {size} is above {MAX_FRAME_SIZE} px, where offscreen GL framebuffers "
                             "stop on most renderers; ask for a smaller frame")
        # The offscreen buffer must hold the frame; growing it only affects offscreen rendering.
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, int(size))
        model.vis.global_.offheight = max(model.vis.global_.offheight, int(size))
        self._mujoco = mujoco
        self._model = model
        self.size = int(size)
        self.quality = quality
        _use_egl_if_asked(mujoco)
        try:
            self._renderer = quality_renderer(model, self.size, quality)
        except Exception as err:  # noqa: BLE001 - add the usual cause to MuJoCo's terse GL errors
            import os

            raise RuntimeError(
                f"could not create a MuJoCo OpenGL context ({type(err).__name__}: {err}). "
                "MuJoCo picks its GL backend when it is first imported: set MUJOCO_GL=egl (headless) "
                "in the environment, or import harness.envs before mujoco/dm_control "
                f"(MUJOCO_GL here: {os.environ.get('MUJOCO_GL')!r}; a value set after mujoco was "
                "imported has no effect)") from err
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE

    def free(self, data, pose, lookat) -> np.ndarray:
        """(3, H, W) uint8 frame of the free camera at pose (d, az, el) looking at `lookat`."""
        cam = self._cam
        cam.lookat[:] = lookat
        cam.distance, cam.azimuth, cam.elevation = (float(x) for x in pose)
        self._renderer.update_scene(data, camera=cam)
        return self._chw(self._renderer.render())

    def fixed(self, data, camera_id: int) -> np.ndarray:
        """(3, H, W) uint8 frame of the MJCF camera `camera_id`."""
        self._renderer.update_scene(data, camera=int(camera_id))
        return self._chw(self._renderer.render())

    @staticmethod
    def _chw(img: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(img.transpose(2, 0, 1))

    def close(self) -> None:
        """Free the GL context (call before exit so EGL stays quiet)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
