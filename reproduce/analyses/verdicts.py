"""The statistics behind the verdicts of `reproduce claims` (docs/claims.md, "The rule").

Every function takes seeds on the last axis and any batch axes before it, so the table (one
comparison at a time) and the calibration test (thousands of simulated comparisons at once) run
the same code. Verdict codes: HOLDS_C, FAILS_C, UNSURE_C, SHORT_C (too few seeds for the rule).

- Per task, 'A better than B': Welch's t interval (95%) of the difference of the seed means, for
  the final return and for the mean over evaluations; at least MIN_SEEDS seeds a side.
- Per task, 'A near B': two one-sided Welch t tests (TOST) against the margin NEAR, read off the
  same 95% interval, so each direction spends 2.5%.
- Aggregate: rliable's probability of improvement and IQM difference with a stratified bootstrap
  (each task's runs resampled within the task, each method on its own), at least AGG_MIN_SEEDS.
- Power: the noncentral t for Welch's statistic at alpha ALPHA and power POWER.
Torch-free; numpy and scipy only.
"""
from __future__ import annotations

import numpy as np
from scipy import optimize, stats

ALPHA = 0.05
"""Two-sided level of every interval: a verdict either way spends ALPHA / 2."""
LEVEL = 1 - ALPHA
MIN_SEEDS = 3
"""Seeds a side below which a per-task verdict is 'not enough seeds'. At 2 a side no test is valid
without assuming the shape of the returns: an exact permutation test's smallest two-sided p is 1/3,
and Welch's t, valid there only for normal returns, says 'holds' or 'does not hold' in about 8% of
null cases when seeds either learn or stall (a two-mode mixture; docs/claims.md)."""
NEAR = 100.0
"""The margin of 'A near B', in return."""
POWER = 0.8
AGG_MIN_SEEDS = 4
"""Seeds a side (on every task) below which the aggregate rule is 'not enough seeds': at 4 tasks the
stratified percentile bootstrap is anti-conservative with 2 and 3 seeds a side (AGG_NULL_RATE) and
within 5% from 4 (tests/test_claims_calibration.py; docs/claims.md)."""
AGG_NULL_RATE = {2: 0.08, 3: 0.055}
"""Seeds a side -> the aggregate rule's rate of 'holds' or 'does not hold' under the null at 4 tasks
without the guard (6000 null cases each of a normal, a log-normal and a two-mode shape, 1000
resamples: 7.3-8.1% at 2, 5.2-5.6% at 3, 4.6-5.0% at 4, 4.4-4.6% at 5): what the verdict quotes
where the guard withholds it."""
AGG_REPS = 2000
HOLDS_C, FAILS_C, UNSURE_C, SHORT_C = 1, -1, 0, 2


# ----------------------------------------------------------------------------- intervals
def _df(va: np.ndarray, vb: np.ndarray, na: int, nb: int) -> np.ndarray:
    """Welch-Satterthwaite degrees of freedom from the squared standard errors va = s_a^2/n_a, vb."""
    with np.errstate(invalid="ignore", divide="ignore"):
        df = (va + vb) ** 2 / (va ** 2 / (na - 1) + vb ** 2 / (nb - 1))
    # Both samples constant: the interval is a point whatever df is; keep df finite.
    return np.where(np.isfinite(df), df, na + nb - 2)


def welch(a, b, level: float = LEVEL) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean(a) - mean(b), low, high): Welch's t interval at `level`, seeds on the last axis
    (at least 2 a side; NaN bounds otherwise)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    na, nb = a.shape[-1], b.shape[-1]
    diff = a.mean(-1) - b.mean(-1)
    if na < 2 or nb < 2:
        nan = np.full_like(diff, np.nan)
        return diff, nan, nan
    va, vb = a.var(-1, ddof=1) / na, b.var(-1, ddof=1) / nb
    half = stats.t.ppf(0.5 + level / 2, _df(va, vb, na, nb)) * np.sqrt(va + vb)
    return diff, diff - half, diff + half


