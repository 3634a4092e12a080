"""The camera env: geometry of the rendered views, sensory frequency, bounds, variants, errors.

Renders use render_quality="fast" (no shadows or reflections) so that hiding geoms leaves a
clean background; the paper quality is checked to differ, not to look a given way.
"""
import contextlib

import numpy as np
import pytest

from harness.envs import TASKS, UnknownTaskError, make_env
from harness.envs.camera import project


@contextlib.contextmanager
def env_of(*args, **kw):
    kw.setdefault("render_quality", "fast")
    env = make_env(*args, **kw)
    try:
        yield env
    finally:
        env.close()


@contextlib.contextmanager
def only_geoms(env, keep):
    """Make every geom invisible (alpha 0) except the ids in `keep`; restore afterwards."""
    rgba = env.physics.model.ptr.geom_rgba
    old = rgba.copy()
    rgba[:, 3] = 0
    for g in keep:
        rgba[g, 3] = old[g, 3]
    try:
        yield
    finally:
        rgba[:] = old


def mask_of(env, keep, render):
    """Pixels where geoms `keep` are seen: a frame with only them vs a frame with nothing."""
    with only_geoms(env, keep):
        shown = render()
    with only_geoms(env, []):
        empty = render()
    return np.any(shown != empty, axis=0)


def centroid(mask):
    ys, xs = np.nonzero(mask)
    assert len(xs) > 0, "geom not visible"
    return xs.mean() + 0.5, ys.mean() + 0.5


def body_geoms(env):
    m = env.physics.model.ptr
    return [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0]  # everything not on the world body


def step_zero(env, n=1, sensory=None):
    a = np.zeros(env.action_space.shape, np.float32)
    if sensory is not None:
        a[env.motor_dim:] = sensory
    for _ in range(n):
        out = env.step(a)
    return out


# ---- camera geometry --------------------------------------------------------------------------
@pytest.mark.parametrize("pose", [(1.0, 90, -45), (1.0, 0, -30), (0.8, 135, -60), (1.2, 45, -20),
                                  (1.0, 170, -85), (0.9, 60, 30)])
def test_projection_matches_the_render(pose):
    """The reacher target (a sphere) lands where the documented convention projects it."""
    with env_of("reacher_easy", seed=3) as env:
        env.reset()
        m, size = env.physics.model.ptr, 128
        target = m.geom("target").id
        mask = mask_of(env, [target], lambda: env.render_view(pose=pose, size=size))
        u, v = centroid(mask)
        pu, pv = project(env.physics.data.ptr.geom_xpos[target], pose, env.lookat(),
                         fovy=m.vis.global_.fovy, size=size)
        assert abs(u - pu) < 1.0 and abs(v - pv) < 1.0, (u, v, pu, pv)


def test_larger_distance_makes_the_body_smaller():
    counts = []
    for d in (1.5, 3.0, 5.0, 9.0):
        with env_of("cheetah_run", camera_pose=(d, 90, -45)) as env:
            mask = mask_of(env, body_geoms(env), lambda: env.reset(seed=0)[0]["pixels"])
            counts.append(int(mask.sum()))
    assert all(a > b for a, b in zip(counts, counts[1:])), counts
    assert counts[-1] > 0


def test_azimuth_and_elevation_turn_the_view_the_documented_way():
    with env_of("cheetah_run") as env:
        env.reset(seed=0)
        m = env.physics.model.ptr
        head, body = [m.geom("head").id], body_geoms(env)

        def at(pose, keep):
            return mask_of(env, keep, lambda: env.render_view(pose=pose))

        # az=90 looks along +y: the cheetah (runs along +x) is seen side-on, head to the right.
        side = at((3, 90, -45), body)
        assert centroid(at((3, 90, -45), head))[0] > centroid(side)[0] + 5
        # az=0 looks along +x from behind: the body is narrow, the head further away, so higher up.
        back = at((3, 0, -45), body)
        width = lambda mk: np.ptp(np.nonzero(mk)[1])  # noqa: E731
        assert width(back) < 0.5 * width(side)
        assert centroid(at((3, 0, -45), head))[1] < centroid(back)[1]
        # el=-89 looks straight down: the long axis (+x) lies along the image's horizontal
        # (up vector ~ +y), and the body is spread over fewer rows than at el=-10.
        top = at((3, 90, -89), head)
        assert centroid(top)[0] > 32
        low_rows = np.ptp(np.nonzero(at((3, 90, -10), body))[0])
        top_rows = np.ptp(np.nonzero(at((3, 90, -89), body))[0])
        assert top_rows < low_rows


