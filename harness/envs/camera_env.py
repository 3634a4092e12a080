"""CameraEnv: a gymnasium.Env over a dm_control task with a spherical, agent-controlled camera.

Step order (active variant): if `sensor_due`, apply scale * a^s to the pose (out-of-bounds
handling) -> the motor action for action_repeat control steps (rewards summed) -> ONE render
with the current pose and the current look-at point -> obs. The frame returned by the step that
applied a^s is therefore already rendered from the new pose.
"""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from harness.envs.camera import FrameRenderer, SensoryCamera
from harness.envs.tasks import TaskSpec, check_bounds, check_pose, check_scale, floor_bounds, format_cameras

VARIANTS = ("active", "fixed", "multiview")


class CameraEnv(gym.Env):
    """See harness.envs.make_env for the arguments and docs/envs.md for the conventions."""

    metadata = {"render_modes": []}

    def __init__(self, spec: TaskSpec, variant: str = "active", seed: int = 0, *,
                 render_quality: str = "paper", image_size: int = 64,
                 sensor_every: int | None = None, sensor_scale=None,
                 out_of_bounds: str = "reset", camera: int | str | None = None,
                 camera_pose=None, bounds=None, d_min: float | None = None):
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}; got {variant!r}")
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"seed must be an int >= 0; got {seed!r}")
        if not isinstance(image_size, (int, np.integer)) or isinstance(image_size, bool) or image_size < 1:
            raise ValueError(f"image_size must be an int >= 1; got {image_size!r}")
        if camera is not None and variant != "fixed":
            raise ValueError(f"camera= picks the view of the 'fixed' variant; got variant {variant!r}")
        if camera is not None and camera_pose is not None:
            raise ValueError("give the fixed variant either camera= (an MJCF camera) or camera_pose=, not both")
        if camera_pose is not None and variant == "multiview":
            raise ValueError("camera_pose= does not apply to the 'multiview' variant (its views are in the task registry)")
        overrides = {}
        if sensor_every is not None:
            overrides["sensor_every"] = sensor_every
        if sensor_scale is not None:
            overrides["sensor_scale"] = check_scale(sensor_scale)
        if bounds is not None:
            overrides["bounds"] = tuple(tuple(float(x) for x in b) for b in bounds)
        if camera_pose is not None and variant == "active":
            overrides["start_pose"] = tuple(camera_pose)
        if d_min is not None:  # a distance floor: below it the camera is out of bounds
            if variant != "active":
                raise ValueError(f"d_min= applies to the 'active' variant; got variant {variant!r}")
            overrides["bounds"] = floor_bounds(overrides.get("bounds", spec.bounds), float(d_min),
                                               overrides.get("start_pose", spec.start_pose))
        if overrides:  # TaskSpec validates k >= 1, scale > 0, bounds order, start pose in bounds
            import dataclasses

            if "bounds" in overrides:
                check_bounds(overrides["bounds"])
            if "bounds" in overrides and "start_pose" not in overrides:
                check_pose(spec.start_pose, overrides["bounds"], f"task {spec.name!r}: start_pose")
            spec = dataclasses.replace(spec, **overrides)
        self.task = spec
        self.variant = variant
        self.render_quality = render_quality
        self.image_size = int(image_size)
        self._seed = int(seed)
        self._closed = False
        self._renderer = None
        self._extra: dict[int, FrameRenderer] = {}

        if spec.suite == "dmc":
            from harness.envs.dmc import load_dmc, reseed_dmc, substeps_dmc
            self._env = load_dmc(spec, self._seed)
            self._reseed, self.n_substeps = reseed_dmc, substeps_dmc(self._env)
        else:
            from harness.envs.jaco import load_jaco, reseed_jaco, substeps_jaco
            self._env = load_jaco(spec, self._seed)
            self._reseed, self.n_substeps = reseed_jaco, substeps_jaco(self._env)
        self.physics = self._env.physics
        self._model, self._data = self.physics.model.ptr, self.physics.data.ptr

        aspec = self._env.action_spec()
        self._act_lo = np.asarray(aspec.minimum, dtype=np.float64) * np.ones(aspec.shape)
        self._act_hi = np.asarray(aspec.maximum, dtype=np.float64) * np.ones(aspec.shape)
        self.motor_dim = int(aspec.shape[0])
        if self.motor_dim != spec.motor_dim:
            raise RuntimeError(f"{spec.name}: registry motor_dim {spec.motor_dim} != env's {self.motor_dim}")
        self.sensor_dim = 3 if variant == "active" else 0
        self.sensor_every = spec.sensor_every

        self._lookat_geom = self._resolve_lookat(spec.lookat)
        self._cam = SensoryCamera(spec.start_pose, spec.bounds, spec.sensor_scale, out_of_bounds)
        # The views rendered each step: None (the agent's camera) or [("free", pose) | ("mjcf", id)].
        if variant == "active":
            self._views = None
        elif variant == "fixed":
            if camera_pose is not None:
                self._views = [("free", np.asarray(check_pose(camera_pose, spec.bounds, "camera_pose")))]
            else:
                self._views = [self._resolve_view(spec.fixed_camera if camera is None else camera)]
        else:
            self._views = [self._resolve_view(v) for v in spec.multiview_cameras]
        # Built last so every argument is checked before a GL context exists.
        self._renderer = FrameRenderer(self._model, self.image_size, render_quality)

        channels = 3 * (len(self._views) if self._views else 1)
        self.observation_space = spaces.Dict({
            "pixels": spaces.Box(0, 255, (channels, self.image_size, self.image_size), np.uint8),
            "camera": spaces.Box(0.0, 1.0, (3,), np.float32),
        })
        self.action_space = spaces.Box(-1.0, 1.0, (self.motor_dim + self.sensor_dim,), np.float32)
        self.action_space.seed(self._seed)
        self._t = 0
        self._done = True
        self._seeded_once = False

    # ---- views and look-at -----------------------------------------------------------------
    def _resolve_lookat(self, lookat):
        if isinstance(lookat, str):
            kind, _, name = lookat.rpartition(":")  # 'torso' is a geom; 'body:cart', 'com:torso'
            self._lookat_kind = kind or "geom"
            if kind in ("body", "com"):
                if name not in {self._model.body(i).name for i in range(self._model.nbody)}:
                    raise ValueError(f"{self.task.name}: look-at body {name!r} not in the model")
                return self._model.body(name).id
            if kind:
                raise ValueError(f"{self.task.name}: lookat {lookat!r}: give a geom name, 'body:NAME', 'com:NAME' "
                                 "or 3 numbers")
            if lookat not in self._geom_names():
                raise ValueError(f"{self.task.name}: look-at geom {lookat!r} not in the model")
            return self._model.geom(lookat).id
        xyz = np.asarray(lookat, dtype=np.float64)
        if xyz.shape != (3,) or not np.all(np.isfinite(xyz)):
            raise ValueError(f"{self.task.name}: lookat must be a geom name or 3 finite numbers; got {lookat!r}")
        self._lookat_xyz = xyz
        return None

    def _geom_names(self):
        return {self._model.geom(i).name for i in range(self._model.ngeom)}

    def lookat(self) -> np.ndarray:
        """The current look-at point in world coordinates (tracks the geom, if the task has one)."""
        if self._lookat_geom is None:
            return self._lookat_xyz.copy()
        where = {"geom": self._data.geom_xpos, "body": self._data.xpos, "com": self._data.subtree_com}
        return where[self._lookat_kind][self._lookat_geom].copy()

    def _camera_id(self, camera) -> int:
        names = [self._model.cam(i).name for i in range(self._model.ncam)]
        if isinstance(camera, (int, np.integer)) and not isinstance(camera, bool):
            if 0 <= camera < len(names):
                return int(camera)
        elif isinstance(camera, str) and camera in names:
            return names.index(camera)
        raise ValueError(f"{self.task.name}: unknown MJCF camera {camera!r}; cameras: {format_cameras(names)}")

    def _resolve_view(self, view):
        if isinstance(view, tuple) and len(view) == 3:
            return ("free", np.asarray(check_pose(view, self.task.bounds, "view pose")))
        return ("mjcf", self._camera_id(view))

    @property
    def view_label(self) -> str:
        """The fixed views in words, for logs: "mjcf camera 0", "mjcf camera 0 + mjcf camera 1", a pose;
        "active" for the movable camera (whose pose the logs print instead)."""
        if self._views is None:
            return "active"
        return " + ".join(f"mjcf camera {v}" if kind == "mjcf" else "({:.2f}, {:.1f}, {:.1f})".format(*v)
                          for kind, v in self._views)

    # ---- gymnasium API ---------------------------------------------------------------------
    @property
    def sensor_due(self) -> bool:
        """True when the NEXT step() applies the sensory part of the action (t % k == 0)."""
        return self.sensor_dim > 0 and self._t % self.sensor_every == 0

    def reset(self, *, seed: int | None = None, options=None):
        """Start an episode; the camera goes back to the start pose. Returns (obs, info)."""
        self._check_open()
        if seed is not None and (not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0):
            raise ValueError(f"seed must be an int >= 0; got {seed!r}")
        super().reset(seed=seed)
        if seed is None and not self._seeded_once:
            seed = self._seed  # the first reset uses the constructor's seed
        if seed is not None:
            self._reseed(self._env, int(seed))
            self.action_space.seed(int(seed))
        self._seeded_once = True
        ts = self._env.reset()
        self._cam.reset()
        self._t = 0
        self._done = False
        info = self._info(applied=False, oob=False, discount=float(ts.discount if ts.discount is not None else 1.0))
        return self._obs(), info

    def step(self, action):
        """Apply one agent step; returns (obs, reward, terminated, truncated, info)."""
        self._check_open()
        if self._done:
            raise RuntimeError("step() called on a finished or never-reset episode; call reset() first")
        a = np.asarray(action, dtype=np.float64)
        n = self.motor_dim + self.sensor_dim
        if a.shape != (n,):
            raise ValueError(f"{self.task.name} ({self.variant}): action must have shape ({n},) = "
                             f"{self.motor_dim} motor + {self.sensor_dim} sensory; got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or inf: {a}")
        a = np.clip(a, -1.0, 1.0)  # exploration noise may leave [-1, 1]
        applied = oob = False
        delta = np.zeros(self.sensor_dim, np.float32)
        if self.sensor_due:
            before = self._cam.pose.copy()
            oob = self._cam.apply(a[self.motor_dim:])
            applied = True
            # The view change that happened, in action units: a^s itself unless the pose was reset or clipped.
            delta = ((self._cam.pose - before) / self._cam.scale).astype(np.float32)
        motor = self._act_lo + 0.5 * (a[:self.motor_dim] + 1.0) * (self._act_hi - self._act_lo)
        reward, discount, last = 0.0, 1.0, False
        for _ in range(self.task.action_repeat):
            ts = self._env.step(motor)
            reward += float(ts.reward or 0.0)
            discount = float(ts.discount if ts.discount is not None else 1.0)
            if ts.last():
                last = True
                break
        self._t += 1
        truncated = last or self._t >= self.task.episode_steps
        self._done = truncated
        obs = self._obs()
        return obs, reward, False, truncated, self._info(applied, oob, discount, delta)

    def _obs(self) -> dict:
        data, look = self._data, self.lookat()
        if self._views is None:
            pixels = self._renderer.free(data, self._cam.pose, look)
            cam = self._cam.normalise()
        else:
            frames = [self._renderer.free(data, v, look) if kind == "free" else self._renderer.fixed(data, v)
                      for kind, v in self._views]
            pixels = frames[0] if len(frames) == 1 else np.concatenate(frames, axis=0)
            kind, v = self._views[0]
            cam = self._cam.normalise(v) if kind == "free" else np.zeros(3, np.float32)
        return {"pixels": pixels, "camera": cam}

    def _info(self, applied: bool, oob: bool, discount: float, delta: np.ndarray | None = None) -> dict:
        if self._views is None:
            pose = self._cam.pose.copy()
        else:
            kind, v = self._views[0]
            # An MJCF view has no free-camera pose: None, not NaN (gymnasium's checks compare info, and NaN != NaN).
            pose = np.asarray(v, dtype=np.float64).copy() if kind == "free" else None
        return {
            "state": np.concatenate([self._data.qpos, self._data.qvel]).astype(np.float64),
            "camera_pose": pose,
            "sensor_applied": applied,
            "sensor_out_of_bounds": oob,
            # The sensory-episode terminal: only "reset" mode ends the sensory episode.
            "sensor_terminal": oob and self._cam.mode == "reset",
            "sensor_delta": np.zeros(self.sensor_dim, np.float32) if delta is None else delta,
            "discount": discount,
            "agent_step": self._t,
        }

    def render_view(self, pose=None, camera=None, size: int = 64) -> np.ndarray:
        """An extra (3, size, size) uint8 frame, e.g. for a third-person eval video.

        pose=(d, az, el): a free camera at the task's look-at (any finite pose, not only legal ones);
        camera: an MJCF camera id or name (a 3-tuple counts as a pose); neither: the agent's view. Uses its own
        renderer (same render quality), so neither the state nor the agent's renderer changes.
        """
        self._check_open()
        if isinstance(camera, tuple):  # a registry view given as a pose, e.g. a TaskSpec.fixed_camera
            if pose is not None:
                raise ValueError("render_view takes pose= or camera=, not both")
            pose, camera = camera, None
        if pose is not None and camera is not None:
            raise ValueError("render_view takes pose= or camera=, not both")
        if not isinstance(size, (int, np.integer)) or size < 1:
            raise ValueError(f"size must be an int >= 1; got {size!r}")
        r = self._extra.get(int(size))
        if r is None:
            r = self._extra[int(size)] = FrameRenderer(self._model, int(size), self.render_quality)
        if camera is not None:
            return r.fixed(self._data, self._camera_id(camera))
        if pose is None:
            if self._views is None:
                pose = self._cam.pose
            else:
                kind, v = self._views[0]
                if kind == "mjcf":
                    return r.fixed(self._data, v)
                pose = v
        p = tuple(float(x) for x in pose)
        if len(p) != 3 or not all(math.isfinite(x) for x in p) or p[0] < 0:
            raise ValueError(f"pose must be (d >= 0, az, el), finite; got {pose!r}")
        return r.free(self._data, p, self.lookat())

    def _check_open(self):
        if self._closed:
            raise RuntimeError("this env is closed")

    def close(self):
        """Free the renderers (GL contexts) and the simulator. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        for r in [self._renderer, *self._extra.values()]:
            if r is not None:
                r.close()
        self._extra.clear()
        try:
            self._env.close()
        except Exception:  # noqa: BLE001 - closing must not raise during teardown
            pass

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass

    def __repr__(self) -> str:
        return f"CameraEnv({self.task.name!r}, variant={self.variant!r}, k={self.sensor_every})"
