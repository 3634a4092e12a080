"""Task registry and pose bookkeeping: no simulator needed."""
import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from harness.envs.camera import SensoryCamera, camera_basis, camera_position
from harness.envs.tasks import PAPER_BOUNDS, TASKS, UnknownTaskError, floor_bounds, format_task_table, get_task

ALL = ["cheetah_run", "walker_walk", "quadruped_run", "reacher_easy", "jaco_reach_top_left",
       "jaco_reach_top_right", "jaco_reach_bottom_left", "jaco_reach_bottom_right"]


def test_registry_import_is_light():
    code = ("import sys, os; import harness.envs, harness.envs.tasks; "
            "from harness.envs import TASKS, get_task, format_task_table; format_task_table(); "
            "heavy = [m for m in ('torch', 'dm_control', 'mujoco') if m in sys.modules]; "
            "assert not heavy, heavy; print(os.environ['MUJOCO_GL'])")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "egl"
    # A backend the user chose is respected.
    out = subprocess.run([sys.executable, "-c", code], env={**env, "MUJOCO_GL": "osmesa"},
                         capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "osmesa", out.stderr


def test_every_task_is_registered_with_table3_values():
    assert list(TASKS) == ALL
    k = {n: s.sensor_every for n, s in TASKS.items()}
    scale = {n: s.sensor_scale for n, s in TASKS.items()}
    assert (k["cheetah_run"], k["walker_walk"], k["quadruped_run"], k["jaco_reach_top_left"]) == (10, 10, 2, 4)
    assert (scale["cheetah_run"], scale["walker_walk"], scale["quadruped_run"], scale["jaco_reach_top_left"]) \
        == (1, 1, 5, 1)
    for s in TASKS.values():
        assert s.action_repeat == 2
        assert s.bounds[1:] == ((0, 180), (-90, 90))
        if s.suite == "dmc":
            assert (s.episode_steps, s.control_steps, s.return_normaliser) == (500, 1000, 1000)
        else:
            assert (s.episode_steps, s.control_steps, s.return_normaliser) == (125, 250, 250)
            assert s.control_timestep == 0.04
    assert TASKS["quadruped_run"].bounds[0] == (0, 30)
    assert TASKS["cheetah_run"].start_pose == (3, 90, -45)
    assert TASKS["quadruped_run"].fixed_camera == 2
    assert TASKS["jaco_reach_bottom_right"].target_xy == (0.09, -0.09)


def test_table_lists_every_task():
    table = format_task_table()
    for name in ALL:
        assert name in table


def test_unknown_task_lists_known_ones():
    with pytest.raises(UnknownTaskError) as e:
        get_task("cheetah_walk")
    assert "cheetah_run" in str(e.value) and "jaco_reach_top_left" in str(e.value)
    assert isinstance(e.value, KeyError) and isinstance(e.value, ValueError)


@pytest.mark.parametrize("change, match", [
    (dict(bounds=((0, 10), (180, 0), (-90, 90))), "inverted"),
    (dict(bounds=((5, 5), (0, 180), (-90, 90))), "inverted"),
    (dict(sensor_every=0), "sensor_every"),
    (dict(sensor_every=2.5), "sensor_every"),
    (dict(sensor_scale=0.0), "sensor_scale"),
    (dict(start_pose=(11, 90, -45)), "outside the bounds"),
    (dict(start_pose=(3, 90, float("nan"))), "finite"),
])
def test_taskspec_rejects_bad_values(change, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(TASKS["cheetah_run"], **change)


def test_geometry_matches_the_documented_convention():
    fwd, up, right = camera_basis(90, -45)
    np.testing.assert_allclose(fwd, [0, np.sqrt(.5), -np.sqrt(.5)], atol=1e-12)
    np.testing.assert_allclose(right, [1, 0, 0], atol=1e-12)  # az=90: +x is to the image right
    np.testing.assert_allclose(up @ fwd, 0, atol=1e-12)
    # az=90, el=-45 sits on the -y side, above the look-at point.
    np.testing.assert_allclose(camera_position((2, 90, -45), (0, 0, 1)), [0, -np.sqrt(2), 1 + np.sqrt(2)], atol=1e-12)
    np.testing.assert_allclose(camera_position((1, 0, 0), (0, 0, 0)), [-1, 0, 0], atol=1e-12)


def test_sensory_camera_reset_and_clip():
    bounds = ((0, 10), (0, 180), (-90, 90))
    cam = SensoryCamera((3, 90, -45), bounds, scale=2.0, out_of_bounds="reset")
    assert not cam.apply([1, -1, 0.5])
    np.testing.assert_allclose(cam.pose, [5, 88, -44])
    np.testing.assert_allclose(cam.normalise(), [0.5, 88 / 180, 46 / 180], rtol=1e-6)
    for _ in range(2):
        assert not cam.apply([1, 0, 0])
    np.testing.assert_allclose(cam.pose[0], 9)
    assert cam.apply([1, 0, 0])  # d = 11 > 10: back to the start pose
    np.testing.assert_allclose(cam.pose, [3, 90, -45])

    clip = SensoryCamera((3, 90, -45), bounds, scale=2.0, out_of_bounds="clip")
    assert clip.apply([-1, 1, 0]) is False and clip.apply([-1, 0, 0]) is True  # d: 1 -> -1 -> 0
    np.testing.assert_allclose(clip.pose, [0, 92, -45])
    assert clip.normalise()[0] == 0.0
    with pytest.raises(ValueError, match="out_of_bounds"):
        SensoryCamera((3, 90, -45), bounds, out_of_bounds="wrap")
    with pytest.raises(ValueError, match="outside the bounds"):
        SensoryCamera((3, 190, -45), bounds)


def test_three_number_scale_moves_each_axis_by_its_own_amount():
    cam = SensoryCamera((3.0, 90.0, -45.0), PAPER_BOUNDS, scale=(0.25, 2.0, 5.0))
    assert not cam.apply([1.0, -1.0, 0.5])
    np.testing.assert_allclose(cam.pose, [3.25, 88.0, -42.5])
    one = SensoryCamera((3.0, 90.0, -45.0), PAPER_BOUNDS, scale=2.0)  # one number: every axis alike
    one.apply([1.0, -1.0, 0.5])
    np.testing.assert_allclose(one.pose, [5.0, 88.0, -44.0])
    for bad in ((1.0, 2.0), (1.0, 0.0, 1.0), -1.0, "x"):
        with pytest.raises(ValueError, match="sensor"):
            SensoryCamera((3.0, 90.0, -45.0), PAPER_BOUNDS, scale=bad)


def test_distance_floor_is_checked_and_becomes_the_lower_bound():
    bounds = floor_bounds(PAPER_BOUNDS, 1.5, (3.0, 90.0, -45.0))
    assert bounds[0] == (1.5, 10.0) and bounds[1:] == PAPER_BOUNDS[1:]
    cam = SensoryCamera((3.0, 90.0, -45.0), bounds, scale=1.0)
    assert not cam.apply([-1.0, 0, 0]) and cam.apply([-1.0, 0, 0])  # 2.0 is legal, 1.0 is below the floor
    np.testing.assert_allclose(cam.pose, [3.0, 90.0, -45.0])  # reset to the start pose
    with pytest.raises(ValueError, match="above the start distance"):
        floor_bounds(PAPER_BOUNDS, 3.5, (3.0, 90.0, -45.0))
    with pytest.raises(ValueError, match=">= 0"):
        floor_bounds(PAPER_BOUNDS, -0.5, (3.0, 90.0, -45.0))


def test_scale_and_floor_in_the_run_config():
    from harness.config import ConfigError
    from moser.config import make_config

    cfg = make_config("smoke", ["sensor_scale=0.5,1,1", "camera.d_min=1"])
    assert cfg.sensor_scale == (0.5, 1.0, 1.0) and cfg.camera.d_min == 1.0
    with pytest.raises(ConfigError, match="above the start distance"):
        make_config("smoke", ["camera.d_min=4"])  # walker starts at d = 3
    with pytest.raises(ConfigError, match=">= 0"):
        make_config("smoke", ["camera.d_min=-1"])
    with pytest.raises(ConfigError, match="3 numbers"):
        make_config("smoke", ["sensor_scale=1,2"])


def test_trained_env_steps_are_the_budget_in_whole_episodes():
    """The trainer runs whole episodes: walker's are 1,000 env steps (500 agent steps x 2), Jaco's 250."""
    from harness.envs.tasks import get_task

    walker, jaco = get_task("walker_walk"), get_task("jaco_reach_top_left")
    assert [walker.trained_env_steps(n) for n in (1, 1000, 1001, 1200)] == [1000, 1000, 2000, 2000]
    assert [jaco.trained_env_steps(n) for n in (250, 1200, 100_000)] == [250, 1250, 100_000]
