"""Replay persistence and sampling ranges, MINE's reported bound and gradient, camera bounds.

Protects: harness.replay.SequenceReplay (every column survives flush/load bit for bit, including a
resume from an older checkpoint, from deflated chunks, uncompressed ones and a mix; sampled windows
cover exactly the valid starts, oldest and newest included, with all columns of a window from the
same rows), harness.mine.estimate_mi (the
reported `mi` is the DV bound on the test split, recomputed here over all test pairs with the
fitted network; the bias-corrected gradient is grad mean(T_joint) - grad mean(e^T_marg) / EMA,
recomputed here from the minibatches and parameters the fit used) and
harness.envs.camera.SensoryCamera (both bounds of every axis are inclusive).
"""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch

import harness.mine as mine
from harness.envs.camera import SensoryCamera
from harness.replay import SequenceReplay


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


# ----------------------------------------------------------------------------- replay
def _row(t: int):
    """Row t with a distinct, column-specific encoding of t in every field."""
    pixels = np.empty((3, 8, 8), np.uint8)
    for c in range(3):
        pixels[c] = (t + 60 * c) % 256
    return (pixels, np.array([t, -t - 0.5], np.float32), 1000.0 + t, t % 7 == 0,
            np.array([t + 0.1, t + 0.2, t + 0.3], np.float32), np.array([-t, -t - 0.25, 2 * t], np.float32))


def _filled(rows: int, capacity: int = 50, flush_dir=None, flush_at=()) -> SequenceReplay:
    rep = SequenceReplay(capacity, (3, 8, 8), 2, verbose=False)
    for t in range(rows):
        rep.add(*_row(t))
        if flush_dir is not None and t + 1 in flush_at:
            rep.flush(flush_dir)
    return rep


COLUMNS = ("pixels", "action", "reward", "is_first", "condition", "camera")


def test_every_column_round_trips_through_flush_and_load(tmp_path):
    rep = _filled(130, flush_dir=tmp_path, flush_at=(30, 70, 100, 130))  # wraps twice
    again = SequenceReplay(50, (3, 8, 8), 2, verbose=False)
    again.load(tmp_path, 130)
    assert again.total == 130
    for col in COLUMNS:
        assert np.array_equal(getattr(again, col), getattr(rep, col)), col
    # Resume from the checkpoint at 100 rows: same content as a replay that only saw 100 rows.
    older = SequenceReplay(50, (3, 8, 8), 2, verbose=False)
    older.load(tmp_path, 100)
    reference = _filled(100)
    for col in COLUMNS:
        assert np.array_equal(getattr(older, col), getattr(reference, col)), col
    newest = older.last(3)
    np.testing.assert_array_equal(newest["condition"][:, 0], np.array([97.1, 98.1, 99.1], np.float32))
    np.testing.assert_array_equal(newest["camera"][:, 2], [194, 196, 198])


@pytest.mark.parametrize("rows,capacity,valid", [(70, 50, range(20, 61)), (30, 50, range(0, 21)), (50, 50, range(0, 41))])
def test_sampled_windows_cover_exactly_the_valid_starts(rows, capacity, valid):
    rep = _filled(rows, capacity)
    length = 10
    batch = rep.sample(3000, length, np.random.default_rng(0))
    t = (batch.reward - 1000.0).round().long()  # row index of every sampled element
    starts = set(t[0].tolist())
    # Oldest and newest valid start both occur, and nothing outside: an off-by-one either way fails.
    assert starts == set(valid)
    assert torch.all(t[1:] - t[:-1] == 1)
    # All columns of a window come from the same rows.
    tf = t.float()
    torch.testing.assert_close(batch.action[..., 0], tf)
    torch.testing.assert_close(batch.action[..., 1], -tf - 0.5)
    torch.testing.assert_close(batch.condition, torch.stack([tf + 0.1, tf + 0.2, tf + 0.3], -1))
    assert torch.equal(batch.pixels[:, :, 2, 0, 0].long(), (t + 120) % 256)
    assert torch.equal(batch.is_first[1:], (t[1:] % 7 == 0).float())
    assert torch.all(batch.is_first[0] == 1)