def test_observation_is_the_documented_view():
    with env_of("walker_walk", sensor_every=1) as env:
        obs, info = env.reset(seed=1)
        np.testing.assert_array_equal(obs["pixels"], env.render_view(pose=info["camera_pose"]))
        obs, *_, info = step_zero(env, sensory=[0.5, -1, 1])
        np.testing.assert_allclose(info["camera_pose"], [3.5, 89, -44])
        np.testing.assert_array_equal(obs["pixels"], env.render_view())
        np.testing.assert_array_equal(obs["pixels"], env.render_view(pose=(3.5, 89, -44)))
        np.testing.assert_allclose(obs["camera"], [0.35, 89 / 180, 46 / 180], rtol=1e-6)
        assert obs["camera"].dtype == np.float32 and env.observation_space.contains(obs)


def test_lookat_tracks_the_torso():
    with env_of("cheetah_run", variant="fixed", camera_pose=(3, 90, -45)) as env:
        env.reset(seed=0)
        for _ in range(30):
            env.step(env.action_space.sample())
        m = env.physics.model.ptr
        np.testing.assert_allclose(env.lookat(), env.physics.data.ptr.geom_xpos[m.geom("torso").id])


# ---- sensory action: frequency and bounds ------------------------------------------------------
def test_pose_changes_only_every_k_steps():
    with env_of("cheetah_run", sensor_every=3) as env:
        assert env.sensor_every == 3
        env.reset(seed=0)
        poses, applied, due = [], [], []
        for _ in range(9):
            due.append(env.sensor_due)
            *_, info = step_zero(env, sensory=[0, 1, 0])
            poses.append(info["camera_pose"][1])
            applied.append(info["sensor_applied"])
        assert due == applied == [True, False, False] * 3
        assert poses == [91, 91, 91, 92, 92, 92, 93, 93, 93]
        env.reset()
        assert env.sensor_due and env.task.start_pose[1] == 90


def test_registry_k_and_scale_are_used():
    with env_of("quadruped_run") as env:
        env.reset(seed=0)
        *_, info = step_zero(env, sensory=[1, 0.5, -0.2])  # scale 5x
        np.testing.assert_allclose(info["camera_pose"], [8, 92.5, -46])
        assert not env.sensor_due
        *_, info = step_zero(env, sensory=[1, 1, 1])  # ignored: k = 2
        np.testing.assert_allclose(info["camera_pose"], [8, 92.5, -46])
        assert env.sensor_due


def test_out_of_bounds_resets_to_start_pose_by_default():
    with env_of("cheetah_run", sensor_every=1) as env:
        env.reset(seed=0)
        flags, deltas = [], []
        for _ in range(4):  # d: 3 -> 2 -> 1 -> 0 -> -1 (out)
            *_, info = step_zero(env, sensory=[-1, 0, 0])
            flags.append((info["sensor_out_of_bounds"], info["sensor_terminal"]))
            deltas.append(info["sensor_delta"])
        assert flags == [(False, False)] * 3 + [(True, True)]
        np.testing.assert_allclose(info["camera_pose"], [3, 90, -45])
        # The view change that happened: a^s, then the jump back from d = 0 to the start d = 3.
        np.testing.assert_allclose(deltas, [[-1, 0, 0]] * 3 + [[3, 0, 0]])
        obs, *_ = step_zero(env, sensory=[0, -1, 0])
        np.testing.assert_allclose(obs["camera"], [0.3, 89 / 180, 0.25], rtol=1e-6)


def test_out_of_bounds_clip():
    with env_of("cheetah_run", sensor_every=1, sensor_scale=40.0, out_of_bounds="clip") as env:
        env.reset(seed=0)
        obs, *_, info = step_zero(env, sensory=[1, 1, -1])
        assert info["sensor_out_of_bounds"] and not info["sensor_terminal"]
        np.testing.assert_allclose(info["camera_pose"], [10, 130, -85])
        np.testing.assert_allclose(info["sensor_delta"], [7 / 40, 1, -1], rtol=1e-6)  # d was clipped at 10
        *_, info = step_zero(env, sensory=[1, 1, -1])
        np.testing.assert_allclose(info["camera_pose"], [10, 170, -90])
        *_, info = step_zero(env, sensory=[1, 1, 0])
        np.testing.assert_allclose(info["camera_pose"], [10, 180, -90])
        assert env.observation_space["camera"].contains(env.step(np.zeros(9, np.float32))[0]["camera"])


