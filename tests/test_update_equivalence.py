"""The fused update computes what the step-by-step update computed (moser.rssm, harness.nets).

Protects the speed work on the `small` update against changing the learning math: the
sequence-wide RSSM filter (its input layers' action and embedding halves over the whole
sequence, the prior head and its sample after the scan, the uniforms drawn up front), the
decoder's column-phase transposed convolutions with their biases added outside the kernels,
the image log-likelihood in memory order, the preprocessed frames shared by encoder and target,
the split GRU gates, the one-hot without F.one_hot and the in-place ELUs.

The references below are the previous code written out here, independently: obs_step by obs_step
with concatenated inputs, PyTorch's own GRUCell, non-inplace ELUs, F.one_hot, the decoder's
nn.ConvTranspose2d stack with its biases, and the Gaussian log-likelihood over NCHW pixels. With
the same weights and the same random stream they must agree: in float64 to 1e-10 (the same
arithmetic up to rounding), in float32 the losses to 1e-6 relative and every parameter's
gradient to 2e-5 (measured worst 4e-6: the transposed convolution's weight gradient, summed in
another order by another kernel; test_column_phase_weight_gradient_is_as_accurate shows the new
sum is no further from float64 than the old one).
"""
from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from harness.nets import ConvDecoder, preprocess, transposed_conv_stride2
from harness.replay import Batch
from moser.config import make_config
from moser.motor import MotorActorCritic, lambda_returns
from moser.rssm import RSSM, balanced_kl, sample_onehot
from moser.world_model import WorldModel

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py

T, B = 8, 4  # 32 frames: the encoder's channels-last path, as in training


# ----------------------------------------------------------------------------- the previous code
def old_sample(logits: torch.Tensor, generator=None) -> torch.Tensor:
    probs = logits.softmax(-1)
    cdf = probs.cumsum(-1)
    u = torch.rand(*probs.shape[:-1], 1, generator=generator, dtype=probs.dtype)
    idx = (cdf <= u * cdf[..., -1:]).sum(-1).clamp(max=probs.shape[-1] - 1)
    return F.one_hot(idx, probs.shape[-1]).to(probs.dtype) + probs - probs.detach()


def run(modules, x: torch.Tensor) -> torch.Tensor:
    """A Sequential's layers one by one, its ELUs out of place."""
    for m in modules:
        x = F.elu(x) if isinstance(m, nn.ELU) else m(x)
    return x


def old_observe(rssm: RSSM, embed, actions, is_first, dtype=torch.float32):
    """The previous RSSM.observe: obs_step after obs_step (prior sample, then posterior sample)."""
    n, s, k = embed.shape[1], rssm.stoch, rssm.classes
    deter, stoch = torch.zeros(n, rssm.deter, dtype=dtype), torch.zeros(n, s, k, dtype=dtype)
    out = {name: [] for name in ("deter", "post_logits", "post_stoch", "prior_logits", "prior_stoch")}
    for t in range(embed.shape[0]):
        keep = (1.0 - is_first[t].to(dtype)).unsqueeze(-1)
        deter, stoch, action = deter * keep, stoch * keep.unsqueeze(-1), actions[t] * keep
        x = run(rssm.img_in, torch.cat([stoch.flatten(1), action], -1))
        deter = rssm.cell(x, deter)
        prior_logits = run(rssm.prior_net, deter).reshape(n, s, k)
        prior_stoch = old_sample(prior_logits)
        post_logits = run(rssm.post_net, torch.cat([deter, embed[t]], -1)).reshape(n, s, k)
        stoch = old_sample(post_logits)
        for name, v in zip(out, (deter, post_logits, stoch, prior_logits, prior_stoch)):
            out[name].append(v)
    return {name: torch.stack(v) for name, v in out.items()}


def old_decode(dec: ConvDecoder, x: torch.Tensor) -> torch.Tensor:
    lead = x.shape[:-1]
    y = dec.deconvs(dec.fc(x.reshape(-1, x.shape[-1])).reshape(-1, 32 * dec.depth, 1, 1))
    return y.reshape(*lead, *y.shape[1:])


def old_loss(wm: WorldModel, batch: Batch) -> dict[str, torch.Tensor]:
    """The previous WorldModel.loss, from the pieces above."""
    pixels = preprocess(batch.pixels)
    embed = wm.encoder.convs(pixels.reshape(-1, *pixels.shape[-3:])).reshape(T, B, -1)
    o = old_observe(wm.rssm, embed, batch.action, batch.is_first)
    feat = torch.cat([o["post_stoch"].flatten(-2), o["deter"]], -1)
    mean = old_decode(wm.decoder, torch.cat([feat, batch.condition], -1))
    log_lik = -0.5 * (pixels - mean).pow(2).flatten(-3).sum(-1) - 0.5 * math.log(2 * math.pi) * 3 * 64 * 64
    valid = batch.reward_weights()
    err = (run(wm.reward_head, feat).squeeze(-1) - batch.reward).pow(2)
    terms = {"obs_loss": -log_lik.mean(), "reward_loss": 0.5 * (err * valid).sum() / valid.sum(),
             "kl": balanced_kl(o["post_logits"], o["prior_logits"], wm.cfg.kl_balance, wm.cfg.free_nats)}
    terms["total"] = wm.cfg.kl_scale * terms["kl"] + terms["obs_loss"] + terms["reward_loss"]
    return terms


