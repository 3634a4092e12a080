"""Mixed precision and the speed changes of the update keep the math (harness/precision.py).

Protects: the `precision` setting ('auto' follows the CPU flags, unknown names are refused with
the valid ones listed), bf16 autocast giving the fp32 losses and gradient directions within
stated tolerances, bit-identical repeated updates (fp32 and, on CPU, bf16), and the rewritten
pieces computing what they replaced: the inverse-CDF categorical sampler, the written-out
GRU cell and the decoder's first transposed convolution as a matrix product.

Tolerances (measured on these CPUs, 5 seeds, small-preset model, 8 x 4 batch; the bound is
several times the worst measured value):
  model and observation loss: relative 1e-3 (worst 1.2e-5): a sum of squared pixel errors in
    fp32 of bf16 decoder means;
  KL: relative 1e-2 (worst 5e-4); reward loss: relative 2e-2 (worst 1e-3);
  actor loss, critic loss, imagined return: relative 0.1 (worst 2.5e-2): 15 imagined steps of
    bf16 matrix products, on small values (|return| ~ 0.3);
  gradient directions: cosine > 0.999 over all world-model, actor and critic parameters
    (worst 0.99997), > 0.98 for every single tensor (worst 0.997; 0.990 at paper size).
"""
from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F
from torch import nn

import harness.precision as precision
from harness.config import ConfigError
from moser.config import make_config
from harness.mine import MineConfig
from moser.motor import MotorActorCritic
from harness.nets import ConvDecoder
from harness.precision import autocast, resolve_precision
from moser.rssm import RSSM, flatten_time, sample_onehot
from moser.world_model import Batch, WorldModel


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


# ----------------------------------------------------------------------------- the setting
@pytest.mark.parametrize("flags, expected", [
    (frozenset({"avx2", "avx512f", "fma"}), None),
    (frozenset({"avx2", "avx512_bf16"}), torch.bfloat16),
    (frozenset({"amx_tile", "amx_bf16"}), torch.bfloat16),
])
def test_auto_follows_the_cpu_flags(monkeypatch, flags, expected):
    monkeypatch.setattr(precision, "cpu_flags", lambda: flags)
    assert resolve_precision("auto", torch.device("cpu")) is expected
    assert resolve_precision("fp32", "cpu") is None  # explicit names ignore the flags
    assert resolve_precision("bf16", "cpu") is torch.bfloat16
    assert precision.describe("auto", "cpu").startswith("bf16" if expected else "fp32")


@pytest.mark.parametrize("flags, warned", [
    (frozenset({"avx2", "avx512f", "fma"}), True), (frozenset({"avx2"}), True),
    (frozenset({"avx2", "avx512_bf16"}), False), (frozenset({"amx_tile", "amx_bf16"}), False),
])
def test_bf16_on_a_cpu_that_emulates_it_warns_once_at_start(monkeypatch, flags, warned, tmp_path, capsys):
    """The warning comes from the trainer, where a run starts (and only for precision=bf16)."""
    monkeypatch.setattr(precision, "cpu_flags", lambda: flags)
    line = precision.emulated_bf16_warning("bf16", "cpu")
    assert (line is not None) == warned
    assert precision.emulated_bf16_warning("auto", "cpu") is None and precision.emulated_bf16_warning("fp32", "cpu") is None
    if warned:
        assert "18x slower" in line and "precision=auto or precision=fp32" in line and "\n" not in line
    assert precision.bench_precisions(None, "cpu", log=lambda text: None) == (("fp32",) if warned else ("fp32", "bf16"))
    assert precision.bench_precisions(["bf16"], "cpu") == ("bf16",)  # asked for explicitly: measured anyway
    info = precision.machine_info()
    assert set(info["cpu_flags"]) == {"avx2", "avx512f", "avx512_bf16", "amx_bf16"} and info["cpu_count"] >= 1
    assert info["cpu_flags"]["avx512_bf16"] == ("avx512_bf16" in flags)

    from harness.trainer import Trainer

    class Stop(Exception):
        pass

    def stop(*args, **kwargs):
        raise Stop

    monkeypatch.setattr("harness.envs.make_env", stop)  # the trainer's first step after the device
    from moser.config import make_config

    with pytest.raises(Stop):
        Trainer(make_config("smoke", precision="bf16"), tmp_path / "run", make_agent=None)
    out = capsys.readouterr().out
    assert out.count("emulated") == (1 if warned else 0)


def test_cpuinfo_parser_reads_the_flags_line():
    flags = precision.cpu_flags()
    assert isinstance(flags, frozenset)
    if flags:  # Linux: the usual x86 or arm flags are there
        assert {"fpu", "sse2", "avx2", "fp", "asimd"} & flags


