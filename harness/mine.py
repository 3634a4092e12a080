"""MINE: mutual-information neural estimation (Belghazi et al., ICML 2018).

Estimates I(X; Y) in **nats** for paired samples (x_i, y_i) by maximising the
Donsker-Varadhan (DV) lower bound

    I(X; Y) >= E_P[T(x, y)] - log E_{P_X x P_Y}[exp T(x, y')]

over a statistics network T. Samples of the product of marginals come from pairing x_i with
y_{pi(i)} for a random permutation pi inside the batch.

* Training uses MINE's bias-corrected gradient: the minibatch gradient of the log term is
  biased, so its denominator E[e^T] is replaced by an exponential moving average (rate
  ``ema_rate``, 0.01 by default). The average is kept in the log domain, in fp32, and detached,
  so it never carries an autograd graph across steps (a common bug in widely copied code).
* The reported estimate is the plain DV bound computed with logsumexp on held-out pairs: the
  network with the best bound on a validation split is chosen, and the bound is then reported
  on a separate test split, so neither the fit nor the model selection inflate it.
* Vectors are standardised (train-split mean and std, clipped at 5 std). Images (uint8,
  N x C x H x W) go through a conv trunk whose features are concatenated with y and fed to an
  MLP; vectors use an MLP.
* ``t_bound`` (off by default, 5 for the image fits of Fig. 1) soft-caps T; it keeps a few
  held-out pairs with runaway T from wrecking the held-out bound on image data.

Library: ``estimate_mi(x, y, steps=..., batch_size=..., lr=..., seed=..., device=...)``.
CLI: ``reproduce mine X.npy Y.npy`` or ``reproduce mine data.npz --x-key obs --y-key state``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal, Sequence

import numpy as np
import torch
import torch.nn as nn

from harness.config import PRECISIONS
from harness.precision import autocast, resolve_precision

LOSSES = ("mine", "mine_biased", "fdiv")
NATS_PER_BIT = math.log(2.0)


@dataclass(frozen=True)
class MineConfig:
    """Hyper-parameters of one MINE fit."""

    steps: int = 3000
    """Gradient steps on the statistics network."""
    batch_size: int = 256
    """Pairs per step; the marginal term uses the same batch with y shuffled."""
    lr: float = 1e-3
    """Adam learning rate."""
    lr_schedule: Literal["cosine", "constant"] = "cosine"
    """'cosine' decays the rate to zero over ``steps``: the late network moves less, so the
    held-out bound of the selected checkpoint is less noisy."""
    weight_decay: float = 0.0
    """Adam weight decay (L2); a little helps the conv network on small image sets."""
    ema_rate: float = 0.01
    """Rate of the moving average of E[e^T] that replaces the gradient's denominator."""
    loss: Literal["mine", "mine_biased", "fdiv"] = "mine"
    """'mine': bias-corrected DV gradient; 'mine_biased': plain minibatch DV; 'fdiv': MINE-f."""
    hidden: int = 256
    """Width of the MLP head (and of the vector trunk)."""
    depth: int = 2
    """Hidden layers of the MLP head."""
    conv_channels: int = 16
    """Channels of the first conv layer for image inputs (doubled in the later layers)."""
    eval_fraction: float = 0.2
    """Share of pairs held out; half selects the best network, half reports the estimate.
    0 trains and reports on all pairs (biased upward; only for tiny data)."""
    eval_every: int = 100
    """Steps between validation evaluations (the best network is kept)."""
    eval_permutations: int = 16
    """Random permutations of y used to form marginal pairs at evaluation."""
    bootstrap: int = 200
    """Bootstrap resamples of the test pairs for the estimate's standard error."""
    drift_penalty: float = 0.1
    """Weight of (log E_Q[e^T])^2 added to the DV losses. DV ignores a constant shift of T, and
    the moving average's lag lets that shift oscillate and run away at high MI; the penalty pins
    the shift (as in ReMINE, Choi & Lee 2020) and leaves the bound's optimum where it was."""
    t_bound: float = 0.0
    """Soft cap T = b tanh(T_raw / b) on the statistics network (0 = off). Any T gives a valid DV
    bound, and a cap stops a few held-out marginal pairs with runaway T from swamping the
    log-mean-exp; it limits the estimate to below 2b nats."""
    grad_clip: float = 10.0
    """Gradient-norm clip; 0 turns it off."""
    seed: int = 0
    """Seed of the split, the initialisation and the minibatches."""
    device: str = "auto"
    """'auto' picks CUDA when available, else CPU; or any torch device string."""
    precision: str = "fp32"
    """Arithmetic of the statistics network's training forward (harness/precision.py): 'fp32',
    'bf16' (autocast; T, the log-mean-exp and the moving average stay fp32) or 'auto' (bf16
    where the device computes it natively). Held-out scores and the reported bound are always
    computed in fp32. fp32 by default: the published MINE tables were made with it."""
    standardize: bool = True
    """Standardise vector inputs with train-split mean and std."""
    clip_std: float = 5.0
    """Clip standardised vector features to +-clip_std (0 turns it off). A heavy tail (a joint
    velocity spike while the walker falls, 9 std out) makes the MLP extrapolate to a huge T on
    held-out pairs, and one such marginal pair swamps the log-mean-exp (a held-out estimate of
    -3 nats was seen). A function of the inputs can only lower I, so the bound stays a bound."""

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 2:
            raise ValueError(f"MineConfig: steps must be >= 1 and batch_size >= 2, got {self.steps}, {self.batch_size}")
        if self.loss not in LOSSES:
            raise ValueError(f"MineConfig: loss must be one of {LOSSES}, got {self.loss!r}")
        if self.lr_schedule not in ("cosine", "constant"):
            raise ValueError(f"MineConfig: lr_schedule must be 'cosine' or 'constant', got {self.lr_schedule!r}")
        if not 0.0 < self.ema_rate <= 1.0:
            raise ValueError(f"MineConfig: ema_rate must be in (0, 1], got {self.ema_rate}")
        if not 0.0 <= self.eval_fraction < 1.0:
            raise ValueError(f"MineConfig: eval_fraction must be in [0, 1), got {self.eval_fraction}")
        if self.clip_std < 0:
            raise ValueError(f"MineConfig: clip_std must be >= 0 (0 = off), got {self.clip_std}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"MineConfig: precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}")
        if self.lr <= 0 or self.eval_every < 1 or self.eval_permutations < 1:
            raise ValueError("MineConfig: lr, eval_every and eval_permutations must be positive")