# ----------------------------------------------------------------------------- fixtures
def _batch(seed: int = 0) -> Batch:
    g = torch.Generator().manual_seed(seed)
    is_first = torch.zeros(T, B)
    is_first[0] = 1.0
    is_first[5, 2] = 1.0  # an episode start inside a sequence
    base = torch.rand(T * B, 3, 8, 8, generator=g)
    pixels = (F.interpolate(base, size=64, mode="bilinear") * 255).to(torch.uint8).reshape(T, B, 3, 64, 64)
    return Batch(pixels=pixels, action=torch.rand(T, B, 6, generator=g) * 2 - 1, reward=torch.rand(T, B, generator=g),
                 is_first=is_first, condition=torch.rand(T, B, 3, generator=g) * 2 - 1)


def _rel(a: torch.Tensor, b: torch.Tensor) -> float:
    return ((a - b).norm() / b.norm().clamp(min=1e-30)).item()


def _grads(loss, params):
    return torch.autograd.grad(loss, params, retain_graph=True)


# ----------------------------------------------------------------------------- the filter
@pytest.mark.parametrize("dtype, tol", [(torch.float64, 1e-10), (torch.float32, 1e-5)])
def test_observe_is_the_stepwise_filter(dtype, tol):
    torch.manual_seed(0)
    rssm = RSSM(action_dim=6, embed=24, deter=16, hidden=12, stoch=4, classes=5).to(dtype)
    g = torch.Generator().manual_seed(1)
    embed = torch.randn(T, B, 24, generator=g, dtype=dtype).requires_grad_(True)
    actions = torch.rand(T, B, 6, generator=g, dtype=dtype) * 2 - 1  # nonzero at the resets too
    is_first = torch.zeros(T, B)
    is_first[0] = 1.0
    is_first[3, 1] = 1.0
    torch.manual_seed(7)
    ref = old_observe(rssm, embed, actions, is_first, dtype)
    torch.manual_seed(7)
    zero = {"deter": torch.zeros(B, 16, dtype=dtype), "logits": torch.zeros(B, 4, 5, dtype=dtype),
            "stoch": torch.zeros(B, 4, 5, dtype=dtype)}
    post, prior = rssm.observe(embed, actions, is_first, state=zero)
    got = {"deter": post["deter"], "post_logits": post["logits"], "post_stoch": post["stoch"],
           "prior_logits": prior["logits"], "prior_stoch": prior["stoch"]}
    assert torch.equal(prior["deter"], post["deter"])
    for name in ref:
        assert _rel(got[name], ref[name]) < tol, name
    # The same draws: every sampled class, posterior and prior, is the step-wise filter's.
    assert torch.equal(got["post_stoch"].detach().round(), ref["post_stoch"].detach().round())
    assert torch.equal(got["prior_stoch"].detach().round(), ref["prior_stoch"].detach().round())
    w = torch.randn(T, B, 4, 5, generator=g, dtype=dtype)
    params = [embed, *rssm.parameters()]

    def loss(o):  # reaches every output, the straight-through samples included
        return ((o["post_logits"] + o["prior_logits"]) * w).sum() + (o["post_stoch"] * w).sum() \
            + o["deter"].square().sum() + (o["prior_stoch"] * w.flip(0)).sum()

    for a, b in zip(_grads(loss(got), params), _grads(loss(ref), params)):
        assert _rel(a, b) < tol


# ----------------------------------------------------------------------------- the decoder
@pytest.mark.parametrize("channels_last", [False, True])
def test_decoder_is_the_transposed_convolution_stack(channels_last):
    torch.manual_seed(0)
    dec = ConvDecoder(20, 3, depth=4, channels_last=channels_last).double()
    for p in dec.parameters():  # biases of the size of the weights' terms, so a lost bias shows
        p.data.normal_(0.0, 0.3)
    x = torch.randn(2, 3, 20, dtype=torch.double, requires_grad=True)
    out, ref = dec(x), old_decode(dec, x)
    assert out.shape == ref.shape == (2, 3, 3, 64, 64)
    torch.testing.assert_close(out, ref, rtol=1e-10, atol=1e-10)
    g = torch.randn_like(ref)
    params = [x, *dec.parameters()]
    for a, b in zip(torch.autograd.grad((out * g).sum(), params), torch.autograd.grad((ref * g).sum(), params)):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-10)


