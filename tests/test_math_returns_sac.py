"""Learning math of the returns and of the sensory SAC, checked against independent references.

Protects: moser.motor.lambda_returns (TD(lambda) against a hand recursion and the explicit
n-step mixture) and moser.sensory_sac.SensorySAC (with the SAC it builds on: soft target, critic/actor/alpha losses, the direction of
the temperature step, Polyak averaging, the tanh-Gaussian log-probability). Every expected value
is computed here from the networks' raw outputs, torch.distributions or closed forms; the noise
of the reparameterised samples is reproduced by re-seeding torch before each call.
"""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch
from torch.distributions import Independent, Normal, TanhTransform, TransformedDistribution

from harness.config import ConfigError
from moser.config import make_config
from moser.motor import lambda_returns
from moser.sensory_sac import SensorySAC


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


GAMMA = 0.9
# Varying rewards and values (batch of 2), so no lambda makes every target the same fixed point.
REWARD = torch.tensor([[1.0, 0.2], [-2.0, 1.5], [0.5, -0.7], [3.0, 0.0]], dtype=torch.float64)
VALUE = torch.tensor([[0.3, -1.0], [2.0, 0.5], [-1.0, 2.5], [4.0, -3.0], [5.0, 1.0]], dtype=torch.float64)


def _n_step(t: int, n: int, b: int) -> float:
    """G^(n)_t = sum_{k<n} g^k r_{t+k} + g^n V_{t+n} for batch column b."""
    return sum(GAMMA**k * REWARD[t + k, b].item() for k in range(n)) + GAMMA**n * VALUE[t + n, b].item()


def _lambda_mixture(lam: float) -> torch.Tensor:
    """The lambda-return as an explicit mixture of n-step returns truncated at the horizon H:
    (1-lam) sum_{n=1}^{H-t-1} lam^{n-1} G^(n)_t + lam^{H-t-1} G^(H-t)_t."""
    horizon, batch = REWARD.shape
    out = torch.zeros(horizon, batch, dtype=torch.float64)
    for b in range(batch):
        for t in range(horizon):
            rest = horizon - t
            mix = sum((1 - lam) * lam ** (n - 1) * _n_step(t, n, b) for n in range(1, rest))
            out[t, b] = mix + lam ** (rest - 1) * _n_step(t, rest, b)
    return out


def test_lambda_zero_is_one_step_td():
    expected = REWARD + GAMMA * VALUE[1:]  # r_t + g V(s_{t+1})
    torch.testing.assert_close(lambda_returns(REWARD, VALUE, GAMMA, 0.0), expected)


def test_lambda_one_is_discounted_sum_with_final_bootstrap():
    horizon = REWARD.shape[0]
    expected = torch.stack([
        sum(GAMMA ** (k - t) * REWARD[k] for k in range(t, horizon)) + GAMMA ** (horizon - t) * VALUE[horizon]
        for t in range(horizon)])
    torch.testing.assert_close(lambda_returns(REWARD, VALUE, GAMMA, 1.0), expected)


@pytest.mark.parametrize("lam", [0.0, 0.5, 0.95, 1.0])
def test_lambda_returns_equal_n_step_mixture(lam):
    torch.testing.assert_close(lambda_returns(REWARD, VALUE, GAMMA, lam), _lambda_mixture(lam))


def test_lambda_returns_first_step_by_hand():
    # H = 2, lam = 0.5, g = 0.5, worked by hand:
    # R_1 = r_1 + g V_2 = 1 + 0.5*4 = 3;  R_0 = r_0 + g((1-lam) V_1 + lam R_1) = 2 + 0.5(0.5*(-2) + 0.5*3) = 2.25
    out = lambda_returns(torch.tensor([[2.0], [1.0]]), torch.tensor([[7.0], [-2.0], [4.0]]), 0.5, 0.5)
    torch.testing.assert_close(out, torch.tensor([[2.25], [3.0]]))


