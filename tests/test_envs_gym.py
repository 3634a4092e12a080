"""Gymnasium ids of every task x variant (gymnasium's own env checker on each, and the same env as
make_env), and active-gym's Dict action convention (the same trajectory as the flat action)."""
from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from harness.envs import TASKS, make_env
from harness.evaluation import camera_pose
from harness.envs.actions import DictActions, split_action
from harness.envs.registration import registered_ids

VARIANTS = ("active", "fixed", "multiview", "fovea")
# The ids spelled out by hand (not through env_id), so a wrong naming rule fails here.
CAMEL = {"cheetah_run": "CheetahRun", "walker_walk": "WalkerWalk", "reacher_easy": "ReacherEasy",
         "quadruped_run": "QuadrupedRun", "jaco_reach_top_left": "JacoReachTopLeft",
         "jaco_reach_top_right": "JacoReachTopRight", "jaco_reach_bottom_left": "JacoReachBottomLeft",
         "jaco_reach_bottom_right": "JacoReachBottomRight"}
CASES = [(task, variant, f"moser/{CAMEL[task]}-{variant}-v0") for task in TASKS for variant in VARIANTS]


def test_every_task_and_variant_is_registered():
    assert set(CAMEL) == set(TASKS)
    assert {ident for _, _, ident in CASES} <= set(registered_ids())


def _rollout(env, actions, seed: int = 3):
    obs, info = env.reset(seed=seed)
    out = [(obs["pixels"].copy(), 0.0, info["state"].copy(), camera_pose(info).copy())]
    for action in actions:
        obs, reward, _, _, info = env.step(action)
        out.append((obs["pixels"].copy(), reward, info["state"].copy(), camera_pose(info).copy()))
    return out


def _same(a, b) -> bool:
    return len(a) == len(b) and all(np.array_equal(x[0], y[0]) and x[1] == y[1] and np.array_equal(x[2], y[2])
                                    and np.array_equal(x[3], y[3], equal_nan=True) for x, y in zip(a, b))


@pytest.mark.parametrize("task, variant, ident", CASES, ids=[c[2] for c in CASES])
def test_gymnasium_make_is_make_env_and_passes_the_checker(task, variant, ident):
    env = gymnasium.make(ident, seed=1, render_quality="fast")
    ref = make_env(task, variant, seed=1, render_quality="fast")
    try:
        raw = env.unwrapped
        assert type(raw) is type(ref) and raw.task == ref.task and raw.variant == ref.variant
        assert raw.action_space == ref.action_space and raw.observation_space == ref.observation_space
        actions = [np.random.default_rng(i).uniform(-1, 1, ref.action_space.shape) for i in range(3)]
        assert _same(_rollout(env, actions), _rollout(ref, actions))
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # any checker warning (a space, a dtype, seeding) fails the test
            warnings.filterwarnings("ignore", message=".*render_mode.*")  # pixels come as observations
            check_env(raw, skip_render_check=True)
    finally:
        env.close()
        ref.close()


@pytest.mark.parametrize("variant, sensor", [("active", 3), ("fovea", 2)])
def test_dict_actions_give_the_flat_trajectory(variant, sensor):
    """The same seed and the same actions, given flat and as active-gym's Dict: the same frames,
    rewards, states and camera poses, step by step (k=2, so the camera moves every other step)."""
    kw = dict(seed=5, render_quality="fast", **({"sensor_every": 2} if variant == "active" else {}))
    flat, wrapped = make_env("walker_walk", variant, **kw), make_env("walker_walk", variant, action_format="dict", **kw)
    try:
        assert isinstance(wrapped, DictActions)
        space = wrapped.action_space
        assert isinstance(space, gymnasium.spaces.Dict) and set(space) == {"motor_action", "sensory_action"}
        assert space["motor_action"].shape == (6,) and space["sensory_action"].shape == (sensor,)
        rng = np.random.default_rng(0)
        actions = [rng.uniform(-1, 1, 6 + sensor) for _ in range(12)]
        # Motor and sensory parts apart, and the sensory part large enough to move the view.
        dicts = [{"motor_action": a[:6], "sensory_action": a[6:]} for a in actions]
        one, two = _rollout(flat, actions), _rollout(wrapped, dicts)
        assert _same(one, two)
        moved = variant == "fovea" or any(not np.array_equal(one[0][3], step[3]) for step in one)
        assert moved, "the camera never moved: the test would not see a swapped sensory part"
        assert wrapped.sensor_due == flat.sensor_due
        check_env(wrapped.unwrapped, skip_render_check=True)
    finally:
        flat.close()
        wrapped.close()


def test_dict_actions_are_checked():
    env = make_env("reacher_easy", "active", action_format="dict", render_quality="fast")
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match="motor_action"):
            env.step({"motor": np.zeros(2), "sensory_action": np.zeros(3)})
        with pytest.raises(ValueError, match=r"sensory_action must have shape \(3,\)"):
            env.step({"motor_action": np.zeros(2), "sensory_action": np.zeros(2)})
        assert split_action(np.arange(5.0), 2)["sensory_action"].tolist() == [2.0, 3.0, 4.0]
    finally:
        env.close()
    for variant in ("fixed", "multiview"):
        with pytest.raises(ValueError, match="active and fovea"):
            make_env("reacher_easy", variant, action_format="dict")
    with pytest.raises(ValueError, match="action_format must be one of"):
        make_env("reacher_easy", action_format="tuple")


def test_docs_list_every_id():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "envs.md").read_text()
    for task, camel in CAMEL.items():
        assert f"| {task} | `moser/{camel}-{{active,fixed,multiview,fovea}}-v0` |" in doc, task
