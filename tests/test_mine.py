"""MINE estimator: accuracy on Gaussians with a known answer, shapes, errors, CLI."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from harness.mine import (MineConfig, MineResult, build_statistics_network, estimate_mi, gaussian_mi, gaussian_pairs,
                        main)

FAST = dict(steps=600, batch_size=256, lr=1e-3, eval_every=50)


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def test_gaussian_truth_formula():
    # Reference values (baselines.md section 5): -(d/2) log(1 - rho^2).
    assert gaussian_mi(1, 0.5) == pytest.approx(0.1438, abs=1e-4)
    assert gaussian_mi(2, 0.9) == pytest.approx(1.6607, abs=1e-4)
    assert gaussian_mi(20, 0.5) == pytest.approx(2.877, abs=1e-3)
    assert gaussian_mi(3, 0.0) == 0.0


@pytest.mark.parametrize("d,rho", [(1, 0.5), (2, 0.8)])
def test_estimate_close_to_truth(d, rho):
    # Tolerance: 0.05 nats or 15% of the truth, whichever is larger (seen: within 0.03 / 9%).
    x, y, true = gaussian_pairs(4000, d, rho, seed=1)
    r = estimate_mi(x, y, seed=1, **FAST)
    assert abs(r.mi - true) < max(0.05, 0.15 * true), (r.mi, true)
    assert r.unit == "nats" and r.mi_bits == pytest.approx(r.mi / math.log(2))


def test_independent_inputs_near_zero():
    rng = np.random.default_rng(0)
    r = estimate_mi(rng.standard_normal((4000, 3)), rng.standard_normal((4000, 2)), seed=0, **FAST)
    assert abs(r.mi) < 0.03, r.mi


def test_result_fields_and_split():
    x, y, _ = gaussian_pairs(1000, 2, 0.5, seed=0)
    r = estimate_mi(x, y, steps=60, batch_size=64, eval_every=20, seed=0)
    assert isinstance(r, MineResult)
    assert r.n_train + r.n_val + r.n_test == 1000 and r.n_test == 100 and r.n_val == 100
    assert [h["step"] for h in r.history] == [20.0, 40.0, 60.0]
    assert set(r.history[0]) == {"step", "train_dv", "val_dv"}
    assert r.best_step in (20, 40, 60) and r.x_kind == "vector" and r.mi_std >= 0
    d = r.to_dict()
    assert d["unit"] == "nats" and d["config"]["steps"] == 60


def test_one_dimensional_and_scale_free_inputs():
    # (N,) vectors are accepted; standardisation makes a huge scale harmless.
    x, y, _ = gaussian_pairs(1000, 1, 0.8, seed=0)
    r = estimate_mi(1e6 * x[:, 0], y[:, 0] - 50.0, steps=200, batch_size=128, eval_every=50, seed=0)
    assert r.mi > 0.2


def test_images_use_conv_network():
    rng = np.random.default_rng(0)
    s = rng.uniform(0, 1, (300, 2)).astype(np.float32)
    img = np.zeros((300, 3, 40, 40), np.uint8)
    for i, (a, b) in enumerate(s):  # a bright square whose position encodes the state
        r0, c0 = int(a * 30), int(b * 30)
        img[i, :, r0:r0 + 10, c0:c0 + 10] = 255
    r = estimate_mi(img, s, steps=150, batch_size=64, lr=1e-3, eval_every=50, seed=0)
    assert r.x_kind == "image" and math.isfinite(r.mi)
    assert r.mi > 0.3, r.mi
    # images on the y side are swapped onto the conv side (MI is symmetric)
    r2 = estimate_mi(s, img, steps=20, batch_size=32, eval_every=10, seed=0)
    assert r2.x_kind == "image"


@pytest.mark.parametrize("loss", ["mine", "mine_biased", "fdiv"])
def test_losses_run_and_same_seed_same_result(loss):
    x, y, _ = gaussian_pairs(600, 2, 0.5, seed=0)
    a = estimate_mi(x, y, steps=40, batch_size=64, eval_every=20, seed=3, loss=loss, device="cpu")
    b = estimate_mi(x, y, steps=40, batch_size=64, eval_every=20, seed=3, loss=loss, device="cpu")
    assert a.mi == b.mi and math.isfinite(a.mi)


def test_config_object_and_overrides():
    cfg = MineConfig(steps=30, batch_size=32, eval_every=10)
    x, y, _ = gaussian_pairs(300, 1, 0.5, seed=0)
    r = estimate_mi(x, y, config=cfg, seed=5)
    assert r.config["seed"] == 5 and r.config["steps"] == 30


@pytest.mark.parametrize("x,y,match", [
    (np.zeros((100, 2)), np.zeros((90, 2)), "x has 100 samples, y has 90"),
    (np.full((100, 2), np.nan), np.zeros((100, 2)), "NaN or inf"),
    (np.zeros((100, 2)), np.r_[np.zeros((99, 2)), [[np.inf, 0]]], "NaN or inf"),
    (np.zeros((100, 2, 3)), np.zeros((100, 2)), "3-D"),
    (np.zeros((100, 3, 40, 40), np.float32), np.zeros((100, 2)), "must be uint8"),
    (np.zeros((100, 40, 40, 3), np.uint8), np.zeros((100, 2)), "channel-last"),
    (np.zeros((100, 3, 8, 8), np.uint8), np.zeros((100, 2)), "at least 36x36"),
    (np.zeros((10, 2)), np.zeros((10, 2)), "at least 20 pairs"),
    (np.zeros((50, 3, 40, 40), np.uint8), np.zeros((50, 3, 40, 40), np.uint8), "at most one side"),
    (np.array(["a"] * 30), np.zeros(30), "numeric"),
    (np.zeros((30, 0)), np.zeros(30), "at least one feature"),
])
def test_bad_input_is_a_clear_value_error(x, y, match):
    with pytest.raises(ValueError, match=match):
        estimate_mi(x, y, steps=5)


@pytest.mark.parametrize("kw,match", [
    (dict(loss="nwj"), "loss must be one of"), (dict(ema_rate=0.0), "ema_rate"),
    (dict(eval_fraction=1.0), "eval_fraction"), (dict(steps=0), "steps"), (dict(lr_schedule="step"), "lr_schedule"),
    (dict(clip_std=-1.0), "clip_std"),
])
def test_bad_config_is_a_clear_value_error(kw, match):
    x, y, _ = gaussian_pairs(100, 1, 0.5)
    with pytest.raises(ValueError, match=match):
        estimate_mi(x, y, **kw)


def test_ema_is_detached_and_fp32(monkeypatch):
    # The moving average must never hold a graph: every step's loss graph must stay small.
    seen = []
    real = torch.logaddexp

    def spy(a, b, *args, **kw):
        out = real(a, b, *args, **kw)
        seen.append((out.requires_grad, out.dtype))
        return out

    monkeypatch.setattr(torch, "logaddexp", spy)
    x, y, _ = gaussian_pairs(300, 1, 0.5)
    estimate_mi(x, y, steps=20, batch_size=32, eval_every=10, device="cpu")
    assert seen and all(not g and dt == torch.float32 for g, dt in seen)


def test_cli_npy_and_npz(tmp_path, capsys):
    x, y, _ = gaussian_pairs(500, 1, 0.8, seed=0)
    np.save(tmp_path / "x.npy", x)
    np.save(tmp_path / "y.npy", y)
    np.savez(tmp_path / "d.npz", obs=x, state=y, other=y)
    args = ["--steps", "40", "--batch-size", "64", "--quiet"]
    assert main([str(tmp_path / "x.npy"), str(tmp_path / "y.npy"), *args, "--json", str(tmp_path / "r.json")]) == 0
    assert "nats" in capsys.readouterr().out and (tmp_path / "r.json").exists()
    assert main([str(tmp_path / "d.npz"), "--x-key", "obs", "--y-key", "state", *args]) == 0
    assert main([str(tmp_path / "d.npz"), *args]) == 2  # three keys and none named
    assert "--x-key" in capsys.readouterr().err
    np.save(tmp_path / "short.npy", y[:100])
    assert main([str(tmp_path / "x.npy"), str(tmp_path / "short.npy"), *args]) == 2
    assert "x has 500 samples, y has 100" in capsys.readouterr().err


def test_bounded_critic_caps_scores():
    net = build_statistics_network((4,), "vector", 3, MineConfig(t_bound=2.0))
    for p in net.parameters():
        torch.nn.init.normal_(p, std=3.0)  # make raw scores huge
    t = net.score(net.features(100 * torch.randn(256, 4)), 100 * torch.randn(256, 3))
    assert t.abs().max() <= 2.0 and t.abs().max() > 1.0  # tanh saturates to exactly 2 in fp32
    x, y, true = gaussian_pairs(2000, 1, 0.8, seed=0)
    r = estimate_mi(x, y, steps=300, batch_size=128, eval_every=50, t_bound=5.0, seed=0)
    assert abs(r.mi - true) < 0.1
