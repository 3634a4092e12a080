"""The sensory policy's intrinsic rewards as block_reward computes them (moser.intrinsic).

Protects: AMIM uses the posterior (and info_gain = H(prior) - H(post)), NFP decodes with the
block's own view condition and pixels, FRM keeps the reward head's sign, and each weight
multiplies its own term. Prior and posterior are genuinely different distributions, the
decoder is made to depend strongly on the condition and the reward head is clearly positive,
so each of those bugs moves the result far beyond the tolerance. References are computed here
with torch.distributions and the Gaussian log-density written out.
"""
from __future__ import annotations

import math

import pytest
import torch
from torch.distributions import Categorical

from moser.config import make_config
from moser.intrinsic import SensoryBlock, amim_reward, block_reward
from moser.world_model import WorldModel

K = 3  # frames per block


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def _world_model() -> WorldModel:
    torch.manual_seed(0)
    wm = WorldModel(make_config("smoke").model, action_dim=2)  # condition 'action' (3-D)
    with torch.no_grad():
        wm.decoder.fc.weight[:, -3:] *= 1000.0  # the view condition now moves every pixel a lot
        wm.reward_head[-1].bias.fill_(2.5)  # a clearly positive reward prediction
    return wm


def _frames(wm: WorldModel) -> list[tuple]:
    g = torch.Generator().manual_seed(7)
    s, c = wm.rssm.stoch, wm.rssm.classes
    frames = []
    for i in range(K):
        post = 4.0 * torch.randn(1, s, c, generator=g)  # sharp posterior
        prior = 0.5 * torch.randn(1, s, c, generator=g)  # broad prior, unrelated to the posterior
        feat = torch.randn(1, wm.rssm.feat_size, generator=g)
        cond = torch.tensor([[0.4, -0.6, 0.9]]) + 0.1 * i  # nonzero, different per frame
        with torch.no_grad():  # frames the decoder explains well under their own condition
            pixels = ((wm.decode(feat, cond) + 0.5) * 255).round().clamp(0, 255).to(torch.uint8)
        frames.append((post, prior, feat, cond, pixels, 0.25 * i))
    return frames


def _block(wm: WorldModel) -> SensoryBlock:
    block = SensoryBlock([0.3, 0.5, 0.25], [0.4, -0.6, 0.9])
    for frame in _frames(wm):
        block.add_frame(*frame)
    return block


def _entropy(logits_list) -> torch.Tensor:
    """Mean over frames of the summed entropy of the independent categoricals."""
    return torch.stack([Categorical(logits=lg).entropy().sum() for lg in logits_list]).mean()


def _nfp(wm, feats, conds, pixels_list) -> float:
    """Mean over frames of sum over pixels of log N(x; mu, 1), x = pixels/255 - 0.5."""
    vals = []
    with torch.no_grad():
        for f, cnd, px in zip(feats, conds, pixels_list):
            mu = wm.decode(f, cnd)
            x = px.double() / 255.0 - 0.5
            vals.append((-0.5 * (x - mu.double()) ** 2 - 0.5 * math.log(2 * math.pi)).sum())
    return torch.stack(vals).mean().item()


def _cfg(**intrinsic):
    return make_config("smoke", {"intrinsic": intrinsic}).intrinsic


def test_amim_is_the_information_gain_by_default_and_minus_posterior_entropy_when_literal():
    wm = _world_model()
    block = _block(wm)
    h_post, h_prior = _entropy(block.post_logits).item(), _entropy(block.prior_logits).item()
    assert h_prior - h_post > 1.0  # the two really differ
    reward, terms = block_reward(wm, block, _cfg(amim=1.0, nfp=0.0, frm=0.0))
    assert terms["amim"] == pytest.approx(h_prior - h_post, rel=1e-5) and reward == pytest.approx(h_prior - h_post, rel=1e-5)
    _, terms = block_reward(wm, block, _cfg(amim=1.0, nfp=0.0, frm=0.0, amim_form="posterior_entropy"))
    assert terms["amim"] == pytest.approx(-h_post, rel=1e-5)


