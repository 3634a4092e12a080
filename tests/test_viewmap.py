"""`reproduce viewmap`: the map of a smoke run, its refusals, and hand-made world models whose
posterior entropy is known at every pose."""
from __future__ import annotations

import copy
import dataclasses
import csv
import json
import math
import shutil

import numpy as np
import pytest
from PIL import Image
import torch
from torch import nn

from reproduce.analyses import viewmap
from tests.runtools import run_train

GRID = ["--distances", "1,3", "--elevations", "-60,-30", "--azimuths", "45,135"]


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("viewmap") / "runs" / "moser" / "smoke_seed0"
    # One training episode (of the preset's two) and the evaluations at steps 0 and 1000: ~40% faster.
    run_train("--preset", "smoke", "--run-dir", str(run), "total_env_steps=1000")
    return run


def test_run_names_outside_a_runs_folder_keep_their_layout(tmp_path):
    lanes = tmp_path / "moser-evidence"
    assert viewmap.run_name(lanes / "moser/reacher_easy/small/default/seed0") == "moser_reacher_easy_small_default_seed0"
    assert viewmap.run_name(lanes / "moser/walker_walk/small/-amim/seed2") == "moser_walker_walk_small_-amim_seed2"
    assert viewmap.run_name(tmp_path / "runs/moser/walker_walk/small/default/seed1") == "moser_walker_walk_small_default_seed1"
    assert viewmap.run_name(tmp_path / "a" / "b" / "c" / "mine") == "mine"  # not a layout


def test_a_map_of_a_run_outside_runs_is_named_after_it(smoke_run, tmp_path, capsys):
    """The call site: the lanes keep their runs under /root/moser-evidence, with no `runs` folder."""
    run = tmp_path / "moser-evidence" / "moser" / "walker_walk" / "smoke" / "default" / "seed3"
    shutil.copytree(smoke_run, run)
    out = tmp_path / "out"
    rc = viewmap.main([str(run), *GRID, "--steps", "3", "--out", str(out), "--no-figures"])
    assert rc == 0, capsys.readouterr().err
    assert sorted(p.name for p in out.glob("*.csv")) == ["moser_walker_walk_smoke_default_seed3.csv"]


@pytest.fixture(scope="module")
def loaded(smoke_run):
    return viewmap.load_run(smoke_run)


def _rows(path):
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        return reader.fieldnames, list(reader)


def test_map_of_smoke_run(smoke_run, tmp_path, capsys):
    out, figs = tmp_path / "out", tmp_path / "figs"
    rc = viewmap.main([str(smoke_run), *GRID, "--steps", "10", "--out", str(out), "--figures", str(figs)])
    assert rc == 0, capsys.readouterr().err
    assert viewmap.run_name(smoke_run) == "moser_smoke_seed0"
    header, rows = _rows(out / "moser_smoke_seed0.csv")
    assert header == viewmap.COLUMNS
    assert [r["grid"] for r in rows] == ["d_el"] * 4 + ["az_el"] * 4
    # d x el at the run's azimuth, az x el at its distance (the mean of the evaluation poses).
    pose = np.load(smoke_run / "eval_states.npz")["camera_pose"].mean(0)
    assert {(float(r["d"]), float(r["el"])) for r in rows[:4]} == {(1, -60), (1, -30), (3, -60), (3, -30)}
    assert {(float(r["az"]), float(r["el"])) for r in rows[4:]} == {(45, -60), (45, -30), (135, -60), (135, -30)}
    assert all(math.isclose(float(r["az"]), pose[1], rel_tol=1e-6) for r in rows[:4])
    assert all(math.isclose(float(r["d"]), pose[0], rel_tol=1e-6) for r in rows[4:])
    for r in rows:
        assert int(r["frames"]) == 10
        values = [float(r[c]) for c in viewmap.COLUMNS[5:]]
        assert all(math.isfinite(v) for v in values), r
        assert float(r["nfp"]) < -1000  # a log-density with its constant (amim: the run's information gain)
        # r^s with the run's weights (0.1, 1e-4, 1), term by term.
        assert math.isclose(float(r["r_s"]), 0.1 * float(r["amim"]) + 1e-4 * float(r["nfp"]) + float(r["frm"]),
                            rel_tol=1e-5)
    meta = json.loads((out / "moser_smoke_seed0.json").read_text())
    assert meta["frames"] == 10 and meta["condition"] == "action" and meta["centre"] == "mean"
    assert meta["reset_matches_episode"] is True  # the evaluation episode's env seed was recovered
    for grid in ("d_el", "az_el"):
        assert (figs / f"viewmap_moser_smoke_seed0_{grid}.png").stat().st_size > 10_000
        width, height = Image.open(figs / f"viewmap_moser_smoke_seed0_{grid}.png").size
        assert width < 2 * height, (width, height)  # its five heat maps in a grid, not a 5:1 strip
    assert (figs / "viewmap_moser_smoke_seed0_frames.png").stat().st_size > 10_000  # the frames at each pose