def _natural(rows: int, capacity: int, flush_dir, flush_at, compress_at=None) -> SequenceReplay:
    """A replay of smooth, compressible frames and non-round floats, flushed at `flush_at`; a chunk
    is written uncompressed (as run directories before compression had) unless its flush row is in
    `compress_at` (None: all compressed)."""
    rng = np.random.default_rng(3)
    rep = SequenceReplay(capacity, (3, 16, 16), 2, verbose=False)
    ramp = np.add.outer(np.arange(16), np.arange(16))
    for t in range(rows):
        frame = (np.stack([ramp + t, ramp * 2, ramp + 3 * t]) % 256).astype(np.uint8)
        rep.add(frame, rng.standard_normal(2).astype(np.float32), float(rng.standard_normal()), t % 9 == 0, rng.standard_normal(3).astype(np.float32),
                rng.standard_normal(3).astype(np.float32))
        if t + 1 in flush_at:
            if compress_at is not None and t + 1 not in compress_at:
                rep.compress_chunks = False  # the instance's own switch; the class default stays
            rep.flush(flush_dir)
            rep.__dict__.pop("compress_chunks", None)
    return rep


def _chunk_compression(path) -> set[int]:
    import zipfile

    with zipfile.ZipFile(path) as zf:
        return {info.compress_type for info in zf.infolist()}


def test_flushed_chunks_are_deflated_and_resume_bit_identical(tmp_path):
    import zipfile

    rep = _natural(90, 60, tmp_path, (40, 90))
    chunks = sorted(tmp_path.glob("chunk_*.npz"))
    assert [c.name for c in chunks] == ["chunk_0000000000_0000000040.npz", "chunk_0000000040_0000000090.npz"]
    assert all(_chunk_compression(c) == {zipfile.ZIP_DEFLATED} for c in chunks)
    raw = 40 * SequenceReplay.bytes_per_row((3, 16, 16), 2)
    assert chunks[0].stat().st_size < raw / 2  # smooth frames deflate well
    again = SequenceReplay(60, (3, 16, 16), 2, verbose=False)
    again.load(tmp_path, 90)
    for col in COLUMNS:
        assert getattr(again, col).dtype == getattr(rep, col).dtype
        assert getattr(again, col).tobytes() == getattr(rep, col).tobytes(), col  # bit for bit, floats included


@pytest.mark.parametrize("compress_at", [(), (90,)], ids=["old-uncompressed", "mixed"])
def test_run_directories_with_uncompressed_chunks_still_load(tmp_path, compress_at):
    """A run directory from before compression (every chunk np.savez's), and one resumed since (old
    chunks, then deflated ones), rebuild the same replay."""
    import zipfile

    rep = _natural(90, 60, tmp_path, (40, 90), compress_at=compress_at)
    kinds = [_chunk_compression(c) for c in sorted(tmp_path.glob("chunk_*.npz"))]
    assert kinds == [{zipfile.ZIP_STORED}, {zipfile.ZIP_DEFLATED} if compress_at else {zipfile.ZIP_STORED}]
    again = SequenceReplay(60, (3, 16, 16), 2, verbose=False)
    again.load(tmp_path, 90)
    for col in COLUMNS:
        assert getattr(again, col).tobytes() == getattr(rep, col).tobytes(), col
    older = SequenceReplay(60, (3, 16, 16), 2, verbose=False)
    older.load(tmp_path, 40)  # resume from the first checkpoint: only the old chunk is read
    reference = _natural(40, 60, tmp_path / "unused", ())
    for col in COLUMNS:
        assert getattr(older, col).tobytes() == getattr(reference, col).tobytes(), col


# ----------------------------------------------------------------------------- MINE
def _capture_net(monkeypatch):
    box = {}
    real = mine.build_statistics_network

    def spy(*args, **kwargs):
        box["net"] = real(*args, **kwargs)
        return box["net"]

    monkeypatch.setattr(mine, "build_statistics_network", spy)
    return box


def _dv_all_pairs(net, x, y) -> float:
    """DV bound with every off-diagonal pair as a product-of-marginals sample."""
    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    m = len(x)
    with torch.no_grad():
        t = net.score(net.features(xt).repeat_interleave(m, 0), yt.repeat(m, 1)).reshape(m, m).double()
    marg = t[~torch.eye(m, dtype=torch.bool)]
    return t.diag().mean().item() - (torch.logsumexp(marg, 0).item() - math.log(marg.numel()))


