"""Sensory-block bookkeeping of the MOSER agent, driven by hand-made observations (no env)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from moser.agent import MoserAgent
from moser.config import make_config


def _agent(**overrides) -> MoserAgent:
    torch.manual_seed(0)
    cfg = make_config("smoke", overrides or None)
    return MoserAgent(cfg, motor_dim=2, pixel_shape=(3, 64, 64), capacity=100, device=torch.device("cpu"),
                      rng=np.random.default_rng(0))


def _obs(t: int, camera) -> dict:
    return {"pixels": np.full((3, 64, 64), t % 256, np.uint8), "camera": np.asarray(camera, np.float32)}


def _run_blocks(agent: MoserAgent, k: int, blocks: int, out_of_bounds_at: int | None = None):
    """Drive `blocks` sensory blocks of k steps; the camera state encodes the block index."""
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
        info = {"sensor_applied": due, "sensor_out_of_bounds": due and t // k == out_of_bounds_at,
                "sensor_terminal": due and t // k == out_of_bounds_at}
        agent.observe(obs, action, 0.0, info, training=True)
        if agent._block is not None:
            frames_per_block.append(len(agent._block))
    agent.end_episode(obs, training=True)
    return frames_per_block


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


@pytest.mark.parametrize("terminal_on_reset", [False, True])
def test_out_of_bounds_terminal_only_when_asked(terminal_on_reset):
    agent = _agent(**{"sensory": {"terminal_on_reset": terminal_on_reset}})
    _run_blocks(agent, k=2, blocks=3, out_of_bounds_at=1)
    not_done = agent.sensory.replay.data["not_done"][:3]
    assert list(not_done) == ([1.0, 0.0, 1.0] if terminal_on_reset else [1.0, 1.0, 1.0])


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