def test_mine_columns(loaded):
    rows, meta = viewmap.compute_viewmap(loaded, distances=(2,), elevations=(-45,), azimuths=(90,), steps=24,
                                         mine=True, mine_steps=5, progress=None)
    assert len(rows) == 2 and meta["columns"] == viewmap.COLUMNS + viewmap.MINE_COLUMNS
    assert all(math.isfinite(r["mine_nats"]) and math.isfinite(r["mine_se"]) for r in rows)


def test_rank_agreement_with_mine_by_hand():
    def row(d, r_s, mine):
        return {"d": d, "az": 90.0, "el": -45.0, "amim": -r_s, "nfp": r_s, "frm": 0.0, "r_s": r_s, "mine_nats": mine}

    rows = [row(1, 1.0, 10.0), row(2, 2.0, 30.0), row(3, 3.0, 20.0), row(5, 4.0, 40.0)]
    rows.append(dict(rows[0]))  # the centre pose again, from the other grid: counted once
    rho = viewmap.rank_agreement(rows)
    # ranks (1, 2, 3, 4) vs (1, 3, 2, 4): 1 - 6 * (0 + 1 + 1 + 0) / (4 * (16 - 1)) = 0.8
    assert rho["r_s"] == pytest.approx(0.8) and rho["nfp"] == pytest.approx(0.8)
    assert rho["amim"] == pytest.approx(-0.8) and math.isnan(rho["frm"])  # a constant term has no ordering
    assert viewmap.rank_agreement(rows[:2] + [rows[4]]) is None  # two distinct poses


def test_sensory_replay_reward_structure_by_hand():
    from reproduce.analyses.sensory_replay import reward_structure

    def replay(rewards, d):
        obs = np.stack([np.asarray(d, float), np.zeros(len(d)), np.linspace(0, 1, len(d))], 1)
        return {"size": len(rewards) + 1, "data": {"reward": np.asarray(rewards + [99.0]),  # + a partial episode
                                                    "obs": np.vstack([obs, [[9, 9, 9]]])}}

    # Rewards 0, 2 | 4, 6: variance 5, episode means 1 | 5 (variance 4) -> 80% between episodes.
    s = reward_structure(replay([0.0, 2.0, 4.0, 6.0], [0.1, 0.2, 0.1, 0.2]), blocks_per_episode=2)
    assert s["episodes"] == 2 and s["blocks"] == 4 and s["between_share"] == pytest.approx(0.8)
    assert s["within_corr"]["d"] == pytest.approx(1.0)  # within each episode r rises with d
    assert math.isnan(s["within_corr"]["az"])  # az never varies
    assert math.isnan(s["between_corr"]["d"])  # both episodes have mean d 0.15
    assert (s["first_episode_mean"], s["last_episode_mean"]) == (1.0, 5.0)
    # A reward that only moves with the model's age, while the camera drifts: all between episodes.
    s = reward_structure(replay([0.0, 0.0, 10.0, 10.0], [0.1, 0.2, 0.5, 0.6]), blocks_per_episode=2)
    assert s["between_share"] == pytest.approx(1.0) and s["between_corr"]["d"] == pytest.approx(1.0)
    assert math.isnan(s["within_corr"]["d"])
    # Residuals within episodes only: d - its episode mean (-0.05, 0.05 | 0.15, -0.15) against
    # r - its episode mean (-0.5, 0.5 | -0.5, 0.5): -0.1 / sqrt(0.05 * 1) = -1 / sqrt(5).
    s = reward_structure(replay([0.0, 1.0, 10.0, 11.0], [0.1, 0.2, 0.9, 0.6]), blocks_per_episode=2)
    assert s["within_corr"]["d"] == pytest.approx(-5 ** -0.5)
    assert reward_structure(replay([1.0, 2.0], [0.1, 0.2]), blocks_per_episode=2) is None  # one episode


