"""The DrQ family: augmentation bounds, K/M averaging, frame stacks across episode starts, the
per-part critic heads and SUGARL's reward on hand-made cases, and DrQ's kill -9 and resume
(SUGARL's agent: tests/test_baselines_sugarl.py)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from baselines.drq import DrqAgent, random_shift
from baselines.sugarl import sugarl_reward
from harness.config import SacConfig
from harness.sac import SAC
from reproduce.registry import method_config
from runtools import check_kill_and_resume, rows, run_train
from harness.agent import AgentContext

DRQ = ["--method", "drq", "--task", "walker_walk", "--preset", "smoke", "--seed", "2"]


@pytest.fixture(scope="module")
def drq_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("drq") / "run"
    run_train(*DRQ, "--run-dir", str(run))
    return run


def test_drq_smoke_run_and_resume_after_kill(drq_run: Path, tmp_path: Path):
    assert [int(r["step"]) for r in rows(drq_run / "eval.csv")] == [0, 1000, 2000]
    last = rows(drq_run / "train.csv")[-1]
    assert int(last["updates"]) > 0 and float(last["alpha"]) > 0 and "model_loss" not in last  # agents own their columns
    check_kill_and_resume(DRQ, tmp_path / "run", drq_run, "1,000")


def _shifted(image: np.ndarray, dy: int, dx: int, pad: int) -> np.ndarray:
    """The crop at offset (pad + dy, pad + dx) of the edge-padded image, by numpy."""
    padded = np.pad(image, ((0, 0), (pad, pad), (pad, pad)), mode="edge")
    h, w = image.shape[1:]
    return padded[:, pad + dy: pad + dy + h, pad + dx: pad + dx + w]


@pytest.mark.parametrize("dtype", [np.float32, np.uint8])  # the agents shift uint8 frames, then scale
def test_random_shift_is_a_replicate_padded_shift_within_bounds(dtype):
    pad, n = 4, 400
    rows_, cols_ = np.meshgrid(np.arange(12), np.arange(12), indexing="ij")
    image = np.stack([rows_, cols_]).astype(dtype)  # each pixel holds its own (row, col)
    torch.manual_seed(0)
    out = random_shift(torch.as_tensor(image).expand(n, -1, -1, -1).contiguous(), pad).numpy()
    seen = set()
    for sample in out:
        # The centre pixel is never at a border, so it tells the shift.
        dy, dx = int(sample[0, 6, 6]) - 6, int(sample[1, 6, 6]) - 6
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


def test_sugarl_reward_and_per_part_critic_heads():
    motor = torch.tensor([[0.5, -0.25], [1.0, 0.0]])
    assert torch.equal(sugarl_reward(motor.clone(), motor), torch.zeros(2))  # a perfect inverse model: no penalty
    off = motor + torch.tensor([[0.1, 0.3], [0.0, -0.2]])
    assert sugarl_reward(off, motor).tolist() == pytest.approx([-(0.01 + 0.09) / 2, -0.04 / 2])
    torch.manual_seed(0)
    sac = SAC(3, 5, SacConfig(hidden=8), action_split=(2, 3))
    feat, action = torch.randn(5, 3), torch.rand(5, 5)
    # Each head is its own MLP on (s, its own action part): Q_m(s, a^m), Q_s(s, a^s).
    qm = [net.parts[0](torch.cat([feat, action[:, :2]], -1))[:, 0] for net in (sac.q1, sac.q2)]
    qs = [net.parts[1](torch.cat([feat, action[:, 2:]], -1))[:, 0] for net in (sac.q1, sac.q2)]
    expected = torch.min(qm[0], qm[1]) + torch.min(qs[0], qs[1])
    assert torch.allclose(sac.q_value(feat, action), expected)


def test_a_head_never_sees_the_other_part_of_the_action():
    torch.manual_seed(1)
    sac = SAC(4, 5, SacConfig(hidden=16), action_split=(2, 3))
    feat, action = torch.randn(6, 4), torch.rand(6, 5) * 2 - 1
    sensory_moved, motor_moved = action.clone(), action.clone()
    sensory_moved[:, 2:] = -sensory_moved[:, 2:]
    motor_moved[:, :2] = -motor_moved[:, :2]
    for net in (sac.q1, sac.q2, sac.q1_target, sac.q2_target):
        base = sac.q_parts(net, feat, action)
        after_s, after_m = sac.q_parts(net, feat, sensory_moved), sac.q_parts(net, feat, motor_moved)
        assert torch.equal(after_s[:, 0], base[:, 0]) and not torch.allclose(after_s[:, 1], base[:, 1])
        assert torch.equal(after_m[:, 1], base[:, 1]) and not torch.allclose(after_m[:, 0], base[:, 0])
    # The actor: changing the sensory head's weights moves only the sensory mean and std.
    mu, log_std = sac.actor(feat)
    with torch.no_grad():
        for p in sac.actor.heads[1].parameters():
            p.add_(0.5)
    mu2, log_std2 = sac.actor(feat)
    assert torch.equal(mu2[:, :2], mu[:, :2]) and torch.equal(log_std2[:, :2], log_std[:, :2])
    assert not torch.allclose(mu2[:, 2:], mu[:, 2:])


def test_drq_linear_layers_start_orthogonal_with_zero_bias():
    cfg = method_config("drq", "smoke")
    agent = DrqAgent(cfg, 6, (3, 64, 64), 50, torch.device("cpu"), np.random.default_rng(0))
    linears = [m for m in agent.sac.modules() if isinstance(m, torch.nn.Linear)]
    assert len(linears) >= 7  # encoder head, actor, twin critics and their targets
    for m in linears:
        w = m.weight.detach()
        gram = w @ w.T if w.shape[0] <= w.shape[1] else w.T @ w  # orthonormal rows or columns
        assert torch.allclose(gram, torch.eye(gram.shape[0]), atol=1e-4) and torch.all(m.bias == 0)
    assert all(torch.equal(a, b) for a, b in zip(agent.sac.q1.parameters(), agent.sac.q1_target.parameters()))
    assert all(torch.equal(a, b) for a, b in zip(agent.encoder.parameters(), agent.sac.encoder_target.parameters()))


def test_joint_camera_methods_store_and_see_the_sensory_phase():
    """MF-joint: row t of the replay stores [t mod k == 0, (t mod k) / k] of its state, and a sampled
    transition's s and s' carry the phases of rows t-1 and t (k = 5, by hand)."""
    cfg = method_config("mf_joint", "smoke", ["sensor_every=5"])
    agent = DrqAgent(cfg, 6, (3, 64, 64), 100, torch.device("cpu"), np.random.default_rng(0))
    k = agent.sensor_every
    assert k == 5
    obs = {"pixels": np.zeros((3, 64, 64), np.uint8), "camera": np.full(3, 0.5, np.float32)}
    agent.begin_episode(obs, training=True)
    for t in range(12):
        agent.act(obs, sensor_due=(t % k == 0), mode="seed")
        agent.observe(obs, np.zeros(9, np.float32), 0.0, {}, training=True)
    stored = agent.replay.condition[:13]
    assert stored[:, 0].tolist() == [1.0 if t % 5 == 0 else 0.0 for t in range(13)]
    assert stored[:, 1].tolist() == pytest.approx([(t % 5) / 5 for t in range(13)])
    agent.rng = np.random.default_rng(7)
    batch = agent.sample_transitions(16)
    for cam, nxt in zip(batch["camera"], batch["next_camera"]):
        assert cam.shape == (5,) and np.allclose(cam[:3], 0.5)
        phase_s, phase_next = round(cam[4] * 5), round(nxt[4] * 5)
        assert phase_s == (phase_next - 1) % 5  # s is one step before s'
        assert cam[3] == float(phase_s == 0) and nxt[3] == float(phase_next == 0)
    assert len({round(c[4] * 5) for c in batch["camera"]}) > 1  # several phases were drawn
    with pytest.raises(RuntimeError, match="out of step"):
        agent.act(obs, sensor_due=True, mode="seed")  # agent step 12: 12 mod 5 != 0


def test_joint_methods_need_their_joint_action():
    cfg = method_config("mf_joint", "smoke")
    assert cfg.joint
    with pytest.raises(ValueError, match="mf_joint"):
        from baselines.drq import build_drq

        build_drq(AgentContext(cfg, 6, (3, 64, 64), 10, torch.device("cpu"), np.random.default_rng(0)))
    assert method_config("sugarl", "smoke", task="cheetah_run").sensory_dim() == 2  # SUGARL's fovea action
