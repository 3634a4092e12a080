"""SUGARL on DrQ-v2 (baselines/sugarl.py): how r_sm reaches the critic's target (the released batch
mean and the paper's per-transition variant), the released and DrQ-v2 bootstraps, the inverse
model's input (conv maps, s detached) and its trunk's gradient, the diagnostic metrics, and the
parts as elicassion/sugarl builds them. The entry points run in tests/test_baselines.py."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from agentcases import critic_loss, filled_agent, pixels, target_value, windows
from baselines.sugarl import build_sugarl
from harness.agent import AgentContext
from harness.config import ConfigError
from reproduce.registry import method_config

WALKER_SCALE = 290 / 500  # sugarl common/utils.py get_sugarl_reward_scale_dmc, walker walk


def _inverse_by_hand(agent, idx, valid):
    """(rep of s_t, rep of s_{t+1}, r_sm of the inverse model before its step, a^m) from the replay."""
    rep, step_rep = agent.encoder(pixels(agent, idx[0])), agent.encoder(pixels(agent, idx[1]))
    motor = torch.as_tensor(agent.replay.action[idx[1]][:, : agent.motor_dim])
    r_sm = -(agent.inverse(rep, step_rep) - motor).pow(2).mean(-1)
    return rep, step_rep, r_sm, motor


@pytest.mark.parametrize("mode, td", [("batch_mean", "release"), ("per_transition", "release"), ("batch_mean", "nstep")])
def test_sugarl_critic_target_by_hand(mode, td):
    """release: y = R_t + scale * r_sm + gamma^2 V(s_{t+1}) (common/buffer.py: the 3-step return, the
    one-step next observation, discount gamma^(n-1)); nstep: + gamma^3 V(s_{t+3}). batch_mean: r_sm is
    the mean over the batch's transitions (the (B,1) + (B,) broadcast of drqv2_dmc_sugarl.py)."""
    agent = filled_agent("sugarl", ["batch=32", f"r_sm_mode={mode}", f"td_target={td}"])
    assert agent.scale == pytest.approx(WALKER_SCALE) and agent.nstep == 3
    idx, valid = windows(agent, 3)
    reward = torch.as_tensor(sum(0.5**i * agent.replay.reward[idx[1 + i]] for i in range(3)))
    with torch.no_grad():
        rep, step_rep, r_sm, _ = _inverse_by_hand(agent, idx, valid)
        bonus = (valid * r_sm).sum() / valid.sum() if mode == "batch_mean" else r_sm
        if td == "release":
            bootstrap = 0.5**2 * target_value(agent, step_rep)
        else:
            bootstrap = 0.5**3 * target_value(agent, agent.encoder(pixels(agent, idx[3])))
        target = reward + WALKER_SCALE * bonus + bootstrap
        expected = critic_loss(agent, rep, torch.as_tensor(agent.replay.action[idx[1]]), target, valid)
    assert 0 < valid.sum() < len(valid)
    assert r_sm.std() > 1e-3  # per-transition and batch-mean targets differ on this batch
    assert agent.train(1)["critic_loss"] == pytest.approx(expected.item(), rel=1e-5)


@pytest.mark.parametrize("td", ["release", "nstep"])
def test_inverse_model_reads_the_conv_maps_of_s_detached_and_of_s_next(td):
    agent = filled_agent("sugarl", ["batch=16", f"td_target={td}"])
    idx, valid = windows(agent, 3)
    with torch.no_grad():  # the conv maps before the update's steps
        want_rep, want_next, far = (agent.encoder(pixels(agent, idx[k])) for k in (0, 1, 3))
    seen = {}
    real = agent.inverse.forward
    agent.inverse.forward = lambda *args: seen.setdefault("args", args) and real(*args)
    agent.train(1)
    rep, next_rep, state, next_state = seen["args"]
    assert rep.shape == next_rep.shape == (16, agent.encoder.repr_dim) and state is None and next_state is None
    assert not rep.requires_grad and not next_rep.requires_grad
    ok = valid > 0  # (a window that crosses an episode start is no transition: weight 0 wherever it goes)
    assert ok.sum() > 8
    assert torch.allclose(rep[ok], want_rep[ok], atol=1e-6) and torch.allclose(next_rep[ok], want_next[ok], atol=1e-6)
    assert not torch.allclose(next_rep[ok], far[ok])  # s_{t+1}, not s_{t+3}