def test_column_phase_weight_gradient_is_as_accurate():
    """In float32 the column-phase weight gradient sums its 230k terms in another order than the
    stride-2 kernel; against float64 it is no further off than the stride-2 kernel's own sum."""
    torch.manual_seed(0)
    x = torch.randn(512, 16, 13, 13).relu().contiguous(memory_format=torch.channels_last)
    w = 0.05 * torch.randn(16, 8, 6, 6)
    g = torch.randn(512, 8, 30, 30).contiguous(memory_format=torch.channels_last)

    def grad(fn, x, w, g):
        w = w.clone().requires_grad_(True)
        (fn(x, w) * g).sum().backward()
        return w.grad.double()

    exact = grad(lambda x, w: F.conv_transpose2d(x, w, stride=2), x.double(), w.double(), g.double())
    old = grad(lambda x, w: F.conv_transpose2d(x, w, stride=2), x, w, g)
    new = grad(transposed_conv_stride2, x, w, g)
    assert _rel(new, exact) < max(2 * _rel(old, exact), 1e-6)


# ----------------------------------------------------------------------------- the whole losses
def _world_model(seed: int = 0) -> WorldModel:
    torch.manual_seed(seed)
    return WorldModel(make_config("small").model, 6)


@pytest.mark.parametrize("seed", [0, 1])
def test_world_model_loss_and_gradients_match_the_previous_code(seed):
    wm, batch = _world_model(seed), _batch(seed)
    params = list(wm.parameters())
    torch.manual_seed(100 + seed)
    ref = old_loss(wm, batch)
    torch.manual_seed(100 + seed)
    total, scalars, _ = wm.loss(batch)
    for key in ("obs_loss", "reward_loss", "kl"):
        assert scalars[key] == pytest.approx(ref[key].item(), rel=1e-6), key
    assert total.item() == pytest.approx(ref["total"].item(), rel=1e-6)
    got, want = _grads(total, params), _grads(ref["total"], params)
    for (name, _), a, b in zip(wm.named_parameters(), got, want):
        assert _rel(a, b) < 2e-5, name
    assert _rel(torch.cat([a.flatten() for a in got]), torch.cat([b.flatten() for b in want])) < 2e-6


def old_imagine_losses(rssm: RSSM, reward_head, motor: MotorActorCritic, start: dict):
    """The previous imagination and motor losses: the actor and img_step written out."""
    actor, cfg = motor.actor, motor.cfg
    n, s, k = start["deter"].shape[0], rssm.stoch, rssm.classes
    stoch, deter = start["stoch"], start["deter"]
    feats = [torch.cat([stoch.flatten(1), deter], -1)]
    for _ in range(cfg.horizon):
        mean, raw_std = run(actor.net, feats[-1].detach()).chunk(2, -1)
        mean = 5.0 * torch.tanh(mean / 5.0)
        std = F.softplus(raw_std + actor.raw_init_std) + actor.min_std
        action = torch.tanh(mean + std * torch.randn_like(mean))
        x = run(rssm.img_in, torch.cat([stoch.flatten(1), action], -1))
        deter = rssm.cell(x, deter)
        stoch = old_sample(run(rssm.prior_net, deter).reshape(n, s, k))
        feats.append(torch.cat([stoch.flatten(1), deter], -1))
    feat = torch.stack(feats)
    reward = run(reward_head, feat[1:]).squeeze(-1)
    value = run(motor.critic, feat).squeeze(-1)
    returns = lambda_returns(reward, value, cfg.gamma, cfg.lam)
    weight = cfg.gamma ** torch.arange(cfg.horizon, dtype=feat.dtype).unsqueeze(-1)
    actor_loss = -(weight * returns).mean()
    critic_loss = 0.5 * (weight * (value[:-1] - returns.detach()).pow(2)).mean()
    return actor_loss, critic_loss


def test_imagination_and_motor_losses_match_the_previous_code():
    cfg = make_config("small")
    wm = _world_model(2)
    motor = MotorActorCritic(wm.rssm.feat_size, 6, cfg.motor)
    torch.manual_seed(3)
    with torch.no_grad():
        _, _, post = wm.loss(_batch(2))
    start = {k: v.reshape(-1, *v.shape[2:]).detach() for k, v in post.items()}
    actor_params, critic_params = list(motor.actor.parameters()), list(motor.critic.parameters())
    torch.manual_seed(4)
    ref_actor, ref_critic = old_imagine_losses(wm.rssm, wm.reward_head, motor, start)
    ref_grads = _grads(ref_actor, actor_params) + _grads(ref_critic, critic_params)
    torch.manual_seed(4)
    scalars = motor.train_step(wm.rssm, wm.reward_head, start)  # grads stay on the parameters after the steps
    assert scalars["actor_loss"] == pytest.approx(ref_actor.item(), rel=1e-6)
    assert scalars["critic_loss"] == pytest.approx(ref_critic.item(), rel=1e-6)
    for p, b in zip(actor_params + critic_params, ref_grads):
        assert _rel(p.grad, b) < 1e-5


def test_sampler_is_the_one_hot_sampler():
    logits = torch.randn(64, 16, 16)
    got = sample_onehot(logits, torch.Generator().manual_seed(5))
    want = old_sample(logits, torch.Generator().manual_seed(5))
    assert torch.equal(got, want)
    u = torch.rand(64, 16, 1, generator=torch.Generator().manual_seed(6))
    assert torch.equal(sample_onehot(logits, uniform=u), old_sample(logits, torch.Generator().manual_seed(6)))