# ----------------------------------------------------------------------------- SAC
def _sac(**sensory) -> SensorySAC:
    torch.manual_seed(0)
    # alpha 0.5 makes the entropy terms large next to Q; distinct lrs so no step is invisible.
    base = dict(hidden=32, init_alpha=0.5, tau=0.3, actor_lr=1e-3, critic_lr=1e-3, alpha_lr=1e-2, target_entropy=-3.0)
    cfg = make_config("smoke", {"sensory": base | sensory}).sensory
    return SensorySAC(cfg)


def _batch(n: int = 64) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(1)
    not_done = np.ones(n, np.float32)
    not_done[::3] = 0.0  # some terminals: no bootstrap there
    return {"obs": rng.uniform(0, 1, (n, 3)).astype(np.float32), "action": rng.uniform(-1, 1, (n, 3)).astype(np.float32),
            "reward": rng.normal(0.5, 1.0, n).astype(np.float32), "next_obs": rng.uniform(0, 1, (n, 3)).astype(np.float32),
            "not_done": not_done}


def _tensors(batch):
    return {k: torch.as_tensor(v) for k, v in batch.items()}


def _ref_sample(actor, obs, eps):
    """Action and log-prob of the tanh-Gaussian from the actor's (mu, log_std) and given noise,
    with the density from torch.distributions (Normal log-prob minus TanhTransform's log-det)."""
    mu, log_std = actor(obs)
    pre = mu + log_std.exp() * eps
    action = torch.tanh(pre)
    logp = Normal(mu, log_std.exp()).log_prob(pre).sum(-1) - TanhTransform().log_abs_det_jacobian(pre, action).sum(-1)
    return action, logp


def _q(net, obs, action):
    return net(torch.cat([obs, action], -1)).squeeze(-1)


def test_tanh_gaussian_log_prob_matches_torch_distributions():
    # The usual bounds [-5, 2] (std near e^-1.5 at init): torch's float64 TanhTransform inverts tanh
    # accurately only for such |pre|; the release's [-2, 5] saturates tanh (next test).
    sac = _sac(log_std_min=-5.0, log_std_max=2.0)
    obs = torch.rand(200, 3)
    torch.manual_seed(5)
    action, logp = sac.actor.sample(obs)
    torch.manual_seed(5)
    eps = torch.randn(200, 3)
    mu, log_std = sac.actor(obs)
    pre = (mu + log_std.exp() * eps).double()
    dist = TransformedDistribution(Independent(Normal(mu.double(), log_std.exp().double()), 1), [TanhTransform()])
    torch.testing.assert_close(action.double(), torch.tanh(pre), rtol=1e-5, atol=1e-6)
    # atanh(tanh(pre)) is accurate in float64 for these |pre| (std is near e^-1.5 at init).
    torch.testing.assert_close(logp.double(), dist.log_prob(torch.tanh(pre)), rtol=1e-4, atol=1e-4)
    # The tanh Jacobian raises the density of the squashed variable: logp >= Gaussian logp.
    assert torch.all(logp.double() >= Normal(mu.double(), log_std.exp().double()).log_prob(pre).sum(-1) - 1e-5)


def test_tanh_gaussian_log_prob_at_the_release_bounds_by_hand():
    """The default sensory bounds [-2, 5] (std about 4.5 at init): the density of tanh(pre), from pre,
    is the Gaussian's minus log(1 - tanh(pre)^2) = -2 log cosh(pre), written with cosh's own identity
    log cosh x = |x| + log(1 + e^(-2|x|)) - log 2 (tanh itself rounds to 1 for the saturated samples)."""
    sac = _sac()
    assert (sac.cfg.log_std_min, sac.cfg.log_std_max) == (-2.0, 5.0)
    obs = torch.rand(200, 3)
    torch.manual_seed(5)
    _, logp = sac.actor.sample(obs)
    torch.manual_seed(5)
    eps = torch.randn(200, 3)
    mu, log_std = sac.actor(obs)
    assert log_std.exp().mean() > 2.0  # the release's wide initial exploration
    pre = (mu + log_std.exp() * eps).double()
    gauss = Normal(mu.double(), log_std.exp().double()).log_prob(pre).sum(-1)
    log_cosh = pre.abs() + torch.log1p(torch.exp(-2 * pre.abs())) - math.log(2)
    expected = gauss + (2 * log_cosh).sum(-1)
    torch.testing.assert_close(logp.double(), expected, rtol=1e-4, atol=1e-3)