def test_inverse_trunk_learns_from_the_inverse_loss_only():
    agent = filled_agent("sugarl", ["batch=16"])
    others = {k: list(getattr(agent, k).parameters()) for k in ("encoder", "actor", "critic")}
    inverse_ids = {id(p) for p in agent.inverse.parameters()}
    assert {id(p) for g in agent.inverse_opt.param_groups for p in g["params"]} == inverse_ids  # trunk included
    for opt in (agent.encoder_opt, agent.actor_opt, agent.critic_opt):
        assert not inverse_ids & {id(p) for g in opt.param_groups for p in g["params"]}
    trunk = agent.inverse.trunk[0].weight
    before = trunk.detach().clone()
    at_step = {}
    real_step = agent.inverse_opt.step

    def inverse_step():
        assert all(p.grad is None for ps in others.values() for p in ps)  # the inverse loss reached no other net
        at_step["grad"] = trunk.grad.clone()
        real_step()

    agent.inverse_opt.step = inverse_step
    agent.train(1)
    assert at_step["grad"].abs().sum() > 0 and not torch.equal(trunk.detach(), before)
    assert torch.equal(trunk.grad, at_step["grad"])  # the critic and actor losses added nothing to it


def test_diagnostic_metrics_are_the_inverse_loss_and_the_loss_of_predicting_the_batch_mean():
    agent = filled_agent("sugarl", ["batch=32"])
    idx, valid = windows(agent, 3)
    with torch.no_grad():
        _, _, r_sm, motor = _inverse_by_hand(agent, idx, valid)
    w = valid / valid.sum()
    mean = (w[:, None] * motor).sum(0)
    out = agent.train(1)
    assert out["inverse_loss"] == pytest.approx((w * -r_sm).sum().item(), rel=1e-5)
    assert out["motor_action_var"] == pytest.approx((w * (motor - mean).pow(2).mean(-1)).sum().item(), rel=1e-5)
    assert out["sugarl_reward"] == pytest.approx((w * r_sm).sum().item(), rel=1e-5)
    assert {"inverse_loss", "motor_action_var"} <= set(agent.metrics)


@pytest.mark.parametrize("method, sensor_dim, state_dim", [("sugarl", 2, 0), ("sugarl_camera", 3, 5)])
def test_sugarl_parts_as_the_original(method, sensor_dim, state_dim):
    cfg = method_config(method, "paper")
    shape = (3, 84, 84) if method == "sugarl" else (3, 64, 64)
    agent = build_sugarl(AgentContext(cfg, 6, shape, 50, torch.device("cpu"), np.random.default_rng(0)))
    assert [h[-1].out_features for h in agent.actor.heads] == [6, sensor_dim]  # ActiveActor: motor and sensory heads
    assert len(agent.critic.q1.parts) == len(agent.critic.q2.parts) == 2  # ActiveCritic: per-part twins
    assert agent.state_dim == state_dim and agent.actor.heads[0][0].in_features == 50 + state_dim
    repr_dim = 32 * 35 * 35 if method == "sugarl" else 32 * 25 * 25  # 84 px: 41, 39, 37, 35; 64 px: 31, 29, 27, 25
    assert agent.encoder.repr_dim == repr_dim
    trunk, net = agent.inverse.trunk, agent.inverse.pred_net
    assert (trunk[0].in_features, trunk[0].out_features) == (2 * repr_dim, 100) and isinstance(trunk[1], torch.nn.LayerNorm)
    assert net[0].in_features == 100 + 2 * state_dim and net[0].out_features == net[2].out_features == 1024
    assert net[-1].out_features == 6 and agent.inverse_opt.param_groups[0]["lr"] == 1e-4
    bound = 1 / np.sqrt(2 * repr_dim)  # torch's default Linear init, not DrQ-v2's orthogonal one
    assert trunk[0].weight.abs().max() <= bound and trunk[0].bias.abs().max() > 0
    assert (agent.nstep, agent.batch, agent.schedule) == (3, 256, (1.0, 0.1, 50_000.0))
    assert cfg.seed_env_steps == 4000 and cfg.precision == "fp32" and cfg.replay_capacity == 100_000
    assert cfg.r_sm_mode == "batch_mean" and cfg.td_target == "release"


def test_sugarl_options_are_checked():
    with pytest.raises(ConfigError, match="r_sm_mode"):
        method_config("sugarl", "smoke", ["r_sm_mode=mean"])
    with pytest.raises(ConfigError, match="td_target"):
        method_config("sugarl", "smoke", ["td_target=two"])
    with pytest.raises(ConfigError, match="frame_stack"):
        method_config("sugarl", "smoke", ["frame_stack=3"])
    assert method_config("sugarl_camera", "smoke").sensor_phase
