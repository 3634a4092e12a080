"""dm_control suite tasks beyond the paper's eight: their TaskSpecs (marked not in the paper), the
look-at taken from the task's own tracking camera, rendering, stepping and a smoke training run
of three tasks from different domains; an unknown name lists the valid ones."""
from __future__ import annotations

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from dm_control import suite

from harness.envs import TASKS, UnknownTaskError, get_task, make_env, register_envs, suite_task
from harness.envs.tasks import PAPER_BOUNDS, PAPER_START
from reproduce.cli import main as cli_main
from runtools import rows, run_train

THREE = ("cartpole_swingup", "finger_spin", "hopper_stand")


def _centre_of_moving_mass(physics) -> np.ndarray:
    """The mass-weighted mean of every body's centre of mass: what a trackcom camera on the world follows."""
    mass, com = physics.model.body_mass, physics.data.xipos
    return (mass[:, None] * com).sum(0) / mass.sum()


@pytest.mark.parametrize("name", THREE)
def test_a_suite_task_takes_the_paper_defaults_and_is_marked(name):
    domain, task = name.split("_")
    spec = get_task(name)
    motor = suite.load(domain, task).action_spec().shape[0]
    assert (spec.domain, spec.task, spec.motor_dim, spec.suite) == (domain, task, motor, "dmc")
    assert not spec.in_paper and "not in the paper" in spec.notes
    assert (spec.sensor_every, spec.sensor_scale, spec.start_pose, spec.bounds) == (10, 1.0, PAPER_START, PAPER_BOUNDS)
    assert spec.episode_steps == 500 and spec.return_normaliser == 1000
    assert all(t.in_paper for t in TASKS.values()) and name not in TASKS


def test_the_look_at_is_what_the_task_camera_watches():
    # cartpole: camera 'lookatcart' aims at the cart body; hopper: 'cam0' follows the centre of
    # mass of everything that moves; finger: no tracking camera, so the model's centre, fixed.
    assert get_task("cartpole_swingup").lookat == "body:cart"
    assert get_task("hopper_stand").lookat == "com:world"
    assert isinstance(get_task("finger_spin").lookat, tuple)
    for name, expected in (("cartpole_swingup", lambda p: p.named.data.xpos["cart"]),
                           ("hopper_stand", _centre_of_moving_mass),
                           ("finger_spin", lambda p: p.model.stat.center)):
        env = make_env(name, "active", seed=0, render_quality="fast")
        try:
            env.reset(seed=0)
            for _ in range(5):
                env.step(np.r_[np.ones(env.motor_dim), np.zeros(3)])
            assert np.allclose(env.lookat(), expected(env.physics), atol=1e-9), name
        finally:
            env.close()


def test_another_task_of_a_paper_domain_takes_that_tasks_camera():
    run, walk = get_task("walker_run"), TASKS["walker_walk"]
    assert (run.lookat, run.sensor_every, run.start_pose, run.task, run.in_paper) == (walk.lookat, 10, walk.start_pose, "run", False)
    assert get_task("quadruped_walk").bounds == TASKS["quadruped_run"].bounds
    assert get_task("reacher_hard").start_pose == TASKS["reacher_easy"].start_pose


@pytest.mark.parametrize("name", THREE)
def test_a_suite_task_renders_and_steps_with_a_moving_camera(name):
    env = make_env(name, "active", seed=2, render_quality="fast")
    try:
        obs, info = env.reset()
        assert obs["pixels"].shape == (3, 64, 64) and obs["pixels"].std() > 5  # not a blank frame
        before = obs["pixels"]
        action = np.r_[np.zeros(env.motor_dim), [-1.0, 0.5, 0.0]]
        obs, reward, terminated, truncated, info = env.step(action)
        assert info["sensor_applied"] and np.allclose(info["camera_pose"], np.add(PAPER_START, (-1.0, 0.5, 0.0)))
        assert not np.array_equal(obs["pixels"], before)  # one unit closer: another frame
        assert np.isfinite(reward) and not terminated and not truncated
    finally:
        env.close()


def test_overrides_and_unknown_names():
    spec = suite_task("cartpole_swingup", start_pose=(1.5, 90.0, -30.0), sensor_every=4)
    assert (spec.start_pose, spec.sensor_every, spec.in_paper) == ((1.5, 90.0, -30.0), 4, False)
    with pytest.raises(ValueError, match="overrides of"):
        suite_task("cartpole_swingup", motor_dim=3)
    with pytest.raises(ValueError, match="start_pose"):
        suite_task("cartpole_swingup", start_pose=(11.0, 90.0, -45.0))  # outside the box: TaskSpec refuses
    with pytest.raises(UnknownTaskError) as err:
        get_task("cartpole_fly")
    message = str(err.value)
    assert "cartpole_swingup" in message and "walker_walk" in message and "not in the paper" in message
    assert "lqr_lqr_2_1" not in message  # episodes without end are not offered


def test_the_cli_lists_suite_tasks_and_refuses_unknown_ones(capsys, tmp_path):
    assert cli_main(["list", "suite"]) == 0
    out = capsys.readouterr().out
    line = next(row for row in out.splitlines() if row.startswith("finger_spin "))
    assert line.endswith("no: not in the paper")
    assert next(row for row in out.splitlines() if row.startswith("walker_walk ")).endswith("yes")
    assert cli_main(["train", "--task", "cartpole_fly", "--preset", "smoke", "--run-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "cartpole_swingup" in err


def test_a_suite_task_gets_gymnasium_ids_on_request():
    ids = register_envs(["cartpole_swingup"])
    assert ids[0] == "moser/CartpoleSwingup-active-v0" and len(ids) == 4
    env = gymnasium.make("moser/CartpoleSwingup-fixed-v0", render_quality="fast")
    try:
        assert env.unwrapped.task == get_task("cartpole_swingup") and env.action_space.shape == (1,)
    finally:
        env.close()


@pytest.mark.slow  # 54 s of CI; the tests above build, step and render the suite tasks
def test_three_suite_tasks_train_at_smoke(tmp_path):
    """`reproduce train --task X --preset smoke` on three domains (one 1000-step episode each, so the
    three fit in about a minute): seed steps, training updates and evaluations all run."""
    for name in THREE:
        run = tmp_path / name
        run_train("--task", name, "--preset", "smoke", "total_env_steps=1000", "--run-dir", str(run))
        train, evals = rows(run / "train.csv"), rows(run / "eval.csv")
        assert [int(r["step"]) for r in evals] == [0, 1000], name
        assert int(train[-1]["updates"]) > 0 and float(train[-1]["model_loss"]) > 0, name
        assert (run / "DONE").exists()


def test_listing_paper_tasks_still_imports_no_dm_control():
    code = ("import sys; from reproduce.cli import main; main(['list', 'tasks']); "
            "assert 'dm_control' not in sys.modules and 'torch' not in sys.modules")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "reproduce list suite" in done.stdout