@dataclass(frozen=True)
class MineResult:
    """Outcome of one MINE fit. All information quantities are in nats."""

    mi: float
    """DV bound (logsumexp) of the selected network on the test split, in nats."""
    mi_std: float
    """Bootstrap standard error of ``mi`` over test pairs, in nats."""
    mi_train: float
    """DV bound of the selected network on the training pairs (optimistic), in nats."""
    history: list[dict[str, float]]
    """One dict per evaluation: step, train_dv (EMA of minibatch DV), val_dv."""
    best_step: int
    """Step of the selected (best validation) network."""
    n_train: int
    """Pairs used for fitting."""
    n_val: int
    """Pairs used for selecting the network."""
    n_test: int
    """Pairs the estimate is reported on."""
    wall_s: float
    """Seconds spent in the fit."""
    device: str
    """Device the fit ran on."""
    x_kind: str
    """'image' or 'vector'."""
    config: dict[str, Any] = field(default_factory=dict)
    """The MineConfig used, as a dict."""
    unit: str = "nats"
    """Unit of every information quantity (divide by ln 2 for bits)."""

    @property
    def mi_bits(self) -> float:
        """The estimate in bits."""
        return self.mi / NATS_PER_BIT

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (with the history)."""
        return dataclasses.asdict(self) | {"mi_bits": self.mi_bits}


# ----------------------------------------------------------------------------- input checks
def _as_array(a: Any, name: str) -> np.ndarray:
    if isinstance(a, torch.Tensor):
        a = a.detach().cpu().numpy()
    a = np.asarray(a)
    if a.dtype == object or not (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
        raise ValueError(f"{name}: expected a numeric array, got dtype {a.dtype}")
    return a


def _check_side(a: np.ndarray, name: str) -> tuple[np.ndarray, str]:
    """Return (array, kind) with vectors as (N, D) and images as uint8 (N, C, H, W)."""
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim == 2:
        if a.shape[1] == 0:
            raise ValueError(f"{name}: vectors need at least one feature, got shape {a.shape}")
        a = a.astype(np.float32, copy=False)
        if not np.isfinite(a).all():
            bad = int((~np.isfinite(a)).any(axis=1).sum())
            raise ValueError(f"{name}: {bad} rows contain NaN or inf; drop or impute them first")
        return a, "vector"
    if a.ndim == 4:
        if a.dtype != np.uint8:
            raise ValueError(f"{name}: images must be uint8 (N, C, H, W), got dtype {a.dtype}")
        n, c, h, w = a.shape
        if c not in (1, 2, 3, 4, 6, 9, 12) and w in (1, 3, 4):
            raise ValueError(f"{name}: images look channel-last {a.shape}; pass (N, C, H, W), "
                             "e.g. a.transpose(0, 3, 1, 2)")
        if min(h, w) < 36:
            raise ValueError(f"{name}: images must be at least 36x36 (the conv trunk's receptive field), got {h}x{w}")
        return a, "image"
    raise ValueError(
        f"{name}: expected (N,) or (N, D) vectors or uint8 (N, C, H, W) images, got shape {a.shape} ({a.ndim}-D)"
    )


def check_pairs(x: Any, y: Any) -> tuple[np.ndarray, str, np.ndarray, str]:
    """Validate paired samples; returns (x, x_kind, y, y_kind). Raises ValueError with a reason."""
    xa, ya = _as_array(x, "x"), _as_array(y, "y")
    if xa.ndim == 0 or ya.ndim == 0:
        raise ValueError("x and y must be arrays of samples, not scalars")
    if len(xa) != len(ya):
        raise ValueError(f"x and y must pair up: x has {len(xa)} samples, y has {len(ya)}")
    if len(xa) < 20:
        raise ValueError(f"MINE needs at least 20 pairs, got {len(xa)}")
    xa, xk = _check_side(xa, "x")
    ya, yk = _check_side(ya, "y")
    if xk == "image" and yk == "image":
        raise ValueError("at most one side may be images; pass vectors (e.g. states) for the other")
    return xa, xk, ya, yk


# ----------------------------------------------------------------------------- networks
def _mlp(d_in: int, hidden: int, depth: int, d_out: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    d = d_in
    for _ in range(depth):
        layers += [nn.Linear(d, hidden), nn.ReLU()]
        d = hidden
    layers.append(nn.Linear(d, d_out))
    return nn.Sequential(*layers)


class VectorTrunk(nn.Module):
    """Identity feature map for vector x (the head sees [x, y])."""

    def __init__(self, d: int) -> None:
        super().__init__()
        self.out_dim = d

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x


class ConvTrunk(nn.Module):
    """uint8 (B, C, H, W) images -> features.

    A DQN-shaped trunk (8x8 stride 4, 4x4 stride 2, 3x3 stride 1) then a linear layer: on a
    64x64 input it costs about a tenth of a stack of stride-2 4x4 convs, which decides whether
    an image fit takes minutes or an hour on a CPU.
    """

    def __init__(self, shape: tuple[int, int, int], channels: int = 16, out_dim: int = 256) -> None:
        super().__init__()
        c, h, w = shape
        self.conv = nn.Sequential(
            nn.Conv2d(c, channels, 8, stride=4), nn.ReLU(),
            nn.Conv2d(channels, 2 * channels, 4, stride=2), nn.ReLU(),
            nn.Conv2d(2 * channels, 2 * channels, 3, stride=1), nn.ReLU())
        with torch.no_grad():
            n_flat = self.conv(torch.zeros(1, c, h, w)).numel()
        self.fc = nn.Sequential(nn.Linear(n_flat, out_dim), nn.LayerNorm(out_dim), nn.ReLU())
        self.out_dim = out_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = self.conv(x.float() / 255.0 - 0.5)
        return self.fc(z.flatten(1))


class StatisticsNetwork(nn.Module):
    """T(x, y) = MLP([trunk(x), y]). The trunk runs once per x; pairs reuse its features."""

    def __init__(self, trunk: nn.Module, d_y: int, hidden: int, depth: int, bound: float = 0.0) -> None:
        super().__init__()
        self.trunk = trunk
        self.head = _mlp(trunk.out_dim + d_y, hidden, depth, 1)
        self.bound = bound

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return self.trunk(x)

    def score(self, fx: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        t = self.head(torch.cat([fx, y], dim=1)).squeeze(1)
        if self.bound > 0:  # soft cap: T in (-bound, bound)
            t = self.bound * torch.tanh(t / self.bound)
        return t


def build_statistics_network(x_shape: tuple[int, ...], x_kind: str, d_y: int, cfg: MineConfig) -> StatisticsNetwork:
    """The statistics network for x of shape ``x_shape`` (one sample) and y of ``d_y`` features."""
    if x_kind == "image":
        trunk: nn.Module = ConvTrunk(tuple(x_shape), cfg.conv_channels, cfg.hidden)  # type: ignore[arg-type]
    else:
        trunk = VectorTrunk(int(x_shape[0]))
    return StatisticsNetwork(trunk, d_y, cfg.hidden, cfg.depth, cfg.t_bound)


# ----------------------------------------------------------------------------- bounds
def dv_bound(t_joint: torch.Tensor, t_marg: torch.Tensor) -> torch.Tensor:
    """Donsker-Varadhan bound mean(T_joint) - log mean(exp T_marg), via logsumexp."""
    return t_joint.mean() - (torch.logsumexp(t_marg, 0) - math.log(t_marg.numel()))


def _resolve_device(device: str | torch.device) -> torch.device:
    if str(device) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


def _split(n: int, frac: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    idx = rng.permutation(n)
    if frac == 0.0:
        return idx, idx, idx
    n_hold = max(4, int(round(frac * n)))
    n_val = n_hold // 2
    return idx[n_hold:], idx[:n_val], idx[n_val:n_hold]


@torch.no_grad()
def _scores(net: StatisticsNetwork, x: torch.Tensor, y: torch.Tensor, n_perm: int, gen: torch.Generator,
            chunk: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """Joint scores T(x_i, y_i) and marginal scores T(x_i, y_perm(i)) for n_perm permutations."""
    net.eval()
    fx = torch.cat([net.features(x[i:i + chunk]) for i in range(0, len(x), chunk)])
    joint = torch.cat([net.score(fx[i:i + chunk], y[i:i + chunk]) for i in range(0, len(x), chunk)])
    marg = []
    for _ in range(n_perm):
        perm = torch.randperm(len(y), generator=gen).to(y.device)
        yp = y[perm]
        marg.append(torch.cat([net.score(fx[i:i + chunk], yp[i:i + chunk]) for i in range(0, len(x), chunk)]))
    net.train()
    return joint.double().cpu().numpy(), torch.cat(marg).double().cpu().numpy()


def _dv_np(tj: np.ndarray, tm: np.ndarray) -> float:
    m = tm.max()
    return float(tj.mean() - (m + np.log(np.mean(np.exp(tm - m)))))


def estimate_mi(
    x: Any,
    y: Any,
    *,
    config: MineConfig | None = None,
    progress: Callable[[str], None] | None = None,
    **overrides: Any,
) -> MineResult:
    """Estimate I(X; Y) in nats with MINE.

    Args:
        x: (N,) or (N, D) vectors, or uint8 (N, C, H, W) images.
        y: (N,) or (N, D) vectors (or images when x is vectors; MI is symmetric).
        config: a MineConfig; keyword ``overrides`` (steps, batch_size, lr, seed, device, ...)
            replace its fields.
        progress: called with one line per evaluation (e.g. ``print``).

    Returns:
        MineResult with the held-out DV estimate ``mi`` (nats), its bootstrap ``mi_std`` and the
        training history.

    Raises:
        ValueError: mismatched lengths, NaN/inf, unsupported shapes or dtypes, bad settings.
    """
    cfg = dataclasses.replace(config or MineConfig(), **overrides)
    xa, xk, ya, yk = check_pairs(x, y)
    if yk == "image":  # keep images on the trunk side
        xa, xk, ya, yk = ya, yk, xa, xk
    t0 = time.perf_counter()
    dev = _resolve_device(cfg.device)
    amp = resolve_precision(cfg.precision, dev)
    rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed + 1)
    tr, va, te = _split(len(xa), cfg.eval_fraction, rng)

    def standardise(a: np.ndarray) -> np.ndarray:
        if not cfg.standardize:
            return a
        mu, sd = a[tr].mean(0), a[tr].std(0)
        sd = np.where(sd > 1e-8, sd, 1.0)  # constant features stay constant
        z = (a - mu) / sd
        if cfg.clip_std > 0:
            z = np.clip(z, -cfg.clip_std, cfg.clip_std)
        return z.astype(np.float32)

    if xk == "vector":
        xa = standardise(xa)
    ya = standardise(ya)
    xt = torch.as_tensor(xa).to(dev)
    yt = torch.as_tensor(ya).to(dev)
    net = build_statistics_network(tuple(xa.shape[1:]), xk, ya.shape[1], cfg).to(dev)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, cfg.steps) if cfg.lr_schedule == "cosine" else None
    tr_t = torch.as_tensor(tr, device=dev)
    bs = min(cfg.batch_size, len(tr))
    log_ema: torch.Tensor | None = None  # log of the moving average of E[e^T], fp32, no graph
    train_dv_avg = float("nan")
    history: list[dict[str, float]] = []
    best = (-float("inf"), 0, {k: v.detach().clone() for k, v in net.state_dict().items()})
    bgen = torch.Generator(device=dev).manual_seed(cfg.seed + 2)

    for step in range(1, cfg.steps + 1):
        b = tr_t[torch.randint(len(tr_t), (bs,), device=dev, generator=bgen)]
        xb, yb = xt[b], yt[b]
        perm = torch.randperm(bs, device=dev, generator=bgen)
        with autocast(dev, amp):
            fx = net.features(xb)
            tj = net.score(fx, yb).float()
            tm = net.score(fx, yb[perm]).float()
        lse = torch.logsumexp(tm, 0) - math.log(bs)  # log mean e^T_marg on this batch
        if cfg.loss == "mine":
            cur = lse.detach()
            if log_ema is None:  # start at the first batch's value instead of an arbitrary 1.0
                log_ema = cur
            else:  # log((1 - a) * ema + a * cur), without leaving the log domain
                log_ema = torch.logaddexp(math.log1p(-cfg.ema_rate) + log_ema, math.log(cfg.ema_rate) + cur)
            # Surrogate whose gradient is grad(mean T_j) - E[e^T grad T] / EMA(E[e^T]).
            loss = -(tj.mean() - torch.exp(lse - log_ema))
        elif cfg.loss == "mine_biased":
            loss = -(tj.mean() - lse)
        else:  # MINE-f: E_P[T] - E_Q[e^{T-1}]
            loss = -(tj.mean() - torch.exp(tm - 1.0).mean())
        if cfg.loss != "fdiv" and cfg.drift_penalty > 0:
            loss = loss + cfg.drift_penalty * lse.square()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip > 0:
            nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip)
        opt.step()
        if sched is not None:
            sched.step()
        dv = float(tj.detach().mean() - lse.detach())
        if not math.isfinite(dv):
            raise FloatingPointError(f"MINE diverged at step {step} (DV={dv}); lower lr or set t_bound")
        train_dv_avg = dv if math.isnan(train_dv_avg) else 0.95 * train_dv_avg + 0.05 * dv
        if step % cfg.eval_every == 0 or step == cfg.steps:
            j, m = _scores(net, xt[va], yt[va], cfg.eval_permutations, gen)
            val = _dv_np(j, m)
            history.append({"step": float(step), "train_dv": train_dv_avg, "val_dv": val})
            if val > best[0]:
                best = (val, step, {k: v.detach().clone() for k, v in net.state_dict().items()})
            if progress is not None:
                progress(f"  mine step {step}/{cfg.steps}: train DV {train_dv_avg:.4f}, val DV {val:.4f} nats")

    net.load_state_dict(best[2])
    j, m = _scores(net, xt[te], yt[te], cfg.eval_permutations, gen)
    mi = _dv_np(j, m)
    boot = []
    for _ in range(cfg.bootstrap):  # resample joint and marginal scores independently
        ij = rng.integers(0, len(j), len(j))
        im = rng.integers(0, len(m), len(m))
        boot.append(_dv_np(j[ij], m[im]))
    tr_sub = tr[: min(len(tr), 4096)]
    jt, mt = _scores(net, xt[tr_sub], yt[tr_sub], 2, gen)
    return MineResult(
        mi=mi, mi_std=float(np.std(boot)) if boot else float("nan"), mi_train=_dv_np(jt, mt),
        history=history, best_step=best[1], n_train=len(tr), n_val=len(va), n_test=len(te),
        wall_s=time.perf_counter() - t0, device=str(dev), x_kind=xk, config=dataclasses.asdict(cfg),
    )


def gaussian_pairs(n: int, d: int, rho: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray, float]:
    """Samples of X, Y in R^d, unit variance, corr(X_i, Y_i) = rho, and the exact I(X;Y) in nats."""
    if not -1.0 < rho < 1.0:
        raise ValueError(f"rho must be in (-1, 1), got {rho}")
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, d))
    y = rho * x + math.sqrt(1.0 - rho**2) * rng.standard_normal((n, d))
    return x.astype(np.float32), y.astype(np.float32), gaussian_mi(d, rho)


def gaussian_mi(d: int, rho: float) -> float:
    """Exact I(X;Y) = -(d/2) log(1 - rho^2) nats for d independent pairs with correlation rho."""
    return -0.5 * d * math.log(1.0 - rho**2) + 0.0  # + 0.0 turns -0.0 into 0.0


# ----------------------------------------------------------------------------- CLI
def _load(paths: Sequence[str], x_key: str | None, y_key: str | None) -> tuple[np.ndarray, np.ndarray]:
    if len(paths) == 2:
        return np.load(paths[0], allow_pickle=False), np.load(paths[1], allow_pickle=False)
    if len(paths) == 1 and paths[0].endswith(".npz"):
        with np.load(paths[0], allow_pickle=False) as z:
            keys = list(z.keys())
            if x_key is None and y_key is None:
                if len(keys) != 2:
                    raise ValueError(f"{paths[0]} has keys {keys}; name the pair with --x-key and --y-key")
                x_key, y_key = keys
            for k in (x_key, y_key):
                if k not in keys:
                    raise ValueError(f"{paths[0]} has no key {k!r}; keys: {keys}")
            return z[x_key], z[y_key]
    raise ValueError("pass X.npy Y.npy, or one .npz (with --x-key/--y-key when it holds more than two arrays)")


def main(argv: list[str] | None = None) -> int:
    """`reproduce mine X.npy Y.npy` / `reproduce mine data.npz --x-key a --y-key b`."""
    d = MineConfig()
    p = argparse.ArgumentParser(prog="reproduce mine", description="Estimate I(X;Y) in nats with MINE "
                                "(held-out Donsker-Varadhan bound, bias-corrected gradients).")
    p.add_argument("files", nargs="+", help="X.npy Y.npy, or data.npz")
    p.add_argument("--x-key"), p.add_argument("--y-key")
    p.add_argument("--steps", type=int, default=d.steps)
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--lr", type=float, default=d.lr)
    p.add_argument("--loss", choices=LOSSES, default=d.loss)
    p.add_argument("--t-bound", type=float, default=d.t_bound,
                   help="soft cap on T (0 = off); 5 steadies image fits, and caps the estimate below 2x it")
    p.add_argument("--clip-std", type=float, default=d.clip_std, help="clip standardised vectors (0 = off)")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--device", default=d.device)
    p.add_argument("--precision", choices=PRECISIONS, default=d.precision,
                   help="training arithmetic: fp32, bf16 (autocast) or auto (bf16 where native); the bound is fp32")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (0 = torch's default; 1 is "
                   "much faster for these small networks on a busy machine)")
    p.add_argument("--json", help="also write the full result (with history) to this JSON file")
    p.add_argument("--quiet", action="store_true", help="no per-evaluation progress lines")
    a = p.parse_args(argv)
    if a.threads > 0:
        torch.set_num_threads(a.threads)
    try:
        x, y = _load(a.files, a.x_key, a.y_key)
        res = estimate_mi(x, y, steps=a.steps, batch_size=a.batch_size, lr=a.lr, loss=a.loss, seed=a.seed,
                          device=a.device, precision=a.precision, t_bound=a.t_bound, clip_std=a.clip_std, progress=None if a.quiet else (lambda s: print(s, flush=True)))
    except (ValueError, OSError) as e:
        print(f"reproduce mine: error: {e}", file=sys.stderr)
        return 2
    print(f"I(X;Y) = {res.mi:.4f} +- {res.mi_std:.4f} nats ({res.mi_bits:.4f} bits); DV bound on "
          f"{res.n_test} held-out pairs, best of {len(res.history)} checkpoints at step {res.best_step}, "
          f"{res.wall_s:.1f} s on {res.device}")
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(res.to_dict(), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
