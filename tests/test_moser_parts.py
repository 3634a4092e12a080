"""Shapes, units and known values of MOSER's parts (no environment needed)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from harness.config import ConfigError
from moser.config import make_config
from moser.intrinsic import SensoryBlock, amim_reward, block_reward
from moser.motor import MotorActorCritic
from harness.nets import ConvDecoder, ConvEncoder, gaussian_image_log_prob
from harness.replay import ReplayMemoryError, SequenceReplay
from moser.rssm import RSSM, balanced_kl, categorical_entropy, categorical_kl, flatten_time
from moser.sensory_sac import SensorySAC
from moser.world_model import Batch, WorldModel

SMOKE = make_config("smoke")


def test_encoder_decoder_shapes_at_paper_size():
    enc = ConvEncoder(3, depth=32, embed=1024)
    assert isinstance(enc.proj, torch.nn.Identity)  # 256 x 2 x 2 = 1024: no projection at paper size
    x = torch.randint(0, 256, (2, 5, 3, 64, 64), dtype=torch.uint8)
    assert enc(x).shape == (2, 5, 1024)
    dec = ConvDecoder(30 * 32 + 200 + 3, 3, depth=32)
    assert dec(torch.zeros(2, 5, 30 * 32 + 200 + 3)).shape == (2, 5, 3, 64, 64)


def test_categorical_entropy_known_values():
    uniform = torch.zeros(30, 32)  # 30 uniform variables over 32 classes
    assert categorical_entropy(uniform).item() == pytest.approx(30 * math.log(32), rel=1e-6)
    certain = torch.full((4, 8), -1e9)
    certain[:, 0] = 0.0
    assert categorical_entropy(certain).item() == pytest.approx(0.0, abs=1e-6)
    # Two classes with p = (0.25, 0.75): H = -(0.25 ln 0.25 + 0.75 ln 0.75).
    logits = torch.log(torch.tensor([[0.25, 0.75]]))
    assert categorical_entropy(logits).item() == pytest.approx(-(0.25 * math.log(0.25) + 0.75 * math.log(0.75)), rel=1e-6)


def test_kl_and_balancing():
    p = torch.log(torch.tensor([[0.5, 0.5]]))
    q = torch.log(torch.tensor([[0.9, 0.1]]))
    expected = 0.5 * math.log(0.5 / 0.9) + 0.5 * math.log(0.5 / 0.1)
    assert categorical_kl(p, q).item() == pytest.approx(expected, rel=1e-6)
    assert categorical_kl(p, p).item() == pytest.approx(0.0, abs=1e-7)
    # Balancing changes gradients, not the value; free nats clamp the value from below.
    assert balanced_kl(p, q, 0.8, 0.0).item() == pytest.approx(expected, rel=1e-6)
    assert balanced_kl(p, p, 0.8, 1.0).item() == pytest.approx(1.0)
    post = p.clone().requires_grad_(True)
    prior = q.clone().requires_grad_(True)
    balanced_kl(post, prior, 1.0, 0.0).backward()
    assert post.grad.abs().sum() == 0 and prior.grad.abs().sum() > 0  # balance 1: only the prior learns


def test_amim_forms():
    post = torch.log(torch.tensor([[[0.5, 0.5]], [[0.5, 0.5]]]))  # 2 frames, 1 variable, H = ln 2
    prior = torch.zeros(2, 1, 2) + torch.log(torch.tensor([0.5, 0.5]))
    assert amim_reward(post, prior, "posterior_entropy").item() == pytest.approx(-math.log(2))
    assert amim_reward(post, prior, "info_gain").item() == pytest.approx(0.0, abs=1e-7)
    sharp = torch.log(torch.tensor([[[0.99, 0.01]]]))
    assert amim_reward(sharp, prior[:1], "info_gain").item() > 0.6  # a sharper posterior gains information
    with pytest.raises(ValueError, match="AMIM form"):
        amim_reward(post, prior, "nope")


def test_gaussian_image_log_prob_known_value():
    mean = torch.zeros(1, 3, 4, 4)
    target = torch.full((1, 3, 4, 4), 0.5)
    n = 48
    expected = -0.5 * n * 0.25 - 0.5 * n * math.log(2 * math.pi)
    assert gaussian_image_log_prob(mean, target).item() == pytest.approx(expected, rel=1e-6)
    # At 64x64x3 with a perfect prediction it is the constant of the release's Fig. 5 (about -11292).
    assert gaussian_image_log_prob(torch.zeros(1, 3, 64, 64), torch.zeros(1, 3, 64, 64)).item() == pytest.approx(-11292.0, abs=1.0)


def test_rssm_observe_and_imagine_shapes():
    rssm = RSSM(action_dim=2, embed=16, deter=8, hidden=8, stoch=3, classes=4)
    T, B = 5, 2
    is_first = torch.zeros(T, B)
    is_first[0] = 1
    post, prior = rssm.observe(torch.randn(T, B, 16), torch.randn(T, B, 2), is_first)
    assert post["stoch"].shape == (T, B, 3, 4) and post["deter"].shape == (T, B, 8)
    assert torch.allclose(post["stoch"].sum(-1), torch.ones(T, B, 3))  # one-hot per variable
    states, actions = rssm.imagine(lambda f: torch.tanh(f[..., :2]), flatten_time(post), horizon=4)
    assert rssm.feat(states).shape == (5, T * B, rssm.feat_size) and actions.shape == (4, T * B, 2)


# lambda-returns: tests/test_math_returns_sac.py checks them with varying rewards and values (the
# old constant case here was the fixed point 10 for every lambda, so it could not fail).


def test_sac_update_lowers_critic_loss_on_fixed_batch():
    torch.manual_seed(0)
    cfg = make_config("paper").sensory
    sac = SensorySAC(cfg)
    rng = np.random.default_rng(0)
    batch = {"obs": rng.uniform(0, 1, (256, 3)).astype(np.float32), "action": rng.uniform(-1, 1, (256, 3)).astype(np.float32),
             "reward": rng.normal(1.0, 0.1, 256).astype(np.float32), "next_obs": rng.uniform(0, 1, (256, 3)).astype(np.float32),
             "not_done": np.ones(256, np.float32)}
    tensors = {k: torch.as_tensor(v) for k, v in batch.items()}
    torch.manual_seed(1)
    before = sac.critic_loss(tensors).item()
    for _ in range(20):
        sac.update(batch)
    torch.manual_seed(1)
    after = sac.critic_loss(tensors).item()
    assert after < before
    assert sac.alpha == pytest.approx(0.1, rel=0.05)
    a = sac.act(np.array([0.3, 0.5, 0.25]))
    assert a.shape == (3,) and np.all(np.abs(a) <= 1)
    assert np.array_equal(sac.act(np.array([0.3, 0.5, 0.25]), True), sac.act(np.array([0.3, 0.5, 0.25]), True))


def _tiny_world_model(condition="action"):
    cfg = make_config("smoke", {"model": {"condition": condition}}).model
    return WorldModel(cfg, action_dim=2)


def _random_batch(T=6, B=3):
    is_first = torch.zeros(T, B)
    is_first[0] = 1
    return Batch(pixels=torch.randint(0, 256, (T, B, 3, 64, 64), dtype=torch.uint8), action=torch.rand(T, B, 2) * 2 - 1,
                 reward=torch.rand(T, B), is_first=is_first, condition=torch.rand(T, B, 3) * 2 - 1)


@pytest.mark.parametrize("condition", ["action", "pose", "none"])
def test_world_model_step_and_condition(condition):
    torch.manual_seed(0)
    wm = _tiny_world_model(condition)
    batch = _random_batch()
    first, _ = wm.train_step(batch)
    for _ in range(15):
        scalars, post = wm.train_step(batch)
    assert scalars["model_loss"] < first["model_loss"]
    feat = wm.rssm.feat(post)
    assert feat.shape == (6, 3, wm.rssm.feat_size)
    # The decoder output depends on the view condition unless it is switched off.
    a = wm.decode(feat[:1], torch.zeros(1, 3, 3))
    b = wm.decode(feat[:1], torch.ones(1, 3, 3))
    assert (a - b).abs().max().item() > 0 if condition != "none" else torch.equal(a, b)


def test_block_reward_weights_and_ablation():
    torch.manual_seed(0)
    wm = _tiny_world_model()
    cfg = SMOKE.intrinsic
    block = SensoryBlock([0.3, 0.5, 0.25], [0.1, -0.2, 0.3])
    for _ in range(3):
        logits = torch.randn(1, wm.rssm.stoch, wm.rssm.classes)
        feat = torch.randn(1, wm.rssm.feat_size)
        block.add_frame(logits, logits + 0.5, feat, torch.zeros(1, 3), torch.randint(0, 256, (1, 3, 64, 64), dtype=torch.uint8), 1.0)
    reward, terms = block_reward(wm, block, cfg)
    assert set(terms) == {"amim", "nfp", "frm"}
    assert terms["amim"] <= 0 and terms["nfp"] < -11000  # nats; NFP includes the Gaussian constant
    assert reward == pytest.approx(0.1 * terms["amim"] + 1e-4 * terms["nfp"] + 1.0 * terms["frm"], rel=1e-5)
    no_amim = make_config("smoke", {"intrinsic": {"amim": 0}}).intrinsic
    reward2, terms2 = block_reward(wm, block, no_amim)
    assert "amim" not in terms2 and reward2 == pytest.approx(1e-4 * terms["nfp"] + terms["frm"], rel=1e-5)
    env_cfg = make_config("smoke", {"intrinsic": {"source": "env"}}).intrinsic
    assert block_reward(wm, block, env_cfg)[0] == pytest.approx(1.0)


def test_motor_step_changes_actor_only_through_its_optimizer():
    torch.manual_seed(0)
    wm = _tiny_world_model()
    motor = MotorActorCritic(wm.rssm.feat_size, 2, SMOKE.motor)
    _, post = wm.train_step(_random_batch())
    wm_before = [p.clone() for p in wm.parameters()]
    scalars = motor.train_step(wm.rssm, wm.reward_head, flatten_time(post))
    assert all(torch.equal(a, b) for a, b in zip(wm_before, wm.parameters()))
    assert {"actor_loss", "critic_loss", "imag_return"} <= set(scalars)


def test_replay_sampling_persistence_and_memory_check(tmp_path):
    rep = SequenceReplay(50, (3, 64, 64), 2, verbose=False)
    for t in range(70):  # wraps around
        rep.add(np.full((3, 64, 64), t % 256, np.uint8), np.full(2, t, np.float32), float(t), t % 20 == 0, np.zeros(3), np.zeros(3))
        if t in (29, 69):
            rep.flush(tmp_path)
    batch = rep.sample(4, 10, np.random.default_rng(0))
    assert batch.pixels.shape == (10, 4, 3, 64, 64) and batch.pixels.dtype == torch.uint8
    assert torch.all(batch.is_first[0] == 1)
    steps = batch.reward
    assert torch.all(steps[1:] - steps[:-1] == 1)  # consecutive rows, never across the write position
    assert steps.min() >= 20  # only the newest 50 rows are valid
    again = SequenceReplay(50, (3, 64, 64), 2, verbose=False)
    again.load(tmp_path, 70)
    assert again.total == 70 and np.array_equal(again.reward, rep.reward) and np.array_equal(again.pixels, rep.pixels)
    stale = SequenceReplay(50, (3, 64, 64), 2, verbose=False)
    stale.load(tmp_path, 30)  # resume from an older checkpoint: the later chunk is dropped
    assert stale.total == 30 and len(list(tmp_path.glob("chunk_*"))) == 1
    with pytest.raises(ReplayMemoryError, match="replay_capacity"):
        SequenceReplay(10**9, (3, 64, 64), 2, verbose=False)


def test_config_errors_list_valid_choices():
    with pytest.raises(ConfigError, match="paper, small, smoke"):
        make_config("huge")
    with pytest.raises(ConfigError, match="model.deter"):
        make_config("smoke", ["model.detr=3"])
    with pytest.raises(ConfigError, match="action, pose, none"):
        make_config("smoke", ["model.condition=camera"])
    with pytest.raises(ConfigError, match="sensor_every"):
        make_config("smoke", ["sensor_every=0"])
    with pytest.raises(ConfigError, match="key=value"):
        make_config("smoke", ["seed"])
    cfg = make_config("smoke", ["model.deter=17", "intrinsic.amim=0", "save_video=true"])
    assert cfg.model.deter == 17 and cfg.intrinsic.amim == 0.0 and cfg.save_video is True


def test_paper_preset_is_table3():
    cfg = make_config("paper")
    m, s, mo, r = cfg.model, cfg.sensory, cfg.motor, cfg.intrinsic
    assert (m.deter, m.stoch, m.classes, m.embed, cfg.seq_len, cfg.batch) == (200, 30, 32, 1024, 50, 50)
    assert (m.lr, mo.actor_lr, mo.critic_lr, s.actor_lr, s.critic_lr, s.alpha_lr) == (6e-4, 8e-5, 8e-5, 1e-4, 1e-4, 1e-4)
    assert (s.batch, s.init_alpha, s.target_entropy, s.tau, mo.horizon, mo.lam, mo.gamma) == (500, 0.1, -3.0, 0.005, 15, 0.95, 0.99)
    assert (r.amim, r.nfp, r.frm, m.kl_balance, m.grad_clip, mo.grad_clip) == (0.1, 1e-4, 1.0, 0.8, 100.0, 100.0)
    assert cfg.total_env_steps == 1_000_000 and cfg.render_quality == "paper"