def test_amim_reward_by_hand_two_classes():
    # post p = (0.9, 0.1): H = 0.325083; prior uniform: H = ln 2.
    post = torch.log(torch.tensor([[[0.9, 0.1]]]))
    prior = torch.zeros(1, 1, 2)
    h = -(0.9 * math.log(0.9) + 0.1 * math.log(0.1))
    assert amim_reward(post, prior, "posterior_entropy").item() == pytest.approx(-h, rel=1e-6)
    assert amim_reward(post, prior, "info_gain").item() == pytest.approx(math.log(2) - h, rel=1e-6)


def test_nfp_uses_block_condition_and_pixels():
    wm = _world_model()
    block = _block(wm)
    _, terms = block_reward(wm, block, _cfg(amim=0.0, nfp=1.0, frm=0.0))
    expected = _nfp(wm, block.feats, block.conditions, block.pixels)
    zero_cond = _nfp(wm, block.feats, [torch.zeros_like(c) for c in block.conditions], block.pixels)
    shifted = _nfp(wm, block.feats, block.conditions, block.pixels[1:] + block.pixels[:1])
    assert abs(zero_cond - expected) > 10 and abs(shifted - expected) > 10  # both bugs are visible
    assert terms["nfp"] == pytest.approx(expected, abs=0.05)


def test_frm_is_mean_reward_prediction_with_its_sign():
    wm = _world_model()
    block = _block(wm)
    _, terms = block_reward(wm, block, _cfg(amim=0.0, nfp=0.0, frm=1.0))
    with torch.no_grad():
        expected = torch.stack([wm.reward_head(f).squeeze() for f in block.feats]).mean().item()
    assert expected > 1.0
    assert terms["frm"] == pytest.approx(expected, rel=1e-5)


def test_weights_multiply_their_own_terms():
    wm = _world_model()
    block = _block(wm)
    weights = dict(amim=0.3, nfp=0.002, frm=1.7)
    reward, terms = block_reward(wm, block, _cfg(**weights))
    gain = _entropy(block.prior_logits).item() - _entropy(block.post_logits).item()  # the default AMIM
    nfp = _nfp(wm, block.feats, block.conditions, block.pixels)
    with torch.no_grad():
        frm = torch.stack([wm.reward_head(f).squeeze() for f in block.feats]).mean().item()
    assert terms["amim"] == pytest.approx(gain, rel=1e-5)
    assert reward == pytest.approx(0.3 * gain + 0.002 * nfp + 1.7 * frm, rel=1e-5)
    # Env source (MB-free): the block's mean environment reward, (0 + 0.25 + 0.5) / 3.
    assert block_reward(wm, block, _cfg(source="env"))[0] == pytest.approx(0.25)


def test_settled_frames_keep_their_scores_and_count_in_the_mean():
    # Frames scored (settled) before a model update keep the score they got; the block's term
    # is the mean over all its frames, settled and pending.
    wm = _world_model()
    frames = _frames(wm)
    cfg = _cfg(amim=0.3, nfp=0.002, frm=1.7)
    block = SensoryBlock([0.3, 0.5, 0.25], [0.4, -0.6, 0.9])
    for frame in frames[:2]:
        block.add_frame(*frame)
    with torch.no_grad():
        frm_early = [wm.reward_head(f[2]).item() for f in frames[:2]]
    block.settle(wm, cfg)
    with torch.no_grad():
        wm.reward_head[-1].bias.add_(4.0)  # the model changes after the settle
    block.add_frame(*frames[2])
    _, terms = block_reward(wm, block, cfg)
    with torch.no_grad():
        frm_late = wm.reward_head(frames[2][2]).item()
    assert len(block) == K
    assert terms["frm"] == pytest.approx((sum(frm_early) + frm_late) / K, rel=1e-5)
    gain = _entropy([f[1] for f in frames]).item() - _entropy([f[0] for f in frames]).item()
    assert terms["amim"] == pytest.approx(gain, rel=1e-5)
    assert block_reward(wm, block, _cfg(source="env"))[0] == pytest.approx(0.25)
