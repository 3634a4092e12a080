"""The fovea variant (harness/envs/fovea.py), SUGARL's sensory setting: the fovea's moves, the mask,
the frame stack and the PVM max, checked on frames whose pixels encode their coordinates and time;
SUGARL's grey weights; refusals before anything is built; and the real env's fixed-camera frame."""
from __future__ import annotations

import numpy as np
import pytest

from harness.envs import make_env
from harness.envs.fovea import FoveaSettings, FovealEnv, mask_outside, move_fovea, to_grey


def test_relative_moves_are_quarter_room_steps_clipped_to_the_frame():
    # obs 84, fovea 50: room 34, a relative step is 34 // 4 = 8 px; rows first, then columns.
    loc = np.array([0, 0])
    assert move_fovea(loc, [0.7, -0.7], "relative", 84, 50).tolist() == [8, 0]  # column move clipped at 0
    assert move_fovea(loc, [0.5, 0.51], "relative", 84, 50).tolist() == [0, 8]  # 0.5 is not past the threshold
    assert move_fovea(np.array([32, 30]), [1, 1], "relative", 84, 50).tolist() == [34, 34]  # clipped at the room
    assert move_fovea(np.array([16, 16]), [-0.9, 0.2], "relative", 84, 50).tolist() == [8, 16]
    # A different size: obs 48, fovea 30 -> room 18, step 4.
    assert move_fovea(np.array([4, 4]), [1, -1], "relative", 48, 30).tolist() == [8, 0]


def test_absolute_mode_maps_the_action_onto_the_room():
    assert move_fovea(np.array([5, 5]), [-1, 1], "absolute", 84, 50).tolist() == [0, 34]
    assert move_fovea(np.array([5, 5]), [0, 0.5], "absolute", 84, 50).tolist() == [17, 26]  # rint(25.5) = 26 (even)


def test_mask_keeps_exactly_the_fovea_square():
    rows, cols = np.meshgrid(np.arange(12), np.arange(12), indexing="ij")
    frames = np.stack([rows * 100 + cols + 1, rows * 100 + cols + 1000])  # every pixel names its (row, col)
    out = mask_outside(frames, np.array([3, 5]), 4)
    inside = (rows >= 3) & (rows < 7) & (cols >= 5) & (cols < 9)
    for ch in range(2):
        assert np.array_equal(out[ch][inside], frames[ch][inside])
        assert np.all(out[ch][~inside] == 0)


def test_grey_uses_sugarl_bgr2gray_weights_on_an_rgb_frame():
    rgb = np.zeros((3, 2, 2), np.uint8)
    rgb[0], rgb[1], rgb[2] = 200, 100, 50  # R, G, B
    # OpenCV's BGR2GRAY read on an RGB array: 0.114 R + 0.587 G + 0.299 B = 22.8 + 58.7 + 14.95 = 96.45
    assert to_grey(rgb).shape == (1, 2, 2) and np.all(to_grey(rgb) == 96)


class _StubBase:
    """A fixed-view env whose frame at step t has every pixel = coordinate code + 10 t (grey-invariant)."""

    class task:  # noqa: N801 - mimics TaskSpec's attributes
        name, action_repeat, episode_steps = "stub", 2, 100

    motor_dim, view_label, _seed = 1, "stub camera", 0

    def __init__(self, size: int):
        r, c = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
        self.code, self.t = (r + 2 * c) % 9 + 1, 0  # 1..9: never 0, so the mask shows

    def frame(self):
        value = (self.code + 10 * self.t).astype(np.uint8)
        return {"pixels": np.stack([value] * 3), "camera": np.zeros(3, np.float32)}

    def reset(self, seed=None, options=None):
        self.t = 0
        return self.frame(), {"camera_pose": np.full(3, np.nan)}

    def step(self, motor):
        self.t += 1
        return self.frame(), 0.0, False, False, {"camera_pose": np.full(3, np.nan)}


