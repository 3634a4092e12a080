"""The world model's loss as applied (moser.world_model.WorldModel.loss, moser.rssm).

Protects: KL balancing at the call site (the prior net gets `kl_balance` of the KL gradient,
the posterior the rest), the value of every loss term, the reward mask at episode starts, and
the RSSM reset at is_first (the posterior at a first step ignores the previous state and
action). The reference terms are computed here with torch.distributions and hand-written
Gaussian and masked-MSE formulas from the posteriors and priors the loss itself produced.
"""
from __future__ import annotations

import math

import pytest
import torch
from torch.distributions import Categorical, kl_divergence

from moser.config import make_config
from moser.rssm import RSSM
from moser.world_model import Batch, WorldModel

T, B = 5, 2


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def _model(**model) -> WorldModel:
    torch.manual_seed(0)
    cfg = make_config("smoke", {"model": {"condition": "action", "free_nats": 0.0} | model}).model
    return WorldModel(cfg, action_dim=2)


def _batch() -> Batch:
    g = torch.Generator().manual_seed(3)
    is_first = torch.zeros(T, B)
    is_first[0] = 1.0
    is_first[3, 1] = 1.0  # an episode start inside a sequence
    reward = torch.rand(T, B, generator=g)
    reward[is_first.bool()] = 50.0  # huge: a dropped mask would dominate the reward loss
    return Batch(pixels=torch.randint(0, 256, (T, B, 3, 64, 64), dtype=torch.uint8, generator=g),
                 action=torch.rand(T, B, 2, generator=g) * 2 - 1, reward=reward, is_first=is_first,
                 condition=torch.rand(T, B, 3, generator=g) * 2 - 1)


def _loss_with_states(wm: WorldModel, batch: Batch):
    """WorldModel.loss, plus the (post, prior) its RSSM produced (caught with a spy)."""
    seen = {}
    real = wm.rssm.observe

    def spy(*args, **kwargs):
        seen["post"], seen["prior"] = real(*args, **kwargs)
        return seen["post"], seen["prior"]

    wm.rssm.observe = spy
    try:
        total, scalars, post = wm.loss(batch)
    finally:
        del wm.rssm.observe
    return total, scalars, seen["post"], seen["prior"]


def _kl(lhs_logits, rhs_logits):
    """KL(lhs || rhs) of independent categoricals, summed over variables, averaged over (T, B)."""
    return kl_divergence(Categorical(logits=lhs_logits), Categorical(logits=rhs_logits)).sum(-1).mean()


def _hand_terms(wm: WorldModel, batch: Batch, post) -> tuple[torch.Tensor, torch.Tensor]:
    """Negative Gaussian log-likelihood and the masked reward MSE, written out."""
    feat = torch.cat([post["stoch"].flatten(-2), post["deter"]], -1)
    mean = wm.decoder(torch.cat([feat, batch.condition], -1))
    x = batch.pixels.float() / 255.0 - 0.5
    log_lik = (-0.5 * (x - mean) ** 2 - 0.5 * math.log(2 * math.pi)).flatten(-3).sum(-1)
    obs_loss = -log_lik.mean()
    valid = 1.0 - batch.is_first
    err = (wm.reward_head(feat).squeeze(-1) - batch.reward) ** 2
    reward_loss = 0.5 * (err * valid).sum() / valid.sum()
    return obs_loss, reward_loss


def test_loss_terms_match_hand_computation():
    wm, batch = _model(kl_scale=1.7), _batch()
    total, scalars, post, prior = _loss_with_states(wm, batch)
    obs_loss, reward_loss = _hand_terms(wm, batch, post)
    kl = _kl(post["logits"], prior["logits"])
    assert scalars["kl"] == pytest.approx(kl.item(), rel=1e-5)
    assert scalars["obs_loss"] == pytest.approx(obs_loss.item(), rel=1e-5)
    assert scalars["reward_loss"] == pytest.approx(reward_loss.item(), rel=1e-5)
    assert total.item() == pytest.approx((1.7 * kl + obs_loss + reward_loss).item(), rel=1e-5)


def test_reward_loss_ignores_first_steps():
    wm, batch = _model(), _batch()
    _, scalars, post, _ = _loss_with_states(wm, batch)
    with torch.no_grad():
        feat = torch.cat([post["stoch"].flatten(-2), post["deter"]], -1)
        pred = wm.reward_head(feat).squeeze(-1)
    keep = batch.is_first == 0
    expected = 0.5 * ((pred[keep] - batch.reward[keep]) ** 2).mean()  # only non-first rows, their mean
    assert scalars["reward_loss"] == pytest.approx(expected.item(), rel=1e-5)
    # The first rows carry reward 50: counting them would be far off.
    assert 0.5 * ((pred - batch.reward) ** 2).mean().item() > 10 * expected.item()


def _grads(loss, params):
    grads = torch.autograd.grad(loss, params, retain_graph=True, allow_unused=True)
    return [torch.zeros_like(p) if g is None else g for g, p in zip(grads, params)]