def one_sample(x, level: float = LEVEL) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, low, high): the t interval of the mean of x at `level`, seeds on the last axis."""
    x = np.asarray(x, float)
    n, mean = x.shape[-1], x.mean(-1)
    if n < 2:
        nan = np.full_like(mean, np.nan)
        return mean, nan, nan
    half = stats.t.ppf(0.5 + level / 2, n - 1) * x.std(-1, ddof=1) / np.sqrt(n)
    return mean, mean - half, mean + half


def side(ci) -> np.ndarray:
    """+1 where the interval (point, low, high) lies above 0, -1 below, 0 where it holds 0 (or is NaN)."""
    _, low, high = ci
    return np.where(np.asarray(low) > 0, 1, np.where(np.asarray(high) < 0, -1, 0))


# ----------------------------------------------------------------------------- per-task rules
def better_codes(final_a, final_b, mean_a, mean_b) -> np.ndarray:
    """'A better than B' from each side's seeds: HOLDS_C when the final and the mean-over-evaluations
    intervals both lie above 0, FAILS_C when the final interval lies below 0, SHORT_C with fewer than
    MIN_SEEDS a side, else UNSURE_C."""
    fin, mean = welch(final_a, final_b), welch(mean_a, mean_b)
    if min(np.shape(final_a)[-1], np.shape(final_b)[-1]) < MIN_SEEDS:
        return np.full(np.shape(fin[0]), SHORT_C)
    holds = (side(fin) == 1) & (side(mean) == 1)
    return np.where(holds, HOLDS_C, np.where(side(fin) == -1, FAILS_C, UNSURE_C))


def near_codes(final_a, final_b, mean_a, mean_b, margin: float = NEAR) -> np.ndarray:
    """'A near B' (TOST at the margin): HOLDS_C when both 95% intervals lie inside (-margin, margin),
    FAILS_C when the final interval lies wholly beyond one end, SHORT_C with fewer than MIN_SEEDS a
    side, else UNSURE_C. At a true difference of exactly the margin neither is true, and each spends
    at most 2.5%."""
    fin, mean = welch(final_a, final_b), welch(mean_a, mean_b)
    if min(np.shape(final_a)[-1], np.shape(final_b)[-1]) < MIN_SEEDS:
        return np.full(np.shape(fin[0]), SHORT_C)
    inside = (fin[1] > -margin) & (fin[2] < margin) & (mean[1] > -margin) & (mean[2] < margin)
    outside = (fin[1] > margin) | (fin[2] < -margin)
    return np.where(inside, HOLDS_C, np.where(outside, FAILS_C, UNSURE_C))


# ----------------------------------------------------------------------------- aggregate rule
def iqm(values: np.ndarray) -> np.ndarray:
    """Interquartile mean over the last axis, as scipy.stats.trim_mean(., 0.25) (rliable's IQM)."""
    v = np.sort(values, -1)
    cut = int(0.25 * v.shape[-1])
    return v[..., cut:v.shape[-1] - cut].mean(-1)


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) averaged over tasks (ties count one half); x (..., nx, M), y (..., ny, M)."""
    xx, yy = x[..., :, None, :], y[..., None, :, :]
    return ((xx > yy) + 0.5 * (xx == yy)).mean((-3, -2, -1))


def aggregate(x, y, reps: int = AGG_REPS, seed: int = 0, chunk: int = 64) -> dict[str, tuple]:
    """rliable's probability of improvement P(A>B) and IQM(A) - IQM(B) with 95% percentile
    stratified-bootstrap intervals: x (..., nx runs, M tasks), y (..., ny, M) normalised scores; each
    task's runs are resampled within the task, x and y independently (rliable's
    StratifiedIndependentBootstrap). Returns {name: (point, low, high)} arrays over the batch axes."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    batch = x.shape[:-2]
    xf, yf = x.reshape(-1, *x.shape[-2:]), y.reshape(-1, *y.shape[-2:])
    rng = np.random.default_rng(seed)
    p_draws, d_draws = [], []
    for s in range(0, len(xf), chunk):  # bounded memory: chunk x reps x runs x tasks
        xs, ys = xf[s:s + chunk], yf[s:s + chunk]
        bx = np.take_along_axis(xs[:, None], rng.integers(0, xs.shape[1], (len(xs), reps, *xs.shape[1:])), 2)
        by = np.take_along_axis(ys[:, None], rng.integers(0, ys.shape[1], (len(ys), reps, *ys.shape[1:])), 2)
        p_draws.append(_improvement(bx, by))
        d_draws.append(iqm(bx.reshape(*bx.shape[:2], -1)) - iqm(by.reshape(*by.shape[:2], -1)))
    out = {}
    for name, point, draws in (("P(A>B)", _improvement(xf, yf), p_draws),
                               ("IQM diff", iqm(xf.reshape(len(xf), -1)) - iqm(yf.reshape(len(yf), -1)), d_draws)):
        low, high = np.percentile(np.concatenate(draws), [100 * ALPHA / 2, 100 * (1 - ALPHA / 2)], axis=1)
        out[name] = tuple(v.reshape(batch) for v in (point, low, high))
    return out