def test_reported_mi_is_the_test_split_bound(monkeypatch):
    # Independent x, y and a network left to overfit 40 training pairs (one evaluation, at the
    # end, so the final network is the selected one): training bound >> 0 > held-out bound.
    n = 80
    rng = np.random.default_rng(0)
    x, y = rng.standard_normal((n, 2)).astype(np.float32), rng.standard_normal((n, 1)).astype(np.float32)
    box = _capture_net(monkeypatch)
    r = mine.estimate_mi(x, y, steps=600, batch_size=64, lr=3e-3, lr_schedule="constant", eval_every=600,
                         eval_fraction=0.5, hidden=64, standardize=False, seed=0, device="cpu", bootstrap=0)
    tr, va, te = mine._split(n, 0.5, np.random.default_rng(0))
    assert (r.n_train, r.n_val, r.n_test) == (len(tr), len(va), len(te)) == (40, 20, 20)
    test_dv, train_dv = _dv_all_pairs(box["net"], x[te], y[te]), _dv_all_pairs(box["net"], x[tr], y[tr])
    assert train_dv - test_dv > 1.0  # the case really separates the two
    assert r.mi == pytest.approx(test_dv, abs=0.25)
    assert r.mi_train == pytest.approx(train_dv, abs=0.25)


def test_bias_corrected_gradient_uses_the_moving_average(monkeypatch):
    box = _capture_net(monkeypatch)
    inputs, grads = [], []
    real_score, real_clip = mine.StatisticsNetwork.score, torch.nn.utils.clip_grad_norm_

    def score_spy(self, fx, y):
        t = real_score(self, fx, y)
        if t.requires_grad:  # training calls only (evaluation runs under no_grad)
            inputs.append((fx.detach().clone(), y.detach().clone()))
        return t

    def clip_spy(params, *args, **kwargs):
        params = list(params)  # after backward, before the step: grads and the forward's params
        grads.append(([p.grad.clone() for p in params], [p.detach().clone() for p in params]))
        return real_clip(params, *args, **kwargs)

    monkeypatch.setattr(mine.StatisticsNetwork, "score", score_spy)
    monkeypatch.setattr(torch.nn.utils, "clip_grad_norm_", clip_spy)
    x, y, _ = mine.gaussian_pairs(200, 1, 0.8, seed=0)
    rate = 0.01
    mine.estimate_mi(x, y, steps=3, batch_size=64, lr=0.05, lr_schedule="constant", eval_every=3, hidden=16,
                     drift_penalty=0.0, grad_clip=1e9, ema_rate=rate, seed=0, device="cpu", bootstrap=0)
    assert len(inputs) == 6 and len(grads) == 3  # (joint, marginal) scores and one gradient per step

    log_ema = None
    for step in range(3):
        net = copy.deepcopy(box["net"])
        params = list(net.parameters())
        with torch.no_grad():
            for p, v in zip(params, grads[step][1]):
                p.copy_(v)
        (fj, yj), (fm, ym) = inputs[2 * step], inputs[2 * step + 1]
        tj, tm = real_score(net, fj, yj), real_score(net, fm, ym)
        mean_exp = tm.double().exp().mean()
        cur = mean_exp.item()
        ema = cur if log_ema is None else (1 - rate) * math.exp(log_ema) + rate * cur
        log_ema = math.log(ema)
        corrected = torch.autograd.grad(-(tj.mean() - tm.exp().mean() / ema), params, retain_graph=True)
        biased = torch.autograd.grad(-(tj.mean() - torch.log(tm.exp().mean())), params)
        got = grads[step][0]
        for g, c in zip(got, corrected):
            torch.testing.assert_close(g, c, rtol=1e-4, atol=1e-6)
        gap = sum((c - b).norm().item() for c, b in zip(corrected, biased))
        if step == 0:
            assert gap < 1e-5  # the average starts at the first batch's value: same as biased
        else:
            assert gap > 1e-2  # later, the correction is visible


# ----------------------------------------------------------------------------- camera
BOUNDS = ((0.0, 10.0), (0.0, 180.0), (-90.0, 90.0))
START = (5.0, 90.0, 0.0)


@pytest.mark.parametrize("mode", ["reset", "clip"])
@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("side", [0, 1])
def test_camera_bounds_are_inclusive(mode, axis, side):
    cam = SensoryCamera(START, BOUNDS, scale=1.0, out_of_bounds=mode)
    bound = BOUNDS[axis][side]
    step = 1.0 if side == 1 else -1.0
    pose = np.array(START)
    pose[axis] = bound - step  # one unit inside
    cam.pose = pose.copy()
    delta = np.zeros(3)
    delta[axis] = step
    assert cam.apply(delta) is False  # lands exactly on the bound: accepted, no reset
    expected = pose.copy()
    expected[axis] = bound
    np.testing.assert_array_equal(cam.pose, expected)
    assert cam.normalise()[axis] == float(side)
    delta[axis] = step * 1e-6  # just beyond
    assert cam.apply(delta) is True
    np.testing.assert_array_equal(cam.pose, START if mode == "reset" else expected)