def test_unknown_precision_is_refused_with_the_valid_names():
    with pytest.raises(ConfigError, match="precision='fp16' is not one of auto, fp32, bf16"):
        make_config("smoke", ["precision=fp16"])
    assert make_config("smoke", ["precision=fp32"]).precision == "fp32"
    assert make_config("paper").precision == "auto"
    with pytest.raises(ValueError, match="auto, fp32, bf16"):
        resolve_precision("half", "cpu")
    with pytest.raises(ValueError, match="auto, fp32, bf16"):
        MineConfig(precision="fp16")


def test_fp32_enters_no_autocast_region():
    with autocast(torch.device("cpu"), None):
        assert not torch.is_autocast_enabled("cpu")
        y = nn.Linear(4, 4)(torch.randn(2, 4))
    assert y.dtype == torch.float32
    with autocast(torch.device("cpu"), torch.bfloat16):
        assert nn.Linear(4, 4)(torch.randn(2, 4)).dtype == torch.bfloat16


# ----------------------------------------------------------------------------- bf16 vs fp32
def _batch(T: int = 8, B: int = 4, seed: int = 0) -> Batch:
    """Smooth images (upsampled 8x8 noise), an episode start inside the batch."""
    g = torch.Generator().manual_seed(seed)
    is_first = torch.zeros(T, B)
    is_first[0] = 1.0
    is_first[T // 2, 0] = 1.0
    base = torch.rand(T * B, 3, 8, 8, generator=g)
    pixels = (F.interpolate(base, size=64, mode="bilinear") * 255).to(torch.uint8).reshape(T, B, 3, 64, 64)
    return Batch(pixels=pixels, action=torch.rand(T, B, 6, generator=g) * 2 - 1, reward=torch.rand(T, B, generator=g),
                 is_first=is_first, condition=torch.rand(T, B, 3, generator=g) * 2 - 1)


def _update(dtype, seed: int = 0, lr: bool = False):
    """One world-model and motor update from fixed weights; learning rates 0 unless `lr`, so the
    motor sees the same world model in both precisions. Returns scalars, grads and nets."""
    overrides = [] if lr else ["model.lr=0", "motor.actor_lr=0", "motor.critic_lr=0"]
    cfg = make_config("small", overrides)
    torch.manual_seed(seed)
    wm = WorldModel(cfg.model, 6, autocast_dtype=dtype)
    motor = MotorActorCritic(wm.rssm.feat_size, 6, cfg.motor, autocast_dtype=dtype)
    torch.manual_seed(100 + seed)  # the same samples and action noise in both precisions
    scalars, post = wm.train_step(_batch(seed=seed))
    scalars.update(motor.train_step(wm.rssm, wm.reward_head, flatten_time(post)))
    grads = {f"wm.{n}": p.grad.clone() for n, p in wm.named_parameters()}
    grads.update({f"motor.{n}": p.grad.clone() for n, p in motor.named_parameters()})
    return scalars, grads, (wm, motor)


def _cos(a: torch.Tensor, b: torch.Tensor) -> float:
    return F.cosine_similarity(a.flatten().double(), b.flatten().double(), 0).item()


@pytest.mark.parametrize("seed", [0, 1])
def test_bf16_losses_and_gradient_directions_match_fp32(seed):
    ref, ref_grads, _ = _update(None, seed)
    got, got_grads, _ = _update(torch.bfloat16, seed)
    tolerances = {"model_loss": 1e-3, "obs_loss": 1e-3, "kl": 1e-2, "reward_loss": 2e-2,
                  "actor_loss": 0.1, "critic_loss": 0.1, "imag_return": 0.1}
    for key, rel in tolerances.items():
        assert got[key] == pytest.approx(ref[key], rel=rel), key
    for part in ("wm.", "motor.actor.", "motor.critic."):
        names = [n for n in ref_grads if n.startswith(part)]
        flat = [torch.cat([d[n].flatten() for n in names]) for d in (ref_grads, got_grads)]
        assert _cos(*flat) > 0.999, part
    for name in ref_grads:
        assert _cos(ref_grads[name], got_grads[name]) > 0.98, name
    for name, g in got_grads.items():
        assert g.dtype == torch.float32, name  # fp32 master weights get fp32 gradients


def test_bf16_keeps_parameters_optimiser_states_and_outputs_fp32():
    scalars, _, (wm, motor) = _update(torch.bfloat16, lr=True)
    for module, opts in ((wm, [wm.optimizer]), (motor, [motor.actor_opt, motor.critic_opt])):
        assert all(p.dtype == torch.float32 for p in module.parameters())
        for opt in opts:
            for state in opt.state.values():
                assert all(v.dtype == torch.float32 for k, v in state.items() if k != "step")
    with autocast(torch.device("cpu"), torch.bfloat16):
        post, prior = wm.rssm.observe(wm.encoder(_batch().pixels), _batch().action, _batch().is_first)
        feat = wm.rssm.feat(post)
        outputs = [post["deter"], post["logits"], post["stoch"], prior["logits"], wm.predict_reward(feat),
                   motor.value(feat), motor.actor(feat)]
    assert all(t.dtype == torch.float32 for t in outputs)  # the recurrent state and all heads' outputs


def _drq_update(dtype, seed: int = 0):
    """One DrQ SAC update (the conv encoder trained by the critic, K = M = 2 views) from fixed
    weights with learning rates 0. Returns scalars, grads, the SAC and the dtypes the encoder's
    convolutions produced."""
    from baselines.drq import make_encoder
    from harness.config import SacConfig
    from harness.sac import SAC

    torch.manual_seed(seed)
    cfg = SacConfig(hidden=256, batch=16, actor_lr=0.0, critic_lr=0.0, alpha_lr=0.0, init_alpha=0.1)
    encoder = make_encoder(9, 16, 50, 64, with_camera=False)
    sac = SAC(encoder.out_dim, 6, cfg, encoder=encoder, autocast_dtype=dtype)
    seen = []
    encoder.convs[0].register_forward_hook(lambda m, i, o: seen.append(o.dtype))
    g = torch.Generator().manual_seed(seed)
    views = [F.interpolate(torch.rand(16, 9, 8, 8, generator=g), size=64, mode="bilinear") for _ in range(4)]
    batch = {"obs": views[0], "next_obs": views[2], "action": torch.rand(16, 6, generator=g) * 2 - 1,
             "reward": torch.rand(16, generator=g), "not_done": torch.ones(16)}
    torch.manual_seed(100 + seed)
    scalars = sac.update(batch, views[:2], views[2:])
    grads = {n: p.grad.clone() for n, p in sac.named_parameters() if p.grad is not None}
    return scalars, grads, sac, seen


@pytest.mark.parametrize("seed", [0, 1])
def test_drq_sac_bf16_matches_fp32(seed):
    """The DrQ family's SAC under bf16, within tolerances several times the worst of 5 seeds
    (measured: losses relative 1.3e-3, actor loss absolute 2.7e-4 (it sits near 0), gradient
    cosines 0.9997): critic/temperature losses and entropy relative 1e-2, actor loss absolute
    2e-3, encoder+critic and actor gradient directions cosine > 0.999; everything kept fp32."""
    ref, ref_grads, _, ref_seen = _drq_update(None, seed)
    got, got_grads, sac, got_seen = _drq_update(torch.bfloat16, seed)
    assert set(ref_seen) == {torch.float32} and set(got_seen) == {torch.bfloat16}  # bf16 really ran
    for key in ("critic_loss", "entropy", "alpha_loss"):
        assert got[key] == pytest.approx(ref[key], rel=1e-2), key
    assert got["actor_loss"] == pytest.approx(ref["actor_loss"], abs=2e-3)
    assert set(got_grads) == set(ref_grads)
    for part in (("encoder.", "q1.", "q2."), ("actor.",)):
        names = [n for n in ref_grads if n.startswith(part)]
        assert names
        flat = [torch.cat([d[n].flatten() for n in names]) for d in (ref_grads, got_grads)]
        assert _cos(*flat) > 0.999, part
    assert all(g.dtype == torch.float32 for g in got_grads.values())
    assert all(p.dtype == torch.float32 for p in sac.parameters())
    with torch.no_grad():
        assert sac.features(torch.rand(2, 9, 64, 64)).dtype == torch.float32
        assert sac.act(torch.rand(2, 9, 64, 64)).dtype == torch.float32


# ----------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("dtype", [None, torch.bfloat16], ids=["fp32", "bf16"])
def test_repeated_seeded_updates_are_bit_identical(dtype):
    """fp32 (the kill-and-resume test relies on it) and, on CPU, bf16 too (measured: oneDNN's
    bf16 kernels are deterministic at a fixed thread count, even across processes)."""
    results = [_update(dtype, seed=3, lr=True) for _ in range(2)]
    (s1, g1, (wm1, mo1)), (s2, g2, (wm2, mo2)) = results
    assert s1 == s2
    assert all(torch.equal(g1[n], g2[n]) for n in g1)
    for a, b in ((wm1, wm2), (mo1, mo2)):
        assert all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters()))