def aggregate_codes(stats_: dict[str, tuple], nx: int, ny: int, guard: bool = True) -> np.ndarray:
    """The aggregate rule on aggregate()'s output: HOLDS_C when the P(A>B) interval lies above 0.5 and
    the IQM-difference interval above 0, FAILS_C when the P interval lies below 0.5, SHORT_C with fewer
    than AGG_MIN_SEEDS a side (guard), else UNSURE_C."""
    p, d = stats_["P(A>B)"], stats_["IQM diff"]
    codes = np.where((p[1] > 0.5) & (d[1] > 0), HOLDS_C, np.where(p[2] < 0.5, FAILS_C, UNSURE_C))
    return np.full(np.shape(codes), SHORT_C) if guard and min(nx, ny) < AGG_MIN_SEEDS else codes


# ----------------------------------------------------------------------------- power
def welch_power(delta, sa, sb, na, nb, alpha: float = ALPHA) -> np.ndarray:
    """Power of the two-sided Welch test at `alpha` to find a true difference `delta` with standard
    deviations sa, sb and na, nb seeds: P(|T| > t_crit) for T ~ noncentral t(df, delta / se), se =
    sqrt(sa^2/na + sb^2/nb), df Welch-Satterthwaite, t_crit the t(df) quantile 1 - alpha/2."""
    va, vb = np.square(sa) / na, np.square(sb) / nb
    df, se = _df(np.asarray(va, float), np.asarray(vb, float), na, nb), np.sqrt(va + vb)
    crit, ncp = stats.t.ppf(1 - alpha / 2, df), np.asarray(delta, float) / se
    return _nct_sf(crit, df, ncp) + _nct_sf(crit, df, -ncp)


def _nct_sf(x, df, ncp) -> np.ndarray:
    """P(T > x) for T ~ noncentral t(df, ncp); scipy returns NaN far in the tails (large ncp), where
    the normal approximation of T - ncp is exact to many digits."""
    with np.errstate(invalid="ignore"):
        p = stats.nct.sf(x, df, ncp)
    return np.where(np.isfinite(p), p, stats.norm.sf(np.asarray(x) - np.asarray(ncp)))


def near_power(delta, sa, sb, na, nb, margin: float = NEAR, alpha: float = ALPHA) -> float:
    """Power of the 'near' rule's final-return part to reach the verdict the true `delta` implies:
    'holds' when |delta| < margin (both one-sided tests at alpha/2 pass: P(T1 > c) + P(T2 > c) - 1,
    T1, T2 noncentral t with ncp (margin + delta)/se and (margin - delta)/se), else 'does not hold'
    (the interval wholly beyond the margin: P(T > c), ncp (|delta| - margin)/se)."""
    va, vb = sa ** 2 / na, sb ** 2 / nb
    df, se = float(_df(np.asarray(va, float), np.asarray(vb, float), na, nb)), np.sqrt(va + vb)
    crit = stats.t.ppf(1 - alpha / 2, df)
    if abs(delta) >= margin:
        return float(_nct_sf(crit, df, (abs(delta) - margin) / se))
    both = _nct_sf(crit, df, (margin + delta) / se) + _nct_sf(crit, df, (margin - delta) / se) - 1
    return float(max(0.0, both))


def seeds_needed(delta: float, sa: float, sb: float, mode: str = "better", most: int = 1000) -> int | None:
    """The fewest seeds a side (at least MIN_SEEDS) at which the rule reaches the verdict a true
    difference `delta` implies with power POWER, at spreads sa, sb; None above `most`."""
    def enough(n: int) -> bool:
        p = welch_power(delta, sa, sb, n, n) if mode == "better" else near_power(delta, sa, sb, n, n)
        return bool(p >= POWER)

    if not np.isfinite(delta) or (mode == "better" and delta == 0) or (mode == "near" and abs(delta) == NEAR):
        return None
    if not enough(most):
        return None
    low, high = MIN_SEEDS - 1, most  # power grows with n: bisect for the first n that is enough
    while high - low > 1:
        mid = (low + high) // 2
        low, high = (low, mid) if enough(mid) else (mid, high)
    return high


def _first_above(f, start: float) -> float:
    """The root of an increasing f past 0, bracketed by doubling from `start`."""
    high = start
    while f(high) < 0:
        high *= 2
    return float(optimize.brentq(f, 0.0 if f(0.0) < 0 else high / 2, high))


def detectable(sa: float, sb: float, na: int, nb: int, mode: str = "better") -> float:
    """'better': the smallest true difference the rule finds with power POWER at na, nb seeds and
    spreads sa, sb. 'near': the smallest margin it could show a true difference of 0 to lie inside."""
    se = float(np.sqrt(sa ** 2 / na + sb ** 2 / nb))
    if mode == "near":
        return _first_above(lambda m: near_power(0.0, sa, sb, na, nb, margin=max(m, 1e-12 * se)) - POWER, se)
    return _first_above(lambda d: float(welch_power(d, sa, sb, na, nb)) - POWER, se)