def test_observation_is_the_max_over_masked_stacks_of_each_step():
    size, fov = 16, 6  # room 10, relative step 2
    env = FovealEnv(_StubBase(size), FoveaSettings(size=fov, obs_size=size, grey=True, frame_stack=3, pvm_stack=3))
    stub = env.base
    frame = lambda t: (stub.code + 10 * t).astype(np.uint8)  # noqa: E731 - the grey frame of step t
    obs, info = env.reset()
    locs, stacks = [np.array([0, 0])], []

    def expected_stack(t, loc):  # [f_{t-2}, f_{t-1}, f_t], zeros before the first frame, masked at loc
        frames = np.stack([frame(s) if s >= 0 else np.zeros((size, size), np.uint8) for s in (t - 2, t - 1, t)])
        return mask_outside(frames, loc, fov)

    stacks.append(expected_stack(0, locs[0]))
    assert np.array_equal(obs["pixels"], stacks[0]) and info["fovea_loc"].tolist() == [0, 0]
    for t, a in enumerate([(1, 0), (1, 1), (0, 1), (-1, 0)], start=1):
        obs, *_, info = env.step(np.array([0.0, *a]))
        locs.append(np.clip(locs[-1] + 2 * np.array(a), 0, size - fov))
        stacks.append(expected_stack(t, locs[-1]))
        assert info["fovea_loc"].tolist() == locs[-1].tolist()
        assert np.array_equal(obs["pixels"], np.maximum.reduce(stacks[-3:])), t
    # The reset clears the PVM and the stack: nothing of the last episode shows.
    obs, _ = env.reset()
    assert np.array_equal(obs["pixels"], expected_stack(0, np.array([0, 0])))


@pytest.mark.parametrize("bad, message", [
    ({"size": 84}, "smaller than the frame"), ({"size": 90}, "smaller than the frame"), ({"size": 0}, "fovea.size"),
    ({"mode": "sideways"}, "fovea.mode"), ({"pvm_stack": 0}, "fovea.pvm_stack"), ({"obs_size": 4}, "fovea.obs_size"),
    ({"grey": "yes"}, "fovea.grey"), ({"frame_stack": 2.5}, "fovea.frame_stack"),
])
def test_invalid_fovea_is_refused_before_any_env_is_built(bad, message, monkeypatch):
    import harness.envs.camera_env as camera_env

    def no_env(*args, **kwargs):
        raise AssertionError("an env was built before the fovea was checked")

    monkeypatch.setattr(camera_env, "CameraEnv", no_env)
    with pytest.raises(ValueError, match=message):
        make_env("walker_walk", "fovea", fovea=bad)


def test_invalid_fovea_is_refused_by_the_config_too():
    from harness.config import ConfigError
    from reproduce.registry import method_config

    with pytest.raises(ConfigError, match="smaller than the frame"):
        method_config("sugarl", "smoke", ["fovea.size=48"])
    with pytest.raises(ConfigError, match="frame_stack"):
        method_config("sugarl", "smoke", ["frame_stack=3"])


def test_real_env_shows_the_fixed_camera_frame_inside_the_fovea():
    # pvm_stack 1, so the observation is this step's masked stack alone (the PVM is checked above).
    env = make_env("cheetah_run", "fovea", seed=3, render_quality="fast", fovea={"size": 30, "obs_size": 48, "pvm_stack": 1})
    try:
        obs, info = env.reset(seed=3)
        assert obs["pixels"].shape == (3, 48, 48) and env.action_space.shape == (env.motor_dim + 2,)
        obs, reward, terminated, truncated, info = env.step(np.r_[np.zeros(env.motor_dim), 1.0, 1.0])
        loc = info["fovea_loc"]
        assert loc.tolist() == [4, 4]  # room 18, step 4
        full = to_grey(env.render_view(camera=env.task.fixed_camera, size=48))[0]  # the fixed camera, no fovea
        r, c = loc
        assert np.array_equal(obs["pixels"][-1, r:r + 30, c:c + 30], full[r:r + 30, c:c + 30])
        outside = np.ones((48, 48), bool)
        outside[r:r + 30, c:c + 30] = False
        assert np.all(obs["pixels"][:, outside] == 0) and full[outside].any()
        assert env.sensor_due and info["camera_pose"] is None
    finally:
        env.close()