def test_critic_loss_is_mse_to_soft_min_twin_target():
    sac = _sac()
    b = _tensors(_batch())
    # Targets must differ from each other and from the online critics for min/max to matter.
    for p in sac.q2_target.parameters():
        p.data.add_(0.3 * torch.randn_like(p))
    torch.manual_seed(11)
    loss = sac.critic_loss(b)
    torch.manual_seed(11)
    eps = torch.randn(len(b["obs"]), 3)
    with torch.no_grad():
        a_next, logp_next = _ref_sample(sac.actor, b["next_obs"], eps)
        q1t, q2t = _q(sac.q1_target, b["next_obs"], a_next), _q(sac.q2_target, b["next_obs"], a_next)
        assert (q1t - q2t).abs().mean() > 0.05  # the twin targets really differ
        alpha = math.exp(sac.log_alpha.item())
        soft = torch.minimum(q1t, q2t) - alpha * logp_next
        target = b["reward"] + sac.cfg.gamma * b["not_done"] * soft
        q1, q2 = _q(sac.q1, b["obs"], b["action"]), _q(sac.q2, b["obs"], b["action"])
        expected = ((q1 - target) ** 2).mean() + ((q2 - target) ** 2).mean()
        # A target without the entropy term would differ by about this much: the test sees it.
        no_entropy = b["reward"] + sac.cfg.gamma * b["not_done"] * torch.minimum(q1t, q2t)
        alt = ((q1 - no_entropy) ** 2).mean() + ((q2 - no_entropy) ** 2).mean()
    assert abs(alt - expected) > 1e-2
    assert loss.item() == pytest.approx(expected.item(), rel=1e-5, abs=1e-6)


def test_update_actor_and_alpha_losses_and_polyak_step():
    sac = _sac()
    batch = _batch()
    b = _tensors(batch)
    before = copy.deepcopy(sac)
    torch.manual_seed(21)
    scalars = sac.update(batch)
    torch.manual_seed(21)
    _eps_next = torch.randn(len(b["obs"]), 3)  # drawn by the critic target, first
    eps = torch.randn(len(b["obs"]), 3)
    alpha = math.exp(before.log_alpha.item())
    with torch.no_grad():
        # Actor step: pre-update actor, post-critic-step critics (the actor step uses those).
        action, logp = _ref_sample(before.actor, b["obs"], eps)
        q_min = torch.minimum(_q(sac.q1, b["obs"], action), _q(sac.q2, b["obs"], action))
        q_max = torch.maximum(_q(sac.q1, b["obs"], action), _q(sac.q2, b["obs"], action))
        actor_loss = (alpha * logp - q_min).mean()
        assert abs((alpha * logp - q_max).mean() - actor_loss) > 1e-3  # min vs max is visible
        alpha_loss = (alpha * (-logp + 3.0)).mean()  # target entropy -3
    assert scalars["sensor_actor_loss"] == pytest.approx(actor_loss.item(), rel=1e-5, abs=1e-6)
    assert scalars["sensor_alpha_loss"] == pytest.approx(alpha_loss.item(), rel=1e-5, abs=1e-6)
    assert scalars["sensor_entropy"] == pytest.approx(-logp.mean().item(), rel=1e-5, abs=1e-6)
    # The actor step lowered the actor objective on the same noise and critics.
    with torch.no_grad():
        new_action, new_logp = _ref_sample(sac.actor, b["obs"], eps)
        new_q = torch.minimum(_q(sac.q1, b["obs"], new_action), _q(sac.q2, b["obs"], new_action))
        assert (alpha * new_logp - new_q).mean() < actor_loss
    # Polyak: target <- (1 - tau) target + tau online (online read after the update: the actor
    # and alpha steps do not touch the critics).
    tau = sac.cfg.tau
    for net, tgt, old_tgt in ((sac.q1, sac.q1_target, before.q1_target), (sac.q2, sac.q2_target, before.q2_target)):
        for p, tp, old in zip(net.parameters(), tgt.parameters(), old_tgt.parameters()):
            torch.testing.assert_close(tp.data, (1 - tau) * old.data + tau * p.data, rtol=1e-5, atol=1e-6)
    # The online critics moved by their own step, not towards the targets.
    moved = sum((p - q).abs().sum().item() for p, q in zip(sac.q1.parameters(), before.q1.parameters()))
    assert moved > 0


