"""The motor actor-critic's training step on a toy world model (moser.motor).

Protects: the actor step ascends the imagined return (sign of the actor loss, the step being
taken at all), backpropagation through the frozen world model and critic (frozen() stops their
parameter gradients but lets the gradient reach the actions), and the critic changing only
through its own step on 0.5 * mean(gamma^t (V - R)^2). The toy RSSM keeps the real `imagine`
but a linear transition: deter' = deter + a @ gain, and a reward head reading deter[0], so the
reward rises with action coordinate 0.
"""
from __future__ import annotations

import pytest
import torch
from torch import nn

import moser.motor as motor_mod
from moser.config import make_config
from moser.motor import MotorActorCritic, frozen
from moser.rssm import RSSM

N, DETER = 64, 3


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


class ToyRSSM(RSSM):
    """RSSM whose prior transition is linear in the action (its only parameter is `gain`)."""

    def __init__(self):
        super().__init__(action_dim=2, embed=4, deter=DETER, hidden=4, stoch=1, classes=2)
        for p in list(self.parameters()):
            p.requires_grad_(False)  # the real sub-nets are unused here
        self.gain = nn.Parameter(torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))  # a_0 -> deter_0

    def img_step(self, state, action, generator=None):
        return {"deter": state["deter"] + action @ self.gain, "logits": state["logits"], "stoch": state["stoch"]}


def _setup():
    torch.manual_seed(0)
    rssm = ToyRSSM()
    reward_head = nn.Linear(rssm.feat_size, 1)
    with torch.no_grad():
        reward_head.weight.zero_()
        reward_head.weight[0, rssm.stoch * rssm.classes] = 1.0  # r = deter_0
        reward_head.bias.zero_()
    cfg = make_config("smoke", {"motor": dict(actor_lr=3e-3, critic_lr=1e-3, init_std=1.0)}).motor
    motor = MotorActorCritic(rssm.feat_size, 2, cfg)
    with torch.no_grad():
        motor.critic[-1].weight.zero_()  # V = 0 at first: the return is the reward sum
        motor.critic[-1].bias.zero_()
    start = {"deter": torch.randn(N, DETER), "logits": torch.zeros(N, 1, 2),
             "stoch": torch.nn.functional.one_hot(torch.randint(0, 2, (N, 1)), 2).float()}
    return rssm, reward_head, motor, start


@torch.no_grad()
def _imagined_reward(rssm, reward_head, motor, start, seed=123):
    """Mean summed imagined reward over the horizon, with fixed action noise."""
    torch.manual_seed(seed)
    states, _ = rssm.imagine(motor.actor, start, motor.cfg.horizon)
    return reward_head(rssm.feat(states)[1:]).sum(0).mean().item()


def test_actor_steps_raise_imagined_return():
    rssm, reward_head, motor, start = _setup()
    before = _imagined_reward(rssm, reward_head, motor, start)
    for i in range(10):
        torch.manual_seed(i)
        motor.train_step(rssm, reward_head, start)
    after = _imagined_reward(rssm, reward_head, motor, start)
    # Horizon 5: sum_t deter_0 grows by up to 15 when every a_0 -> 1.
    assert after > before + 0.5, (before, after)