def test_refusals(smoke_run, tmp_path, capsys):
    def refused(args, *needles):
        assert viewmap.main(args) == 2
        err = capsys.readouterr().err
        assert all(n in err for n in needles), err

    run = str(smoke_run)
    refused([run, "--distances", "1,12"], "outside the bounds", "distance 12.0 not in [0.0, 10.0]")
    refused([run, "--elevations", "-95,0"], "outside the bounds", "elevation")
    refused([run, "--azimuths", "-10"], "azimuth")
    refused([run, "--steps", "600"], "--steps must be in [1, 501]")
    refused([str(tmp_path)], "not a run directory")
    (tmp_path / "config.json").write_text(json.dumps({"task": "walker_walk", "seed": 0}))
    refused([str(tmp_path)], "not a MOSER run")
    shutil.copy(smoke_run / "config.json", tmp_path / "config.json")
    refused([str(tmp_path)], "no checkpoint.pt", "rerun")
    (tmp_path / "checkpoint.pt").write_bytes(b"")  # cut short: one line, not torch's traceback
    refused([str(tmp_path)], "checkpoint.pt cannot be loaded", "rerun its `reproduce train` command")
    shutil.copy(smoke_run / "checkpoint.pt", tmp_path / "checkpoint.pt")
    refused([str(tmp_path)], "no eval_states.npz", "at each evaluation", "continue training")
    # An output folder that cannot be written is refused before the grid is computed.
    (tmp_path / "a_file").write_text("x")
    compute = viewmap.compute_viewmap
    viewmap.compute_viewmap = lambda *a, **k: pytest.fail("the grid was computed before the output was checked")
    try:
        refused([run, "--out", str(tmp_path / "a_file" / "out")], "cannot write to", "--out")
        refused([run, "--figures", str(tmp_path / "a_file" / "fig")], "cannot write to", "--figures")
    finally:
        viewmap.compute_viewmap = compute


def test_rerendered_states_match_the_env(loaded):
    """Setting a stored qpos + qvel and rendering gives the frame the env rendered at that state."""
    from harness.envs import make_env

    env = make_env("walker_walk", "active", seed=3, render_quality="fast")
    try:
        obs, info = env.reset()
        frames, states = [obs["pixels"]], [info["state"]]
        rng = np.random.default_rng(0)
        for _ in range(5):
            action = np.concatenate([rng.uniform(-1, 1, env.motor_dim), np.zeros(3)])  # camera held at the start
            obs, _, _, _, info = env.step(action)
            frames.append(obs["pixels"])
            states.append(info["state"])
        again = viewmap.render_frames(env, np.asarray(states), env.task.start_pose)
    finally:
        env.close()
    np.testing.assert_array_equal(again, np.asarray(frames))