@pytest.mark.parametrize("target_entropy,direction", [(3.0, +1), (-30.0, -1)])
def test_alpha_rises_when_entropy_below_target(target_entropy, direction):
    # Max entropy of a tanh-squashed 3-D action is 3 ln 2 < 3, so target 3 is always above the
    # entropy (alpha must grow); target -30 is always below it (alpha must shrink).
    sac = _sac(target_entropy=target_entropy)
    before = sac.log_alpha.item()
    torch.manual_seed(3)
    scalars = sac.update(_batch())
    assert (scalars["sensor_entropy"] < target_entropy) == (direction > 0)
    assert direction * (sac.log_alpha.item() - before) > 1e-3


def test_alpha_loss_gradient_sign_by_hand():
    # d/d(log_alpha) of mean(alpha (-logp - H*)) = alpha (H - H*), H = -mean logp: with the
    # entropy below target the gradient is negative, so gradient descent raises alpha.
    sac = _sac(target_entropy=3.0)
    sac.alpha_opt = torch.optim.SGD([sac.log_alpha], lr=1.0)
    before = sac.log_alpha.item()
    torch.manual_seed(8)
    scalars = sac.update(_batch())
    entropy = scalars["sensor_entropy"]
    expected_step = -math.exp(before) * (entropy - 3.0)  # -lr * gradient
    assert sac.log_alpha.item() - before == pytest.approx(expected_step, rel=1e-4)


def test_sensory_reward_baseline_subtracts_the_running_mean_of_earlier_blocks():
    rng = np.random.default_rng(0)
    obs = np.zeros(3, np.float32)
    rewards = [1.0, 2.0, 4.0, 4.0]
    sac = _sac(reward_baseline=0.5, batch=100)  # no update: only what is stored
    for r in rewards:
        sac.observe(obs, obs, r, obs, False, rng)
    # By hand: b = 1 (the first r) -> stored 0; b -> 1.5 after r = 2 (stored 2 - 1 = 1); r = 4: stored
    # 4 - 1.5 = 2.5, b -> 2.75; r = 4: stored 1.25, b -> 3.375.
    assert sac.replay.data["reward"][:4].tolist() == pytest.approx([0.0, 1.0, 2.5, 1.25])
    assert sac.baseline == pytest.approx(3.375)
    restored = _sac(reward_baseline=0.5, batch=100)
    restored.restore(sac.checkpoint())
    assert restored.baseline == pytest.approx(3.375)  # a resumed run keeps centring where it was
    plain = _sac(batch=100)  # the default (the release): r^s stored as is
    for r in rewards:
        plain.observe(obs, obs, r, obs, False, rng)
    assert plain.replay.data["reward"][:4].tolist() == pytest.approx(rewards) and plain.baseline is None
    with pytest.raises(ConfigError, match="reward_baseline"):
        make_config("smoke", ["sensory.reward_baseline=2"])
