"""Calibration of the verdict rules of `reproduce claims` (reproduce/analyses/verdicts.py): simulated
null cases (both methods' seeds from one distribution) at the seed counts the table meets, from
three shapes of RL returns, run through the project's own verdict functions; the false-verdict rate
('holds' or 'does not hold' under the null) must stay within 5%, and a true difference of 1.5 SD
must be found at a stated rate. The old rule (a percentile bootstrap of the seed means) is kept here
to show that these checks reject it.

Tolerance: a rate estimated from n independent cases has standard error sqrt(p(1-p)/n); a rate is
within 5% when it is at most 0.05 + 2 * sqrt(0.05 * 0.95 / n) (tol() below). The draws are seeded,
so each run of the suite sees the same cases.

    .venv/bin/python tests/test_claims_calibration.py     # prints the calibration table
"""
from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy import stats

from reproduce.analyses import verdicts as V

SHAPES = ("normal", "log-normal", "two-mode")
TRIALS = 20_000
AGG_TRIALS, AGG_REPS, TASKS = 1000, 1000, 4


def tol(n: int, p: float = 0.05) -> float:
    """Two standard errors of a rate p estimated from n cases."""
    return 2 * np.sqrt(p * (1 - p) / n)


def draw(shape: str, size, rng: np.random.Generator) -> np.ndarray:
    """Returns of one shape, standardised to mean 0 and sd 1: normal; log-normal (sigma 1, skewed
    to the right like a few lucky seeds); two-mode (half the seeds learn, half stall: modes at +-1
    with sd 0.1 each, the shape that breaks small-sample t tests)."""
    if shape == "normal":
        return rng.normal(size=size)
    if shape == "log-normal":
        return (np.exp(rng.normal(size=size)) - np.exp(0.5)) / np.sqrt((np.e - 1) * np.e)
    return (np.where(rng.random(size) < 0.5, 1.0, -1.0) + 0.1 * rng.normal(size=size)) / np.sqrt(1.01)


def seeds(shape: str, trials: int, n: int, rng, shift: float = 0.0, loc: float = 300.0, sd: float = 100.0):
    """(final, mean over evaluations) of n seeds per trial, return-scaled; the mean over evaluations is
    correlated with the final (0.71), and `shift` (in sd) moves both."""
    final = draw(shape, (trials, n), rng)
    mean = (final + draw(shape, (trials, n), rng)) / np.sqrt(2)
    return loc + sd * (final + shift), loc + sd * (mean + shift)


def better_rate(shape: str, n: int, shift: float = 0.0, rule=None, trials: int = TRIALS,
                seed: int = 0) -> dict[str, float]:
    """Rates of each verdict of 'A better than B' (`rule`: verdicts.better_codes) over simulated
    comparisons, A's returns shifted by `shift` sd."""
    rng = np.random.default_rng(seed)
    fa, ma = seeds(shape, trials, n, rng, shift)
    fb, mb = seeds(shape, trials, n, rng)
    codes = (rule or V.better_codes)(fa, fb, ma, mb)
    return {"holds": float(np.mean(codes == V.HOLDS_C)), "fails": float(np.mean(codes == V.FAILS_C)),
            "false": float(np.mean((codes == V.HOLDS_C) | (codes == V.FAILS_C)))}


def near_rate(shape: str, n: int, delta: float, sd: float, trials: int = TRIALS, seed: int = 1) -> dict[str, float]:
    """Rates of each verdict of 'A near B' (margin V.NEAR) with a true difference `delta` in return."""
    rng = np.random.default_rng(seed)
    fa, ma = seeds(shape, trials, n, rng, shift=delta / sd, sd=sd)
    fb, mb = seeds(shape, trials, n, rng, sd=sd)
    codes = V.near_codes(fa, fb, ma, mb)
    return {"holds": float(np.mean(codes == V.HOLDS_C)), "fails": float(np.mean(codes == V.FAILS_C))}


@functools.lru_cache(maxsize=None)
def _aggregate_stats(shape: str, n: int, shift: float, trials: int, seed: int) -> dict:
    """verdicts.aggregate over simulated comparisons at TASKS tasks x n seeds a side (cached: each
    bootstrap is read with and without the guard)."""
    rng = np.random.default_rng(seed)
    loc, scale = np.linspace(0.15, 0.6, TASKS), np.linspace(0.05, 0.2, TASKS)
    x = loc + scale * (draw(shape, (trials, n, TASKS), rng) + shift)
    y = loc + scale * draw(shape, (trials, n, TASKS), rng)
    return V.aggregate(x, y, reps=AGG_REPS, seed=seed)