def test_a_wrong_episode_seed_is_detected(loaded, capsys):
    import dataclasses

    from harness.envs import make_env

    env = make_env(loaded.cfg.task, "active", seed=0, render_quality="fast")
    try:
        assert viewmap.reset_like_episode(env, loaded)
        assert not viewmap.reset_like_episode(env, dataclasses.replace(loaded, episode_seed=loaded.episode_seed + 1))
    finally:
        env.close()
    assert "was not recovered" in capsys.readouterr().err


def test_rewards_match_the_agents_block_reward(loaded):
    """A pose's r^s is block_reward of the same frames as one sensory block (the agent's reward)."""
    from harness.envs import make_env
    from moser.intrinsic import SensoryBlock, block_reward

    wm, cfg = viewmap.load_world_model(loaded), loaded.cfg
    env = make_env(cfg.task, "active", seed=0, render_quality=cfg.render_quality)
    try:
        env.reset()
        frames = viewmap.render_frames(env, loaded.states[:8], (2.0, 60.0, -30.0))
    finally:
        env.close()
    seq = viewmap.filter_sequence(wm, frames, viewmap.filter_actions(loaded.actions, 6, 8),
                                  torch.Generator().manual_seed(0))
    cond = viewmap.view_condition(cfg.model.condition, (2.0, 60.0, -30.0), env.task.bounds, env.task.start_pose, 8)
    terms = viewmap.score_frames(wm, seq, cond, frames, cfg.intrinsic)
    block = SensoryBlock([0.0] * 3, [0.0] * 3)
    for t in range(8):
        block.add_frame(seq["post_logits"][t], seq["prior_logits"][t], seq["feat"][t], cond[t:t + 1],
                        torch.as_tensor(frames[t:t + 1]), 0.0)
    reward, raw = block_reward(wm, block, cfg.intrinsic)
    assert math.isclose(reward, terms["r_s"].mean(), rel_tol=1e-5)
    for key in ("amim", "nfp", "frm"):
        assert math.isclose(raw[key], terms[key].mean(), rel_tol=1e-5, abs_tol=1e-6), key
    # Same seed, same map: the posterior samples come from a seeded generator.
    again = viewmap.filter_sequence(wm, frames, viewmap.filter_actions(loaded.actions, 6, 8),
                                    torch.Generator().manual_seed(0))
    assert torch.equal(again["feat"], seq["feat"])


def _literal(run):
    """The run as if trained under paper-literal's AMIM (-H(posterior)), whose value is known by hand."""
    cfg = run.cfg
    return dataclasses.replace(run, cfg=dataclasses.replace(cfg, intrinsic=dataclasses.replace(
        cfg.intrinsic, amim_form="posterior_entropy")))


def test_uniform_posterior_gives_minus_s_ln_k(loaded):
    """Posterior logits all 0: H = S ln K exactly, so the literal AMIM = -S ln K at every pose."""
    loaded = _literal(loaded)
    wm = viewmap.load_world_model(loaded)
    last = wm.rssm.post_net[-1]
    nn.init.zeros_(last.weight)
    nn.init.zeros_(last.bias)
    rows, _ = viewmap.compute_viewmap(loaded, distances=(1, 5), elevations=(-80, -20), azimuths=(30,), steps=6,
                                      wm=wm, progress=None)
    s, k = wm.rssm.stoch, wm.rssm.classes
    assert len(rows) == 6
    for r in rows:
        assert r["amim"] == pytest.approx(-s * math.log(k), abs=1e-5)
        assert r["amim_std"] == pytest.approx(0.0, abs=1e-5)


class Brightness(nn.Module):
    """Encoder stand-in: every embedding unit is the frame's mean brightness in [0, 1]."""

    def __init__(self, embed: int):
        super().__init__()
        self.embed = embed

    def forward(self, pixels):
        b = pixels.float().mean((-3, -2, -1)) / 255.0
        return b.unsqueeze(-1).expand(*b.shape, self.embed)