# ---- determinism -------------------------------------------------------------------------------
@pytest.mark.parametrize("task", ["walker_walk", "jaco_reach_top_right"])
def test_same_seed_same_episode(task):
    def run(env, seed):
        obs, info = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        frames, rewards, states = [obs["pixels"]], [], [info["state"]]
        for _ in range(6):
            obs, r, _, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
            frames.append(obs["pixels"])
            rewards.append(r)
            states.append(info["state"])
        return np.stack(frames), np.array(rewards), np.stack(states)

    with env_of(task, seed=7) as a, env_of(task, seed=7) as b:
        ra, rb = run(a, None), run(b, None)
        for x, y in zip(ra, rb):
            np.testing.assert_array_equal(x, y)
        again = run(a, 7)  # reset(seed=7) on a used env replays the same episode
        for x, y in zip(ra, again):
            np.testing.assert_array_equal(x, y)
        other = run(b, 8)
        assert not np.array_equal(ra[2][0], other[2][0])
    with env_of(task, seed=7) as a, env_of(task, seed=7) as b:  # action_space.sample() is seeded too
        np.testing.assert_array_equal(a.action_space.sample(), b.action_space.sample())


# ---- variants, every task ----------------------------------------------------------------------
@pytest.mark.parametrize("task", list(TASKS))
def test_every_task_resets_and_steps(task):
    with env_of(task) as env:
        spec = env.task
        assert env.motor_dim == spec.motor_dim and env.sensor_dim == 3
        assert env.action_space.shape == (spec.motor_dim + 3,)
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        n = info["state"].shape
        assert info["state"].dtype == np.float64 and set(info) >= {
            "state", "camera_pose", "sensor_applied", "sensor_out_of_bounds", "discount"}
        for _ in range(3):
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            assert obs["pixels"].shape == (3, 64, 64) and obs["pixels"].dtype == np.uint8
            assert np.isfinite(r) and not term and not trunc and info["state"].shape == n
        assert obs["pixels"].std() > 1  # not a blank frame


@pytest.mark.parametrize("task, steps", [("cheetah_run", 500), ("jaco_reach_bottom_left", 125)])
def test_episode_length(task, steps):
    with env_of(task, variant="fixed", camera_pose=(3, 90, -45), image_size=16) as env:
        env.reset(seed=0)
        a = np.zeros(env.action_space.shape, np.float32)
        for t in range(steps):
            _, r, term, trunc, _ = env.step(a)
            assert not term and trunc == (t == steps - 1)
            assert 0 <= r <= 2
        with pytest.raises(RuntimeError, match="reset"):
            env.step(a)


def test_variant_shapes_and_views():
    with env_of("cheetah_run", "fixed") as env:
        obs, info = env.reset(seed=0)
        assert env.action_space.shape == (6,) and env.sensor_dim == 0 and not env.sensor_due
        assert obs["pixels"].shape == (3, 64, 64)
        np.testing.assert_array_equal(obs["pixels"], env.render_view(camera="side"))
        assert info["camera_pose"] is None and not obs["camera"].any()  # an MJCF view has no free-camera pose
        obs, *_ = env.step(np.zeros(6))
        assert obs["pixels"].shape == (3, 64, 64)
    with env_of("quadruped_run", "fixed") as env:  # DreamerV2/DrQ convention: camera 2
        obs, _ = env.reset(seed=0)
        np.testing.assert_array_equal(obs["pixels"], env.render_view(camera="y"))
    with env_of("walker_walk", "fixed", camera="back") as env:
        obs, _ = env.reset(seed=0)
        np.testing.assert_array_equal(obs["pixels"], env.render_view(camera=1))
    with env_of("walker_walk", "fixed", camera_pose=(4, 30, -20)) as env:
        obs, info = env.reset(seed=0)
        np.testing.assert_allclose(info["camera_pose"], [4, 30, -20])
        np.testing.assert_allclose(obs["camera"], [0.4, 30 / 180, 70 / 180], rtol=1e-6)
    with env_of("walker_walk", "multiview") as env:
        obs, _ = env.reset(seed=0)
        assert obs["pixels"].shape == (6, 64, 64) and env.action_space.shape == (6,)
        np.testing.assert_array_equal(obs["pixels"][:3], env.render_view(camera=0))
        np.testing.assert_array_equal(obs["pixels"][3:], env.render_view(camera=1))
    with env_of("jaco_reach_top_left", "multiview", image_size=32) as env:
        obs, _ = env.reset(seed=0)
        assert obs["pixels"].shape == (6, 32, 32) and env.action_space.shape == (9,)
        d, _, el = env.task.start_pose
        np.testing.assert_array_equal(obs["pixels"][3:], env.render_view(pose=(d, 0, el), size=32))
    with env_of("jaco_reach_top_left", "fixed", image_size=32) as env:
        obs, _ = env.reset(seed=0)
        np.testing.assert_array_equal(obs["pixels"], env.render_view(camera="front_close", size=32))