def aggregate_rate(shape: str, n: int, shift: float = 0.0, guard: bool = False, trials: int = AGG_TRIALS,
                   seed: int = 2) -> float:
    """Rate of 'holds' or 'does not hold' (shift 0) or of 'holds' (shift > 0) of the aggregate rule at
    TASKS tasks x n seeds a side, A's scores shifted by `shift` sd; each task has its own location
    and spread of normalised scores."""
    codes = V.aggregate_codes(_aggregate_stats(shape, n, shift, trials, seed), n, n, guard=guard)
    return float(np.mean(codes == V.HOLDS_C)) if shift else float(np.mean((codes == V.HOLDS_C) | (codes == V.FAILS_C)))


def old_rule(final_a, final_b, mean_a, mean_b, reps: int = 1000, seed: int = 0) -> np.ndarray:
    """The rule before: 95% percentile bootstrap of the difference of the seed means (each side's seeds
    resampled on their own), 'holds' when final and mean lie above 0, 'does not hold' when final lies
    below, from 2 seeds a side; vectorised over the trials."""
    rng = np.random.default_rng(seed)

    def ci(a, b):
        ia = rng.integers(0, a.shape[1], (a.shape[0], reps, a.shape[1]))
        ib = rng.integers(0, b.shape[1], (b.shape[0], reps, b.shape[1]))
        draws = np.take_along_axis(a[:, None], ia, 2).mean(2) - np.take_along_axis(b[:, None], ib, 2).mean(2)
        return np.percentile(draws, [2.5, 97.5], axis=1)

    (fl, fh), (ml, _) = ci(final_a, final_b), ci(mean_a, mean_b)
    return np.where((fl > 0) & (ml > 0), V.HOLDS_C, np.where(fh < 0, V.FAILS_C, V.UNSURE_C))


# ----------------------------------------------------------------------------- the interval itself
def test_welch_interval_is_scipys_and_batches_row_by_row():
    a, b = np.array([151.0, 290.0, 80.0, 400.0]), np.array([26.0, 27.0, 60.0])
    ref = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    diff, low, high = V.welch(a, b)
    assert diff == pytest.approx(a.mean() - b.mean()) and (low, high) == pytest.approx((ref.low, ref.high))
    # By hand: se^2 = s_a^2/4 + s_b^2/3, df by Welch-Satterthwaite, t quantile 0.975.
    va, vb = a.var(ddof=1) / 4, b.var(ddof=1) / 3
    df = (va + vb) ** 2 / (va ** 2 / 3 + vb ** 2 / 2)
    assert high - diff == pytest.approx(stats.t.ppf(0.975, df) * np.sqrt(va + vb))
    batch = np.stack([a, a + 5.0, a * 2])
    rows = V.welch(batch, np.stack([b, b, b]))
    for i in range(3):
        assert [r[i] for r in rows] == pytest.approx(list(V.welch(batch[i], b)))
    mean, low, high = V.one_sample(a)
    ref1 = stats.ttest_1samp(a, 0.0).confidence_interval(0.95)
    assert (low, high) == pytest.approx((ref1.low, ref1.high)) and mean == pytest.approx(a.mean())


def test_two_seeds_a_side_is_not_enough_whatever_the_gap():
    far = V.better_codes(np.array([900.0, 901.0]), np.array([0.0, 1.0]), np.array([900.0, 901.0]), np.array([0.0, 1.0]))
    assert far == V.SHORT_C and V.MIN_SEEDS == 3
    three = V.better_codes(np.array([900.0, 901.0, 902.0]), np.array([0.0, 1.0, 2.0]),
                           np.array([900.0, 901.0, 902.0]), np.array([0.0, 1.0, 2.0]))
    assert three == V.HOLDS_C


# ----------------------------------------------------------------------------- per-task calibration
@pytest.mark.parametrize("shape", SHAPES)
def test_better_rule_false_verdicts_within_5_percent_under_the_null(shape):
    for n in (2, 3, 5, 10):
        rate = better_rate(shape, n)["false"]
        assert rate <= 0.05 + tol(TRIALS), f"{shape}, {n} seeds a side: {rate:.3f} false verdicts"


def test_welch_alone_at_two_seeds_is_not_calibrated_for_two_mode_returns():
    """Why MIN_SEEDS is 3: Welch's interval without the guard, at 2 seeds a side of two-mode returns."""
    def unguarded(fa, fb, ma, mb):
        fin, mean = V.welch(fa, fb), V.welch(ma, mb)
        holds = (V.side(fin) == 1) & (V.side(mean) == 1)
        return np.where(holds, V.HOLDS_C, np.where(V.side(fin) == -1, V.FAILS_C, V.UNSURE_C))

    assert better_rate("two-mode", 2, rule=unguarded)["false"] > 0.05 + tol(TRIALS)
    assert better_rate("two-mode", 3, rule=unguarded)["false"] <= 0.05


