"""Sensory-block bookkeeping of the MOSER agent, driven by hand-made observations (no env).

Frame t carries the value t in every pixel, so a test can read which frames a block scored.
"""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch

import moser.agent as agent_module
from moser.agent import MoserAgent
from moser.config import make_config


def _agent(*dotted: str, **overrides) -> MoserAgent:
    """A smoke-preset agent; `dotted`: overrides as on the command line, `overrides`: nested fields."""
    torch.manual_seed(0)
    cfg = make_config("smoke", list(dotted) or None, **overrides)
    return MoserAgent(cfg, motor_dim=2, pixel_shape=(3, 64, 64), capacity=100, device=torch.device("cpu"),
                      rng=np.random.default_rng(0))


def _obs(t: int, camera) -> dict:
    return {"pixels": np.full((3, 64, 64), t % 256, np.uint8), "camera": np.asarray(camera, np.float32)}


def _run_blocks(agent: MoserAgent, k: int, blocks: int, out_of_bounds_at: int | None = None, delta=None,
                between=None, close: bool = True):
    """Drive `blocks` sensory blocks of k steps; the camera state encodes the block index.

    delta: the view change the env reports for the out-of-bounds block (default: none reported);
    between(t): called after step t (e.g. to train).
    """
    camera = [0.3, 0.5, 0.25]
    obs = _obs(0, camera)
    agent.begin_episode(obs, training=True)
    frames_per_block = []
    for t in range(k * blocks):
        due = t % k == 0
        action = agent.act(obs, due, "train")
        assert action.shape == (5,)
        if due:
            camera = [0.3 + 0.01 * (t // k + 1), 0.5, 0.25]  # the new view, seen from this step's frame on
        obs = _obs(t + 1, camera)
        oob = due and t // k == out_of_bounds_at
        info = {"sensor_applied": due, "sensor_out_of_bounds": oob, "sensor_terminal": oob}
        if due:
            info["sensor_delta"] = np.asarray(delta if oob and delta is not None else action[2:], np.float32)
        agent.observe(obs, action, 0.0, info, training=True)
        if agent._block is not None:
            frames_per_block.append(len(agent._block))
        if between is not None:
            between(t)
    if close:
        agent.end_episode(obs, training=True)
    return frames_per_block


def test_blocks_score_exactly_the_frames_rendered_under_their_view(monkeypatch):
    k, blocks = 3, 4
    seen = []
    real = agent_module.block_reward

    def spy(world_model, block, cfg):
        seen.append(([int(p[0, 0, 0, 0]) for p in block.pixels], [c.squeeze(0).tolist() for c in block.conditions],
                     list(block.sensor_action)))
        return real(world_model, block, cfg)

    monkeypatch.setattr(agent_module, "block_reward", spy)
    agent = _agent(sensor_every=k)
    _run_blocks(agent, k=k, blocks=blocks)
    # Block j's action is applied by step j*k, whose returned frame is t = j*k + 1; the release's
    # one-frame shift would give j*k .. j*k + k - 1 instead.
    assert [frames for frames, _, _ in seen] == [[j * k + 1 + i for i in range(k)] for j in range(blocks)]
    for _, conditions, action in seen:  # every frame is conditioned on its own block's a^s
        assert np.allclose(conditions, [action] * k)


def test_condition_is_the_view_change_the_env_applied():
    # Block 1 leaves the box: the env resets the camera and reports the change that happened.
    agent = _agent(sensor_every=2)
    jump = np.array([2.5, -0.5, 0.0], np.float32)
    _run_blocks(agent, k=2, blocks=3, out_of_bounds_at=1, delta=jump)
    rows = agent.replay.last(7)  # reset frame + 6 steps
    chosen = agent.sensory.replay.data["action"][:3]
    assert np.allclose(rows["condition"][1:3], chosen[0]) and np.allclose(rows["condition"][5:7], chosen[2])
    assert np.allclose(rows["condition"][3:5], jump)
    assert np.allclose(agent.sensory.replay.data["action"][1], chosen[1]) and not np.allclose(chosen[1], jump)


def _frame_terms(wm, frame) -> dict[str, float]:
    """AMIM (both forms), NFP and FRM of one recorded frame, from their definitions (Eq. 3-6)."""
    post_logits, prior_logits, feat, cond, pixels, _ = frame
    logp, logq = post_logits.log_softmax(-1), prior_logits.log_softmax(-1)
    minus_h_post = (logp.exp() * logp).sum().item()  # -H(posterior), summed over the variables
    h_prior = -(logq.exp() * logq).sum().item()
    with torch.no_grad():
        mean = wm.decode(feat, cond)
        target = pixels.float() / 255.0 - 0.5
        nfp = (-0.5 * (target - mean).pow(2).sum() - 0.5 * math.log(2 * math.pi) * target.numel()).item()
        frm = wm.reward_head(feat).item()
    return {"amim": h_prior + minus_h_post, "amim_literal": minus_h_post, "nfp": nfp, "frm": frm}


def test_block_open_across_training_keeps_the_scores_of_the_model_that_filtered_it(monkeypatch):
    frames = []
    real_add = agent_module.SensoryBlock.add_frame

    def record(self, *args):
        frames.append(args)
        return real_add(self, *args)

    monkeypatch.setattr(agent_module.SensoryBlock, "add_frame", record)
    agent = _agent(sensor_every=5)
    models = {}

    def train_mid_block(t):
        if t == 7:  # block 1 holds frames 6, 7, 8 now
            models["before"] = copy.deepcopy(agent.wm)
            agent.train(5)

    _run_blocks(agent, k=5, blocks=3, between=train_mid_block, close=False)  # block 1 closes when block 2 starts
    got = {name: agent._episode_stats[f"r_{name}"][1] for name in ("amim", "nfp", "frm")}
    before = [_frame_terms(models["before"], f) for f in frames[5:8]]
    after = [_frame_terms(agent.wm, f) for f in frames[8:10]]
    for name in ("nfp", "frm"):
        expected = np.mean([f[name] for f in before + after])
        rescored = np.mean([_frame_terms(agent.wm, f)[name] for f in frames[5:10]])
        assert abs(expected - rescored) > 1e-3, "the updates did not change the model enough to tell"
        assert got[name] == pytest.approx(expected, rel=1e-5, abs=1e-5)
    # The default is the release's information gain H(prior) - H(posterior) (docs/moser.md).
    assert got["amim"] == pytest.approx(np.mean([f["amim"] for f in before + after]), abs=2e-5)
    assert got["amim"] != pytest.approx(np.mean([f["amim_literal"] for f in before + after]), abs=1.0)


def test_paper_literal_amim_reaches_the_block_reward(monkeypatch):
    """Under the paper-literal variant the block's AMIM is -H(posterior) of its frames, computed by hand."""
    from moser.config import PAPER_LITERAL

    frames = []
    real_add = agent_module.SensoryBlock.add_frame
    monkeypatch.setattr(agent_module.SensoryBlock, "add_frame", lambda self, *a: (frames.append(a), real_add(self, *a))[1])
    agent = _agent(*PAPER_LITERAL, sensor_every=3)
    _run_blocks(agent, k=3, blocks=3, close=False)  # blocks 0 and 1 close when their successors start
    got = agent._episode_stats["r_amim"]
    expected = [np.mean([_frame_terms(agent.wm, f)["amim_literal"] for f in frames[3 * j:3 * j + 3]]) for j in range(2)]
    assert got == pytest.approx(expected, rel=1e-5)
    assert all(v < 0 for v in got)


def test_evaluation_leaves_the_global_torch_stream_alone():
    agent = _agent()
    obs = _obs(0, [0.3, 0.5, 0.25])

    def episode(seed):
        agent.begin_evaluation(seed)
        agent.begin_episode(obs, training=False)
        actions = []
        for t in range(6):
            actions.append(agent.act(obs, t % 2 == 0, "eval"))
            agent.observe(_obs(t + 1, [0.3, 0.5, 0.25]), actions[-1], 0.0, {}, training=False)
        return np.array(actions)

    torch.manual_seed(123)
    before = torch.get_rng_state()
    first = episode(7)
    assert torch.equal(torch.get_rng_state(), before)  # training after it draws what it would have drawn
    assert np.array_equal(first, episode(7))  # an evaluation episode is a function of its seed
    assert not np.array_equal(first[:, :2], episode(8)[:, :2])


def test_each_block_holds_the_k_frames_of_its_view():
    agent = _agent(sensor_every=3)
    frames = _run_blocks(agent, k=3, blocks=4)
    assert frames == [1, 2, 3] * 4
    replay = agent.sensory.replay
    assert replay.size == 4  # one transition per block, the last closed by end_episode
    obs, next_obs = replay.data["obs"][:4], replay.data["next_obs"][:4]
    # c' of a block is the state the next action is chosen from: c of the next block.
    assert np.allclose(next_obs[:-1], obs[1:])
    assert np.allclose(obs[:, 0], [0.3, 0.31, 0.32, 0.33])
    # Replay rows: frame t+1 carries the sensory action that produced its view.
    rows = agent.replay.last(13)
    held = rows["condition"]
    assert np.allclose(held[1:4], held[1]) and not np.allclose(held[3], held[4])
    assert rows["is_first"][0] == 1 and rows["is_first"][1:].sum() == 0


@pytest.mark.parametrize("overrides, terminal", [((), True), (("sensory.terminal_on_reset=false",), False),
                                                 (("sensory.terminal_on_reset=true",), True)])
def test_out_of_bounds_ends_the_sensory_episode_by_default(overrides, terminal):
    """The release's sensor_done: a camera reset is terminal (no bootstrap) unless paper-literal turns it off."""
    agent = _agent(*overrides)
    _run_blocks(agent, k=2, blocks=3, out_of_bounds_at=1)
    not_done = agent.sensory.replay.data["not_done"][:3]
    assert list(not_done) == ([1.0, 0.0, 1.0] if terminal else [1.0, 1.0, 1.0])


def test_seed_and_eval_modes_do_not_learn_the_camera():
    agent = _agent()
    obs = _obs(0, [0.3, 0.5, 0.25])
    agent.begin_episode(obs, training=True)
    a = agent.act(obs, True, "seed")
    assert np.all(a[2:] == 0)  # seed episodes keep the camera still (release)
    agent.begin_episode(obs, training=False)
    a1 = agent.act(obs, True, "eval")
    a2 = agent.act(obs, True, "eval")
    # The sensory action is deterministic in evaluation (tanh of the mean) and moves the camera;
    # the motor action is the most likely of 100 samples, so it is not compared.
    assert np.array_equal(a1[2:], a2[2:]) and np.any(a1[2:] != 0)
    assert agent.sensory.replay.size == 0