def test_render_quality_and_render_view_leave_state_alone():
    with env_of("cheetah_run", render_quality="paper") as paper, env_of("cheetah_run") as fast:
        po, _ = paper.reset(seed=0)
        fo, info = fast.reset(seed=0)
        assert not np.array_equal(po["pixels"], fo["pixels"])  # shadows/reflections differ
        big = fast.render_view(pose=(5, 45, -30), size=96)
        assert big.shape == (3, 96, 96) and big.dtype == np.uint8
        assert fast.render_view(camera="back").shape == (3, 64, 64)
        np.testing.assert_array_equal(fast.render_view(), fo["pixels"])  # agent's renderer untouched
        np.testing.assert_array_equal(fast.physics.data.ptr.qpos, info["state"][:9])


# ---- bad input ---------------------------------------------------------------------------------
def test_bad_arguments_fail_clearly():
    with pytest.raises(UnknownTaskError, match="known tasks: cheetah_run"):
        make_env("hopper_fly")  # hopper_hop is a suite task (not in the paper)
    bad = [
        (dict(variant="passive"), "variant"),
        (dict(render_quality="ultra"), "render_quality"),
        (dict(out_of_bounds="wrap"), "out_of_bounds"),
        (dict(sensor_every=0), "sensor_every"),
        (dict(sensor_scale=-1.0), "sensor_scale"),
        (dict(bounds=((0, 10), (180, 0), (-90, 90))), "inverted"),
        (dict(camera_pose=(3, 200, -45)), "outside the bounds"),
        (dict(variant="fixed", camera_pose=(-1, 90, -45)), "outside the bounds"),
        (dict(variant="fixed", camera="nope"), "cameras: 0='side', 1='back'"),
        (dict(variant="fixed", camera=5), "unknown MJCF camera"),
        (dict(camera=0), "fixed"),
        (dict(image_size=0), "image_size"),
        (dict(seed=-1), "seed"),
    ]
    for kw, match in bad:
        with pytest.raises(ValueError, match=match):
            make_env("cheetah_run", **kw).close()


def test_bad_actions_fail_clearly():
    with env_of("reacher_easy") as env:
        with pytest.raises(RuntimeError, match="reset"):
            env.step(np.zeros(5))
        env.reset(seed=0)
        with pytest.raises(ValueError, match=r"shape \(5,\) = 2 motor \+ 3 sensory"):
            env.step(np.zeros(2))
        for v in (np.nan, np.inf):
            a = np.zeros(5)
            a[3] = v
            with pytest.raises(ValueError, match="NaN or inf"):
                env.step(a)
        env.step(np.full(5, 3.0))  # out-of-range values are clipped to [-1, 1]
    with pytest.raises(RuntimeError, match="closed"):
        env.reset()
    env.close()  # a second close is harmless


# ---- API conformance, custom specs, the view grid ----------------------------------------------
def test_gymnasium_env_checker_passes():
    from gymnasium.utils.env_checker import check_env

    with env_of("reacher_easy") as env:
        check_env(env, skip_render_check=True)