@pytest.mark.parametrize("shape", SHAPES)
def test_better_rule_finds_a_difference_of_one_and_a_half_sd(shape):
    """Stated power at a true difference of 1.5 sd (final and mean over evaluations both shifted):
    at least 30% at 5 seeds a side and 80% at 10 ('holds' needs both intervals above 0; the
    noncentral t gives 0.55 and 0.89 for the final alone)."""
    assert better_rate(shape, 5, shift=1.5)["holds"] >= 0.30 - tol(TRIALS, 0.3)
    assert better_rate(shape, 10, shift=1.5)["holds"] >= 0.80 - tol(TRIALS, 0.8)
    assert better_rate(shape, 10, shift=-1.5)["fails"] >= 0.80 - tol(TRIALS, 0.8)


@pytest.mark.parametrize("shape", SHAPES)
def test_near_rule_at_the_margin_and_inside_it(shape):
    """At a true difference of exactly the margin neither verdict is true: each stays within 2.5% and
    both within 5%. At a true difference of 0 with sd half the margin, 'holds' at least 25% of the
    time at 5 seeds a side and 80% at 10; at 3 times the margin, 'does not hold' at 80% from 5."""
    for n in (3, 5, 10):
        r = near_rate(shape, n, V.NEAR, sd=V.NEAR / 2)
        assert r["holds"] <= 0.025 + tol(TRIALS, 0.025) and r["fails"] <= 0.025 + tol(TRIALS, 0.025), (shape, n, r)
        assert r["holds"] + r["fails"] <= 0.05 + tol(TRIALS)
    assert near_rate(shape, 5, 0.0, sd=V.NEAR / 2)["holds"] >= 0.25 - tol(TRIALS, 0.25)
    assert near_rate(shape, 10, 0.0, sd=V.NEAR / 2)["holds"] >= 0.80 - tol(TRIALS, 0.8)
    assert near_rate(shape, 5, 3 * V.NEAR, sd=V.NEAR / 2)["fails"] >= 0.80 - tol(TRIALS, 0.8)


def test_the_old_percentile_bootstrap_fails_this_calibration():
    """The check has teeth: the old rule says 'holds' or 'does not hold' far too often."""
    for shape in SHAPES:
        for n in (2, 3):
            rate = better_rate(shape, n, rule=old_rule, trials=2000)["false"]
            assert rate > 0.05 + tol(2000), f"{shape}, {n} seeds: the old rule's rate {rate:.3f} would pass"


# ----------------------------------------------------------------------------- aggregate calibration
def test_aggregate_matches_rliables_points_and_intervals():
    rliable = pytest.importorskip("rliable.library")
    from rliable import metrics

    rng = np.random.default_rng(3)
    x, y = rng.uniform(0, 1, (6, 3)), rng.uniform(0.1, 1.1, (5, 3))
    ours = V.aggregate(x, y, reps=4000, seed=0)
    assert float(ours["P(A>B)"][0]) == pytest.approx(metrics.probability_of_improvement(x, y))
    assert float(ours["IQM diff"][0]) == pytest.approx(metrics.aggregate_iqm(x) - metrics.aggregate_iqm(y))
    funcs = {"P(A>B)": metrics.probability_of_improvement,
             "IQM diff": lambda a, b: metrics.aggregate_iqm(a) - metrics.aggregate_iqm(b)}
    for name, func in funcs.items():
        np.random.seed(0)  # rliable's resampling draws from numpy's global generator
        _, ci = rliable.get_interval_estimates({"p": (x, y)}, func, reps=600)  # arch's loop: slow
        # Two bootstraps of 4000 and 600 draws: their 2.5% and 97.5% points agree to a few hundredths.
        assert [float(ours[name][1]), float(ours[name][2])] == pytest.approx(np.ravel(ci["p"]).tolist(), abs=0.04)