@pytest.mark.parametrize("balance", [0.8, 0.2])
def test_kl_balance_splits_gradient_between_prior_and_posterior(balance):
    wm, batch = _model(kl_balance=balance), _batch()
    total, _, post, prior = _loss_with_states(wm, batch)
    named = list(wm.named_parameters())
    params = [p for _, p in named]
    got = _grads(total, params)
    obs_loss, reward_loss = _hand_terms(wm, batch, post)
    to_prior = _grads(_kl(post["logits"].detach(), prior["logits"]), params)  # trains the prior
    to_post = _grads(_kl(post["logits"], prior["logits"].detach()), params)  # trains the posterior
    rest = _grads(obs_loss + reward_loss, params)
    prior_ids = {id(p) for p in wm.rssm.prior_net.parameters()}
    distinguishable = 0
    # Per parameter: the decoder's huge pixel gradient would hide the KL in one global norm.
    for (name, p), g, a, b, c in zip(named, got, to_prior, to_post, rest):
        expected = balance * a + (1 - balance) * b + c
        tol = 1e-4 * expected.norm() + 1e-8
        assert (g - expected).norm() < tol, name
        flipped = (1 - balance) * a + balance * b + c  # the split the other way round
        distinguishable += bool((flipped - expected).norm() > 100 * tol)
        if id(p) in prior_ids:  # the prior learns only from the KL, with `balance` of it
            assert c.abs().max() == 0 and a.norm() > 1e-3, name
    assert distinguishable >= 20  # encoder, RSSM, prior and posterior nets all see the split


# ----------------------------------------------------------------------------- RSSM reset
def _rssm() -> RSSM:
    torch.manual_seed(1)
    return RSSM(action_dim=2, embed=8, deter=6, hidden=6, stoch=3, classes=4)


def _random_state(rssm: RSSM, batch: int):
    logits = 3 * torch.randn(batch, rssm.stoch, rssm.classes)
    return {"deter": 2 * torch.randn(batch, rssm.deter), "logits": logits,
            "stoch": torch.nn.functional.one_hot(logits.argmax(-1), rssm.classes).float()}


def test_obs_step_resets_at_is_first():
    rssm = _rssm()
    state, action, embed = _random_state(rssm, 2), torch.tensor([[0.9, -0.8], [0.7, 0.6]]), torch.randn(2, 8)
    post, prior = rssm.obs_step(state, action, embed, is_first=torch.tensor([1.0, 0.0]))
    fresh_post, fresh_prior = rssm.obs_step(rssm.initial(2), torch.zeros(2, 2), embed)
    kept_post, kept_prior = rssm.obs_step(state, action, embed)
    # Row 0 starts an episode: as if from the zero state with a zero action.
    torch.testing.assert_close(post["deter"][0], fresh_post["deter"][0])
    torch.testing.assert_close(post["logits"][0], fresh_post["logits"][0])
    torch.testing.assert_close(prior["logits"][0], fresh_prior["logits"][0])
    # Row 1 continues: the previous state and action matter.
    torch.testing.assert_close(post["deter"][1], kept_post["deter"][1])
    torch.testing.assert_close(post["logits"][1], kept_post["logits"][1])
    assert (kept_post["deter"][0] - fresh_post["deter"][0]).abs().max() > 1e-3


def test_observe_resets_inside_a_sequence():
    rssm = _rssm()
    embed, actions = torch.randn(T, 2, 8), torch.rand(T, 2, 2) * 2 - 1  # nonzero action at the reset too
    is_first = torch.zeros(T, 2)
    is_first[0] = 1.0
    is_first[3, 0] = 1.0
    post, prior = rssm.observe(embed, actions, is_first)
    fresh_post, fresh_prior = rssm.obs_step(rssm.initial(2), torch.zeros(2, 2), embed[3])
    torch.testing.assert_close(post["deter"][3, 0], fresh_post["deter"][0])
    torch.testing.assert_close(post["logits"][3, 0], fresh_post["logits"][0])
    torch.testing.assert_close(prior["logits"][3, 0], fresh_prior["logits"][0])
    assert (post["deter"][3, 1] - fresh_post["deter"][1]).abs().max() > 1e-3  # column 1 carries on


def test_reward_mask_keeps_the_reward_of_a_window_start_that_is_no_episode_start():
    """Call site: a window sampled from the replay mid-episode. The replay forces is_first at its
    first row (the RSSM restarts there) but that row's reward is a real target; only the row that
    truly starts an episode is masked. Expected loss: the mean over the rows named here by hand."""
    import numpy as np

    from harness.replay import SequenceReplay

    replay = SequenceReplay(16, (3, 64, 64), 2, verbose=False)
    g = np.random.default_rng(0)
    for t in range(12):  # episodes start at rows 0 and 7; rewards 10 + t tell the rows apart
        replay.add(g.integers(0, 256, (3, 64, 64), dtype=np.uint8), g.uniform(-1, 1, 2), 10.0 + t, t in (0, 7),
                   g.uniform(-1, 1, 3), np.zeros(3))

    class Fixed(np.random.Generator):  # windows starting at rows 2 (mid-episode) and 5 (crosses row 7)
        def integers(self, *args, **kwargs):
            return np.array([2, 5])

    batch = replay.sample(2, T, Fixed(np.random.PCG64(0)))
    assert batch.is_first[0].tolist() == [1.0, 1.0]  # the RSSM restarts at every window
    # Reward targets kept: every row but row 7 (window 2, offset 2).
    expected_mask = torch.ones(T, B)
    expected_mask[2, 1] = 0.0
    assert torch.equal(batch.reward_mask, expected_mask)
    wm = _model()
    _, scalars, post, _ = _loss_with_states(wm, batch)
    with torch.no_grad():
        feat = torch.cat([post["stoch"].flatten(-2), post["deter"]], -1)
        pred = wm.reward_head(feat).squeeze(-1)
    keep = expected_mask.bool()
    expected = 0.5 * ((pred[keep] - batch.reward[keep]) ** 2).mean()
    assert scalars["reward_loss"] == pytest.approx(expected.item(), rel=1e-5)