# ----------------------------------------------------------------------------- rewritten pieces
def test_inverse_cdf_sampler_draws_the_categorical():
    probs = torch.tensor([0.05, 0.0, 0.5, 0.15, 0.3])
    n = 200_000
    logits = probs.log().expand(n // 2, 2, 5)  # 2 variables per row: every variable is sampled
    sample = sample_onehot(logits, torch.Generator().manual_seed(0)).detach()
    hard = sample.round()  # the straight-through value is one-hot up to rounding (onehot + p - p)
    assert (sample - hard).abs().max() < 1e-6 and torch.equal(hard.sum(-1), torch.ones(n // 2, 2))
    freq = hard.reshape(n, 5).mean(0)
    assert freq[1] == 0  # a zero-probability class is never drawn
    sigma = (probs * (1 - probs) / n).sqrt()
    assert torch.all((freq - probs).abs() <= 5 * sigma + 1e-12), (freq, probs)
    # Straight-through: the gradient is that of the probabilities.
    lg = torch.randn(7, 3, 4, requires_grad=True)
    w = torch.randn(7, 3, 4)
    (sample_onehot(lg) * w).sum().backward()
    expected, = torch.autograd.grad((lg.softmax(-1) * w).sum(), lg)
    torch.testing.assert_close(lg.grad, expected)


def test_written_out_gru_is_the_gru_cell():
    torch.manual_seed(0)
    rssm = RSSM(action_dim=2, embed=8, deter=6, hidden=5, stoch=3, classes=4).double()
    x, h = torch.randn(4, 5, dtype=torch.double), torch.randn(4, 6, dtype=torch.double)
    torch.testing.assert_close(rssm.gru(x, h), rssm.cell(x, h), rtol=1e-12, atol=1e-12)


def test_decoder_first_layer_as_matrix_product_is_the_transposed_convolution():
    torch.manual_seed(0)
    dec = ConvDecoder(20, 3, depth=4).double()
    x = torch.randn(2, 3, 20, dtype=torch.double, requires_grad=True)
    reference = dec.deconvs(dec.fc(x.reshape(-1, 20)).reshape(-1, 32 * 4, 1, 1)).reshape(2, 3, 3, 64, 64)
    for channels_last in (False, True):
        dec.channels_last = channels_last
        out = dec(x)
        torch.testing.assert_close(out, reference, rtol=1e-10, atol=1e-12)
        g_out = torch.autograd.grad(out.square().sum(), [x, dec.deconvs[0].weight, dec.deconvs[0].bias])
        g_ref = torch.autograd.grad(reference.square().sum(), [x, dec.deconvs[0].weight, dec.deconvs[0].bias], retain_graph=True)
        for a, b in zip(g_out, g_ref):
            torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-10)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_bf16_update_runs_on_cuda():
    cfg = make_config("smoke")
    device = torch.device("cuda")
    dtype = resolve_precision("bf16", device)
    wm = WorldModel(cfg.model, 6, autocast_dtype=dtype).to(device)
    motor = MotorActorCritic(wm.rssm.feat_size, 6, cfg.motor, autocast_dtype=dtype).to(device)
    b = _batch()
    b = Batch(**{k: getattr(b, k).to(device) for k in ("pixels", "action", "reward", "is_first", "condition")})
    scalars, post = wm.train_step(b)
    scalars.update(motor.train_step(wm.rssm, wm.reward_head, flatten_time(post)))
    assert all(math.isfinite(v) for v in scalars.values())


@pytest.mark.parametrize("forced, expected", [("", "fp32"), ("amx_bf16", "bf16"), ("avx512_bf16,amx_bf16", "bf16")])
def test_forced_bf16_flags_decide_auto_as_on_such_a_cpu(monkeypatch, forced, expected):
    """$REPRODUCE_CPU_BF16_FLAGS stands in for the CPU's bf16 flags (scripts/check_any_cpu.sh), and
    only for those: the other flags stay as read."""
    from harness import machine

    monkeypatch.setenv(machine.FLAGS_ENV, forced)
    assert machine.planned_precision("auto", "cpu") == expected
    assert precision_name_of_auto() == expected
    assert set(machine.cpu_flags()) - set(machine.CPU_BF16_FLAGS) == set(machine._cpuinfo_flags()) - set(machine.CPU_BF16_FLAGS)


def precision_name_of_auto() -> str:
    return precision.precision_name(resolve_precision("auto", "cpu"))


def test_a_forced_flag_that_is_not_a_bf16_flag_is_refused(monkeypatch):
    from harness import machine

    monkeypatch.setenv(machine.FLAGS_ENV, "avx2")
    with pytest.raises(ValueError, match="REPRODUCE_CPU_BF16_FLAGS='avx2' names avx2"):
        machine.cpu_flags()