@pytest.mark.parametrize("shape", SHAPES)
def test_aggregate_rule_calibration_at_four_tasks(shape):
    """At 4 tasks (the table's DMC and Jaco sets) the stratified bootstrap is within 5% from
    AGG_MIN_SEEDS seeds a side; below it, its measured rate is the one the verdict quotes
    (AGG_NULL_RATE), above 5%, and the guarded rule gives no verdict."""
    assert aggregate_rate(shape, V.AGG_MIN_SEEDS) <= 0.05 + tol(AGG_TRIALS)
    assert aggregate_rate(shape, V.AGG_MIN_SEEDS, guard=True) <= 0.05 + tol(AGG_TRIALS)
    for n, quoted in V.AGG_NULL_RATE.items():
        assert n < V.AGG_MIN_SEEDS
        rate = aggregate_rate(shape, n)
        assert abs(rate - quoted) <= 2.5 * np.sqrt(quoted * (1 - quoted) / AGG_TRIALS), (shape, n, rate)
        assert aggregate_rate(shape, n, guard=True) == 0.0  # every case 'not enough seeds'
    assert aggregate_rate(shape, 5, shift=1.5) >= 0.70  # a 1.5-sd lead on every task, 5 seeds a side


# ----------------------------------------------------------------------------- power
def test_seeds_needed_is_cohens_table():
    """Cohen (1988) Table 2.4.1, two-sided alpha 0.05, power 0.8, equal sd: d = 0.5, 0.8, 1.0 need
    64, 26 and 17 seeds a side (Welch's df equals the pooled test's 2n - 2 there)."""
    assert [V.seeds_needed(d, 1.0, 1.0) for d in (0.5, 0.8, 1.0)] == [64, 26, 17]
    assert V.seeds_needed(50.0, 100.0, 100.0) == 64  # scale-free
    assert V.seeds_needed(100.0, 1.0, 1.0) == V.MIN_SEEDS  # never below the rule's minimum
    assert V.seeds_needed(0.0, 1.0, 1.0) is None


def test_power_against_simulation_with_unequal_spreads():
    rng = np.random.default_rng(4)
    a, b = rng.normal(1.0, 1.0, (TRIALS, 8)), rng.normal(0.0, 2.0, (TRIALS, 8))
    _, low, high = V.welch(a, b)
    assert float(V.welch_power(1.0, 1.0, 2.0, 8, 8)) == pytest.approx(np.mean((low > 0) | (high < 0)), abs=0.015)
    found = V.detectable(1.0, 2.0, 8, 8)
    assert float(V.welch_power(found, 1.0, 2.0, 8, 8)) == pytest.approx(V.POWER, abs=1e-6)
    # The normal approximation (z_0.975 + z_0.8) * se is a lower bound that t approaches with many seeds.
    z = (stats.norm.ppf(0.975) + stats.norm.ppf(0.8)) * np.sqrt(5 / 8)
    assert z < found < 1.2 * z
    z400 = (stats.norm.ppf(0.975) + stats.norm.ppf(0.8)) * np.sqrt(2 / 400)
    assert V.detectable(1.0, 1.0, 400, 400) == pytest.approx(z400, rel=0.01)


def test_near_power_against_simulation():
    """The noncentral t at Welch's df from the true spreads approximates the rule, whose df is
    estimated: within 0.03 at 6 and 10 seeds a side."""
    rng = np.random.default_rng(5)
    sd = V.NEAR / 2
    fa, fb = rng.normal(20.0, sd, (TRIALS, 10)), rng.normal(0.0, sd, (TRIALS, 10))
    _, low, high = V.welch(fa, fb)
    inside = np.mean((low > -V.NEAR) & (high < V.NEAR))
    assert V.near_power(20.0, sd, sd, 10, 10) == pytest.approx(inside, abs=0.03)
    fa = rng.normal(160.0, sd, (TRIALS, 6))
    _, low, high = V.welch(fa, fb[:, :6])
    assert V.near_power(160.0, sd, sd, 6, 6) == pytest.approx(np.mean(low > V.NEAR), abs=0.03)


def calibration_table() -> str:
    """The false-verdict rates under the null by shape and seeds a side, old rule and new."""
    lines = ["| shape | seeds a side | old rule (percentile bootstrap) | new rule (Welch t, >= 3 a side) |",
             "|---|---|---|---|"]
    for shape in SHAPES:
        for n in (2, 3, 5, 10):
            old = better_rate(shape, n, rule=old_rule, trials=2000)["false"]
            lines.append(f"| {shape} | {n} | {old:.3f} | {better_rate(shape, n)['false']:.3f} |")
    lines += ["", f"| shape | seeds a side x {TASKS} tasks | aggregate, bootstrap alone | aggregate rule (>= {V.AGG_MIN_SEEDS}) |",
              "|---|---|---|---|"]
    for shape in SHAPES:
        for n in (2, 3, 4, 5, 10):
            lines.append(f"| {shape} | {n} | {aggregate_rate(shape, n):.3f} | {aggregate_rate(shape, n, guard=True):.3f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(calibration_table())