def test_custom_taskspec_with_another_lookat():
    import dataclasses

    spec = dataclasses.replace(TASKS["reacher_easy"], lookat="finger", start_pose=(0.5, 45, -60))
    with env_of(spec) as env:
        obs, info = env.reset(seed=0)
        m = env.physics.model.ptr
        np.testing.assert_allclose(env.lookat(), env.physics.data.ptr.geom_xpos[m.geom("finger").id])
        np.testing.assert_allclose(info["camera_pose"], [0.5, 45, -60])
    with pytest.raises(ValueError, match="look-at geom 'nose'"):
        make_env(dataclasses.replace(spec, lookat="nose"))


def test_view_grid_png(tmp_path):
    from harness.envs.viewgrid import main

    out = tmp_path / "views.png"
    assert main(["--tasks", "reacher_easy", "--size", "16", "--quality", "fast", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_paper_quality_matches_dm_control_movable_camera():
    """Our persistent renderer gives the same frame as dm_control's MovableCamera (the release's API)."""
    from dm_control.mujoco.engine import MovableCamera

    with env_of("walker_walk", render_quality="paper") as env:
        env.reset(seed=0)
        obs, *_, info = env.step(env.action_space.sample())
        cam = MovableCamera(env.physics, 64, 64)
        try:
            cam.set_pose(env.lookat(), *info["camera_pose"])
            np.testing.assert_array_equal(cam.render().transpose(2, 0, 1), obs["pixels"])
        finally:
            cam._scene.free()  # noqa: SLF001 - free the scene now, not at interpreter exit
            env.physics._free_rendering_contexts()  # noqa: SLF001 - its GL context too


def test_paper_1k_is_the_paper_scene_with_a_smaller_shadow_map():
    """'paper-1k' renders the paper scene through a 1024^2 shadow map (walker asks for 2048^2)
    without changing the model, and its frames stay within a fraction of a level of 'paper'."""
    with env_of("walker_walk", render_quality="paper") as paper, env_of("walker_walk", render_quality="paper-1k") as lite:
        assert paper._renderer._renderer._mjr_context.shadowSize == 2048  # noqa: SLF001
        assert lite._renderer._renderer._mjr_context.shadowSize == 1024  # noqa: SLF001
        assert lite._model.vis.quality.shadowsize == 2048  # noqa: SLF001 - the model keeps its own
        extra = lite.render_view(pose=(4, 90, -30))  # a second renderer of the same quality
        assert lite._renderer._renderer._mjr_context.shadowSize == 1024  # noqa: SLF001
        assert extra.shape == (3, 64, 64)
        frames = [paper.reset(seed=0)[0]["pixels"]], [lite.reset(seed=0)[0]["pixels"]]
        for action in np.random.default_rng(0).uniform(-1, 1, (20,) + paper.action_space.shape).astype(np.float32):
            frames[0].append(paper.step(action)[0]["pixels"])
            frames[1].append(lite.step(action)[0]["pixels"])
    diff = np.abs(np.stack(frames[0]).astype(np.int16) - np.stack(frames[1]))
    assert diff.mean() < 0.1  # measured 0.005 levels on walker (scripts/bench_env.py)
    assert (diff > 8).mean() < 0.005


def test_fast_is_the_paper_scene_without_shadows_or_reflections():
    """'fast' turns off exactly the shadow and reflection passes; 'paper' keeps the model's scene."""
    import mujoco

    shadow, reflection = mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION
    with env_of("walker_walk", render_quality="paper") as paper, env_of("walker_walk", render_quality="fast") as fast:
        for env, on in ((paper, 1), (fast, 0)):
            flags = env._renderer._renderer.scene.flags  # noqa: SLF001
            assert (flags[shadow], flags[reflection]) == (on, on), env.render_quality
        frames = paper.reset(seed=0)[0]["pixels"].astype(np.int16), fast.reset(seed=0)[0]["pixels"]
    diff = np.abs(frames[0] - frames[1])
    assert diff.mean() > 1  # measured 9.2 levels on walker: its shadow and the floor's reflection are gone


def test_mujoco_imported_first_still_renders_headless():
    """MuJoCo picks its GL backend at import; harness.envs falls back to EGL if it was too late."""
    import os
    import subprocess
    import sys

    code = ("import mujoco; from harness.envs import make_env; "
            "e = make_env('reacher_easy', render_quality='fast'); o, _ = e.reset(); "
            "assert o['pixels'].std() > 1; e.close(); print('ok')")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]