def test_world_model_frozen_and_critic_moves_only_in_its_own_step(monkeypatch):
    rssm, reward_head, motor, start = _setup()
    for p in motor.critic.parameters():  # a nonzero critic, so its gradient is informative
        p.data.add_(0.1 * torch.randn_like(p))
    wm_before = [p.detach().clone() for p in [*rssm.parameters(), *reward_head.parameters()]]
    critic_before = [p.detach().clone() for p in motor.critic.parameters()]
    actor_before = [p.detach().clone() for p in motor.actor.parameters()]
    # Spies (they rely on train_step calling motor.value on all H+1 imagined features first, and
    # on the module-level lambda_returns): they record what the critic step must regress on.
    seen = {"value_inputs": []}
    real_returns, real_value, real_step = motor_mod.lambda_returns, motor.value, motor.critic_opt.step

    def returns_spy(reward, value, gamma, lam):
        seen["returns"] = real_returns(reward, value, gamma, lam)
        return seen["returns"]

    def value_spy(feat):
        seen["value_inputs"].append(feat.detach())
        return real_value(feat)

    def step_spy(*args, **kwargs):
        # At the critic's step: the critic is as it was (the actor step did not touch it), the
        # actor has already moved, and the critic's gradient is that of its own loss only.
        seen["critic_at_step"] = [p.detach().clone() for p in motor.critic.parameters()]
        seen["critic_grad"] = [p.grad.clone() for p in motor.critic.parameters()]
        seen["actor_at_step"] = [p.detach().clone() for p in motor.actor.parameters()]
        return real_step(*args, **kwargs)

    monkeypatch.setattr(motor_mod, "lambda_returns", returns_spy)
    monkeypatch.setattr(motor, "value", value_spy)
    monkeypatch.setattr(motor.critic_opt, "step", step_spy)
    torch.manual_seed(4)
    scalars = motor.train_step(rssm, reward_head, start)

    # World model: unchanged and no gradient accumulated in it.
    after = [*rssm.parameters(), *reward_head.parameters()]
    assert all(torch.equal(a, b) for a, b in zip(wm_before, after))
    assert all(p.grad is None for p in after)
    assert all(torch.equal(a, b) for a, b in zip(critic_before, seen["critic_at_step"]))
    assert any(not torch.equal(a, b) for a, b in zip(actor_before, seen["actor_at_step"]))
    assert any(not torch.equal(a, b.detach()) for a, b in zip(critic_before, motor.critic.parameters()))

    feat, returns = seen["value_inputs"][0], seen["returns"].detach()
    horizon, gamma = motor.cfg.horizon, motor.cfg.gamma
    weight = gamma ** torch.arange(horizon, dtype=feat.dtype).unsqueeze(-1)
    assert scalars["actor_loss"] == pytest.approx(-(weight * returns).mean().item(), rel=1e-5)
    critic = [p.detach().clone().requires_grad_(True) for p in critic_before]
    # The critic MLP (Linear, ELU, ..., Linear) evaluated by hand on the pre-step parameters.
    x = feat[:-1]
    pairs = list(zip(critic[::2], critic[1::2]))
    for i, (w, b) in enumerate(pairs):
        x = torch.nn.functional.linear(x, w, b)
        x = torch.nn.functional.elu(x) if i < len(pairs) - 1 else x
    hand_loss = 0.5 * (weight * (x.squeeze(-1) - returns).pow(2)).mean()
    assert scalars["critic_loss"] == pytest.approx(hand_loss.item(), rel=1e-5)
    hand_grad = torch.autograd.grad(hand_loss, critic)
    for g, h in zip(seen["critic_grad"], hand_grad):
        torch.testing.assert_close(g, h, rtol=1e-4, atol=1e-7)


def test_frozen_stops_parameter_grads_but_not_the_flow():
    torch.manual_seed(0)
    net = nn.Linear(3, 2)
    fixed = nn.Linear(2, 2)
    fixed.weight.requires_grad_(False)  # already frozen: must stay frozen afterwards
    x = torch.randn(4, 3, requires_grad=True)
    with frozen(net, fixed):
        assert not any(p.requires_grad for p in [*net.parameters(), *fixed.parameters()])
        fixed(net(x)).sum().backward()
    assert net.weight.grad is None and net.bias.grad is None and fixed.bias.grad is None
    # d/dx sum(W2 (W1 x + b1) + b2) = 1^T W2 W1 for each row.
    expected = (torch.ones(1, 2) @ fixed.weight @ net.weight).detach().expand(4, 3)
    torch.testing.assert_close(x.grad, expected)
    assert net.weight.requires_grad and net.bias.requires_grad and fixed.bias.requires_grad
    assert not fixed.weight.requires_grad
