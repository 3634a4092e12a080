"""The DrQ family and SUGARL: augmentation bounds, K/M averaging, frame stacks across episode
starts, SUGARL's reward and joint critic on hand-made cases, and DrQ's kill -9 and resume."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from baselines.drq import DrqAgent, random_shift
from baselines.sugarl import sugarl_reward
from moser.config import SacConfig
from moser.sac import SAC
from reproduce.registry import method_config
from runtools import check_kill_and_resume, rows, run_train

DRQ = ["--method", "drq", "--task", "walker_walk", "--preset", "smoke", "--seed", "2"]


@pytest.fixture(scope="module")
def drq_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("drq") / "run"
    run_train(*DRQ, "--run-dir", str(run))
    return run


def test_drq_smoke_run_and_resume_after_kill(drq_run: Path, tmp_path: Path):
    assert [int(r["step"]) for r in rows(drq_run / "eval.csv")] == [0, 1000, 2000]
    last = rows(drq_run / "train.csv")[-1]
    assert int(last["updates"]) > 0 and float(last["alpha"]) > 0 and last["model_loss"] == ""
    check_kill_and_resume(DRQ, tmp_path / "run", drq_run, "1,000")


def _shifted(image: np.ndarray, dy: int, dx: int, pad: int) -> np.ndarray:
    """The crop at offset (pad + dy, pad + dx) of the edge-padded image, by numpy."""
    padded = np.pad(image, ((0, 0), (pad, pad), (pad, pad)), mode="edge")
    h, w = image.shape[1:]
    return padded[:, pad + dy: pad + dy + h, pad + dx: pad + dx + w]


def test_random_shift_is_a_replicate_padded_shift_within_bounds():
    pad, n = 4, 400
    rows_, cols_ = np.meshgrid(np.arange(12), np.arange(12), indexing="ij")
    image = np.stack([rows_, cols_]).astype(np.float32)  # each pixel holds its own (row, col)
    torch.manual_seed(0)
    out = random_shift(torch.as_tensor(image).expand(n, -1, -1, -1).contiguous(), pad).numpy()
    seen = set()
    for sample in out:
        # The centre pixel is never at a border, so it tells the shift.
        dy, dx = int(sample[0, 6, 6] - 6), int(sample[1, 6, 6] - 6)
        assert -pad <= dy <= pad and -pad <= dx <= pad
        assert np.array_equal(sample, _shifted(image, dy, dx, pad))
        seen.add((dy, dx))
    assert len(seen) == (2 * pad + 1) ** 2  # every shift in the closed range occurs


def test_k_target_and_m_critic_views_on_a_hand_made_case():
    torch.manual_seed(0)
    cfg = SacConfig(hidden=8, batch=4, gamma=0.9, init_alpha=0.5)
    sac = SAC(3, 2, cfg)
    obs = [torch.randn(4, 3) for _ in range(2)]  # M = 2 views of s
    nxt = [torch.randn(4, 3) for _ in range(2)]  # K = 2 views of s'
    batch = {"action": torch.rand(4, 2) * 2 - 1, "reward": torch.tensor([1.0, 0.0, -1.0, 2.0]),
             "not_done": torch.tensor([1.0, 1.0, 0.0, 1.0])}
    torch.manual_seed(5)
    loss = sac.critic_loss(batch, obs, nxt)
    torch.manual_seed(5)
    with torch.no_grad():
        ys = []
        for view in nxt:  # same draws, same order
            mu, log_std = sac.actor(view)
            pre = mu + log_std.exp() * torch.randn(mu.shape)
            a = torch.tanh(pre)
            logp = (torch.distributions.Normal(mu, log_std.exp()).log_prob(pre) - torch.log(1 - a.pow(2))).sum(-1)
            sa = torch.cat([view, a], -1)
            q = torch.min(sac.q1_target(sa), sac.q2_target(sa)).squeeze(-1)
            ys.append(batch["reward"] + 0.9 * batch["not_done"] * (q - 0.5 * logp))
        y = (ys[0] + ys[1]) / 2
        expected = sum(F.mse_loss(net(torch.cat([view, batch["action"]], -1)).squeeze(-1), y)
                       for view in obs for net in (sac.q1, sac.q2))
    assert loss.item() == pytest.approx(expected.item(), rel=1e-4)


def test_frame_stacks_repeat_the_first_frame_of_an_episode():
    cfg = method_config("drq", "smoke")
    agent = DrqAgent(cfg, 2, (3, 64, 64), 64, torch.device("cpu"), np.random.default_rng(0))
    for t in range(20):  # frame t holds t; episodes start at t = 0 and t = 10
        agent.replay.add(np.full((3, 64, 64), t, np.uint8), np.full(2, t, np.float32), float(t), t % 10 == 0,
                         np.zeros(3), np.zeros(3))
    batch = agent.sample_transitions(400)
    last = batch["reward"].astype(int)  # the row of s' (the reward that arrived with it)
    for i, t in enumerate(last):
        if t % 10 == 0:
            assert batch["weight"][i] == 0  # s' starts an episode: no transition
            continue
        start = t - t % 10
        stack_of = lambda end: [max(start, end - 2 + j) for j in range(3)]  # noqa: E731
        assert [int(batch["obs"][i, 3 * j, 0, 0]) for j in range(3)] == stack_of(t - 1)
        assert [int(batch["next_obs"][i, 3 * j, 0, 0]) for j in range(3)] == stack_of(t)
        assert np.all(batch["action"][i] == t) and batch["weight"][i] == 1


def test_sugarl_reward_and_joint_critic_heads():
    motor = torch.tensor([[0.5, -0.25], [1.0, 0.0]])
    assert torch.equal(sugarl_reward(motor.clone(), motor), torch.zeros(2))  # a perfect inverse model: no penalty
    off = motor + torch.tensor([[0.1, 0.3], [0.0, -0.2]])
    assert sugarl_reward(off, motor).tolist() == pytest.approx([-(0.01 + 0.09) / 2, -0.04 / 2])
    torch.manual_seed(0)
    sac = SAC(3, 2, SacConfig(hidden=8), q_heads=2)
    feat, action = torch.randn(5, 3), torch.rand(5, 2)
    sa = torch.cat([feat, action], -1)
    q1, q2 = sac.q1(sa), sac.q2(sa)  # (5, 2): motor and sensory heads
    expected = torch.min(q1[:, 0], q2[:, 0]) + torch.min(q1[:, 1], q2[:, 1])
    assert torch.allclose(sac.q_value(feat, action), expected)


def test_joint_methods_need_their_joint_action():
    cfg = method_config("mf_joint", "smoke")
    assert cfg.joint
    with pytest.raises(ValueError, match="mf_joint"):
        from baselines.drq import build_drq

        build_drq(cfg, 6, (3, 64, 64), 10, torch.device("cpu"), np.random.default_rng(0))
    assert method_config("sugarl", "smoke", task="cheetah_run").joint