class FirstClassLogit(nn.Module):
    """Posterior stand-in: each of S variables has logits (alpha * brightness, 0, ..., 0)."""

    def __init__(self, deter: int, stoch: int, classes: int, alpha: float):
        super().__init__()
        self.deter, self.stoch, self.classes, self.alpha = deter, stoch, classes, alpha

    def forward(self, x):
        logits = torch.zeros(x.shape[0], self.stoch, self.classes)
        logits[:, :, 0] = self.alpha * x[:, self.deter:self.deter + 1]
        return logits.reshape(x.shape[0], -1)


def _entropy_first_class(a: float, k: int) -> float:
    """Entropy (nats) of a categorical with logits (a, 0, ..., 0) over k classes."""
    z = math.exp(a) + k - 1
    p0, q = math.exp(a) / z, 1.0 / z
    return -p0 * math.log(p0) - (k - 1) * q * math.log(q)


def test_frame_dependent_posterior_gives_the_hand_computed_amim(loaded):
    """Logits set by each frame's brightness: the literal AMIM at each pose = -S * mean_t H(alpha * b_t)."""
    from harness.envs import make_env

    loaded = _literal(loaded)
    alpha, steps = 12.0, 5
    wm = copy.deepcopy(viewmap.load_world_model(loaded))
    wm.encoder = Brightness(wm.cfg.embed)
    wm.rssm.post_net = FirstClassLogit(wm.rssm.deter, wm.rssm.stoch, wm.rssm.classes, alpha)
    grid = dict(distances=(0.5, 8), elevations=(-90, 0), azimuths=(0, 180))
    rows, meta = viewmap.compute_viewmap(loaded, steps=steps, wm=wm, progress=None, **grid)
    s, k = wm.rssm.stoch, wm.rssm.classes
    env = make_env(loaded.cfg.task, "active", seed=0, render_quality=loaded.cfg.render_quality)
    try:
        env.reset()
        expected = []
        for r in rows:
            frames = viewmap.render_frames(env, loaded.states[:steps], (r["d"], r["az"], r["el"]))
            b = frames.astype(np.float64).mean((1, 2, 3)) / 255.0
            expected.append(-s * np.mean([_entropy_first_class(alpha * x, k) for x in b]))
    finally:
        env.close()
    got = [r["amim"] for r in rows]
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-4)
    assert max(expected) - min(expected) > 0.1  # the poses' frames differ, so do their entropies
    assert len(rows) == 8 and meta["centre_pose"][1] == pytest.approx(loaded.camera_pose[:, 1].mean())


def test_filter_is_the_agents(loaded):
    """filter_sequence gives MoserAgent's posteriors on the same frames (its eval generator, same seed)."""
    from moser.agent import MoserAgent
    from harness.envs import make_env

    cfg, n, pose = loaded.cfg, 12, (3.0, 120.0, -20.0)
    env = make_env(cfg.task, "active", seed=0, render_quality=cfg.render_quality)
    try:
        env.reset()
        frames = viewmap.render_frames(env, loaded.states[:n], pose)
    finally:
        env.close()
    agent = MoserAgent(cfg, 6, (3, 64, 64), 16, torch.device("cpu"), np.random.default_rng(0))
    agent.wm.load_state_dict(loaded.wm_state)
    agent.begin_evaluation(7)
    camera = np.zeros(3, np.float32)
    agent.begin_episode({"pixels": frames[0], "camera": camera}, training=False)
    logits = [agent._state["logits"]]
    for t in range(1, n):
        agent.observe({"pixels": frames[t], "camera": camera}, loaded.actions[t - 1], 0.0, {}, training=False)
        logits.append(agent._state["logits"])
    seq = viewmap.filter_sequence(agent.wm, frames, viewmap.filter_actions(loaded.actions, 6, n),
                                  torch.Generator().manual_seed(7))
    torch.testing.assert_close(seq["post_logits"][:, 0], torch.cat(logits), rtol=1e-5, atol=1e-5)
