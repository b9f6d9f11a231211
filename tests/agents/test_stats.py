"""Aggregate statistics of Agarwal et al. 2021 against hand-computed and exactly enumerated truths."""

import itertools

import numpy as np
import pytest
from scipy.stats import trim_mean

from rough_terrain_gym.agents.stats import (
    aggregate,
    iqm,
    mean,
    normalized,
    performance_profile,
    performance_profile_ci,
    probability_of_improvement,
    stratified_bootstrap_ci,
)

# ---------------------------------------------------------------------------------------------- IQM


def test_iqm_of_one_to_eight_is_the_mean_of_three_to_six():
    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)  # cuts int(0.25 * 8) = 2 each end: 3, 4, 5, 6
    assert iqm(np.arange(1, 9).reshape(2, 4)) == pytest.approx(4.5)  # pooled over runs and tasks


@pytest.mark.parametrize("n", [1, 3, 5, 7, 10, 13])
def test_iqm_agrees_with_scipy_trim_mean_on_awkward_sizes(n):
    rng = np.random.default_rng(n)
    for shape in [(n, 1), (1, n), (n, 3)]:
        scores = rng.normal(size=shape) * 10.0
        assert iqm(scores) == pytest.approx(float(trim_mean(scores.ravel(), 0.25)), rel=0, abs=1e-12)


def test_iqm_is_invariant_to_permutation_and_ignores_one_huge_outlier():
    rng = np.random.default_rng(3)
    scores = rng.normal(size=(6, 5))
    assert iqm(rng.permutation(scores.ravel()).reshape(5, 6)) == pytest.approx(iqm(scores), abs=1e-12)
    with_outlier = np.array([1.0, 2, 3, 4, 5, 6, 7, 1e12])
    assert iqm(with_outlier) == pytest.approx(4.5)
    assert mean(with_outlier) > 1e10


def test_mean_pools_all_values():
    assert mean([[1.0, 2.0], [3.0, 10.0]]) == pytest.approx(4.0)


# ----------------------------------------------------------------------------------------- bootstrap


def test_constant_matrix_gives_a_point_interval():
    low, high = stratified_bootstrap_ci(np.full((5, 4), 0.7))
    assert low == pytest.approx(0.7, rel=1e-12)
    assert high == pytest.approx(0.7, rel=1e-12)


@pytest.mark.parametrize("statistic", [iqm, mean, lambda m: float(np.median(m))])
def test_one_run_leaves_nothing_to_resample(statistic):
    scores = np.array([[3.0, -1.0, 8.0, 2.5, 0.0]])
    low, high = stratified_bootstrap_ci(scores, statistic, reps=50)
    assert low == pytest.approx(statistic(scores), abs=1e-12)
    assert high == pytest.approx(statistic(scores), abs=1e-12)


def test_interval_contains_the_point_estimate_and_depends_on_the_seed_alone():
    for data_seed in range(5):
        scores = np.random.default_rng(data_seed).gamma(2.0, size=(10, 50))
        low, high = stratified_bootstrap_ci(scores)
        assert low < iqm(scores) < high
        assert aggregate(scores) == {"iqm": iqm(scores), "ci95": [low, high], "mean": mean(scores)}
    assert stratified_bootstrap_ci(scores, seed=7) == stratified_bootstrap_ci(scores, seed=7)
    assert stratified_bootstrap_ci(scores, seed=7) != stratified_bootstrap_ci(scores, seed=8)


def test_wider_confidence_gives_a_wider_interval():
    scores = np.random.default_rng(0).normal(size=(8, 6))
    low90, high90 = stratified_bootstrap_ci(scores, confidence=0.90)
    low99, high99 = stratified_bootstrap_ci(scores, confidence=0.99)
    assert low99 < low90 < high90 < high99


def _exact_quantile(values: list[float], q: float) -> float:
    """Inverse CDF of the uniform distribution over ``values``: the smallest v with P(V <= v) >= q."""
    ordered = np.sort(values)
    return float(ordered[int(np.ceil(q * len(ordered))) - 1])


def test_monte_carlo_interval_matches_the_exactly_enumerated_stratified_bootstrap():
    # 3 runs x 2 tasks: each column has 3**3 = 27 equally likely ordered resamples, independently of the
    # other, so the stratified bootstrap distribution of the mean is uniform over 27 x 27 = 729 cases.
    scores = np.array([[0.0, 6.0], [1.0, 3.0], [5.0, 0.0]])
    triples = list(itertools.product(range(3), repeat=3))
    stratified = [(scores[list(a), 0].sum() + scores[list(b), 1].sum()) / 6 for a in triples for b in triples]
    # Tolerance: at 20000 reps the empirical CDF at a point has standard deviation
    # sqrt(0.025 * 0.975 / 20000) = 0.0011, so the Monte-Carlo 2.5th percentile lies between the exact
    # 2.0 % and 3.0 % quantiles (4.5 standard deviations each side), and likewise at 97.5.
    low_band = (_exact_quantile(stratified, 0.020), _exact_quantile(stratified, 0.030))
    high_band = (_exact_quantile(stratified, 0.970), _exact_quantile(stratified, 0.980))
    assert low_band == pytest.approx((2 / 3, 5 / 6))  # hand check of the enumeration's atoms
    assert high_band == pytest.approx((13 / 3, 4.5))
    for seed in range(3):
        low, high = stratified_bootstrap_ci(scores, mean, reps=20000, seed=seed)
        assert low_band[0] - 1e-12 <= low <= low_band[1] + 1e-12
        assert high_band[0] - 1e-12 <= high <= high_band[1] + 1e-12
    # The check discriminates: resampling whole rows (no stratification) has the exact interval [2, 3],
    # the row sums 6, 4, 5 being nearly equal, far outside both bands.
    rows = [scores[list(a)].sum() / 6 for a in triples]
    assert _exact_quantile(rows, 0.025) == pytest.approx(2.0)
    assert _exact_quantile(rows, 0.975) == pytest.approx(3.0)


def test_bootstrap_is_fast_enough_for_the_report():
    import time

    scores = np.random.default_rng(0).normal(size=(10, 50))
    start = time.perf_counter()
    stratified_bootstrap_ci(scores, reps=2000)
    assert time.perf_counter() - start < 10.0  # a per-replicate Python loop would take minutes


# ------------------------------------------------------------------------- probability of improvement


def test_uniformly_better_runs_improve_with_certainty():
    rng = np.random.default_rng(0)
    y = rng.uniform(0.0, 1.0, size=(5, 4))
    x = rng.uniform(2.0, 3.0, size=(7, 4))
    assert probability_of_improvement(x, y) == {"p": 1.0, "ci95": [1.0, 1.0]}
    assert probability_of_improvement(y, x) == {"p": 0.0, "ci95": [0.0, 0.0]}


def test_identical_algorithms_tie():
    x = np.random.default_rng(1).normal(size=(6, 3))
    assert probability_of_improvement(x, x)["p"] == pytest.approx(0.5)
    assert probability_of_improvement(np.ones((2, 3)), np.ones((4, 3)))["p"] == pytest.approx(0.5)


def test_hand_worked_probability_with_ties():
    x = np.array([[1.0, 5.0], [2.0, 5.0]])  # N = 2 runs, 2 tasks
    y = np.array([[1.0, 5.0], [3.0, 4.0], [0.0, 6.0]])  # K = 3 runs
    # Task 0, x = (1, 2) against y = (1, 3, 0):
    #   x=1: S(1,1)=0.5, S(1,3)=0, S(1,0)=1;  x=2: S(2,1)=1, S(2,3)=0, S(2,0)=1;  sum 3.5, / (2*3) = 7/12
    # Task 1, x = (5, 5) against y = (5, 4, 6):
    #   each x=5: S(5,5)=0.5, S(5,4)=1, S(5,6)=0 -> 1.5;  sum 3, / 6 = 1/2
    # P(X > Y) = (7/12 + 6/12) / 2 = 13/24
    result = probability_of_improvement(x, y)
    assert result["p"] == pytest.approx(13 / 24, abs=1e-12)
    assert result["ci95"][0] <= result["p"] <= result["ci95"][1]


def test_probability_of_improvement_is_antisymmetric():
    rng = np.random.default_rng(2)
    x = rng.integers(0, 4, size=(5, 6)).astype(float)  # small integers: many ties
    y = rng.integers(0, 4, size=(8, 6)).astype(float)
    assert probability_of_improvement(x, y)["p"] + probability_of_improvement(y, x)["p"] == pytest.approx(1.0)


# ------------------------------------------------------------------------------- performance profile


def test_performance_profile_counts_scores_strictly_above_tau():
    scores = np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]])
    profile = performance_profile(scores, [-1.0, 0.0, 2.5, 5.0])
    np.testing.assert_allclose(profile, [1.0, 5 / 6, 3 / 6, 0.0])  # 0 and 5 themselves are not above


def test_performance_profile_is_non_increasing_and_inside_its_bands():
    scores = np.random.default_rng(4).normal(size=(10, 20))
    taus = np.linspace(-3.0, 3.0, 61)
    profile, low, high = performance_profile_ci(scores, taus, reps=500)
    np.testing.assert_array_equal(profile, performance_profile(scores, taus))
    assert np.all(np.diff(profile) <= 0)
    assert np.all(low <= profile) and np.all(profile <= high)
    assert np.any(low < high)


# --------------------------------------------------------------------------------------- normalized


def test_normalized_maps_low_to_zero_and_high_to_one_per_task():
    low = np.array([0.0, 10.0, -5.0])
    high = np.array([1.0, 20.0, 5.0])
    np.testing.assert_allclose(normalized(np.stack([low, high]), low, high), [[0, 0, 0], [1, 1, 1]])
    np.testing.assert_allclose(normalized([[15.0, 0.0, 0.0]], low, high), [[15.0, -1.0, 0.5]])
    np.testing.assert_allclose(normalized([2.0, 4.0], 2.0, 6.0), [0.0, 0.5])


def test_normalized_refuses_an_empty_range_naming_the_task():
    with pytest.raises(ValueError, match="task index 1"):
        normalized(np.ones((2, 3)), [0.0, 4.0, 0.0], [1.0, 4.0, 2.0])
    with pytest.raises(ValueError, match="high == low"):
        normalized(np.ones((2, 3)), 3.0, 3.0)
    with pytest.raises(ValueError, match="broadcast"):
        normalized(np.ones((2, 3)), [0.0, 1.0], [1.0, 2.0])


# ---------------------------------------------------------------------------------------- refusals

GOOD = np.ones((3, 2))


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: iqm([]), r"empty \(shape \(0,\)\)"),
        (lambda: mean(np.ones((0, 3))), "empty"),
        (lambda: stratified_bootstrap_ci(np.ones((0, 3))), "empty"),
        (lambda: stratified_bootstrap_ci(np.ones(5)), r"2-D .*shape \(5,\)"),
        (lambda: aggregate(np.ones((2, 2, 2))), r"2-D .*shape \(2, 2, 2\)"),
        (lambda: iqm([1.0, np.nan]), r"non-finite value nan at index \(1,\)"),
        (lambda: aggregate([[1.0, 2.0], [np.inf, 0.0]]), r"non-finite value inf at index \(1, 0\)"),
        (lambda: probability_of_improvement(GOOD, [[1.0, -np.inf]]), "y holds a non-finite value -inf"),
        (lambda: probability_of_improvement(GOOD, np.ones((3, 3))), "x has 2 tasks but y has 3"),
        (lambda: stratified_bootstrap_ci(GOOD, reps=0), "reps must be at least 1, got 0"),
        (lambda: probability_of_improvement(GOOD, GOOD, reps=-5), "got -5"),
        (lambda: stratified_bootstrap_ci(GOOD, confidence=0.0), r"confidence .*got 0\.0"),
        (lambda: aggregate(GOOD, confidence=1.0), r"confidence .*got 1\.0"),
        (lambda: performance_profile_ci(GOOD, [0.0], confidence=95), "confidence .*got 95"),
        (lambda: performance_profile(GOOD, []), "taus is empty"),
        (lambda: performance_profile(GOOD, [0.0, np.nan]), "taus holds a non-finite value nan"),
        (lambda: performance_profile(np.ones(4), [0.0]), "2-D"),
        (lambda: normalized([np.nan], 0.0, 1.0), "scores holds a non-finite value nan"),
    ],
)
def test_bad_inputs_are_refused_naming_the_value(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# ------------------------------------------------------------------------------------------ rliable


def test_agrees_with_rliable_within_monte_carlo_tolerance():
    pytest.importorskip("rliable", reason="rliable is not installed; it is not a dependency of this project")
    from rliable import library as rly
    from rliable import metrics

    rng = np.random.default_rng(5)
    x = rng.normal(1.0, 1.0, size=(10, 8))
    y = rng.normal(0.5, 1.0, size=(12, 8))
    reps = 20000
    point, intervals = rly.get_interval_estimates(
        {"x": x}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=reps, random_state=np.random.RandomState(0)
    )
    ours = aggregate(x, reps=reps)
    assert ours["iqm"] == pytest.approx(float(np.ravel(point["x"])[0]), abs=1e-12)
    theirs = np.ravel(intervals["x"])
    width = theirs[1] - theirs[0]
    # Two Monte-Carlo estimates of each percentile: 20000 reps put each within a few % of the width.
    np.testing.assert_allclose(ours["ci95"], theirs, atol=0.05 * width)

    point, intervals = rly.get_interval_estimates(
        {"x,y": (x, y)}, metrics.probability_of_improvement, reps=reps, random_state=np.random.RandomState(0)
    )
    ours = probability_of_improvement(x, y, reps=reps)
    assert ours["p"] == pytest.approx(float(np.ravel(point["x,y"])[0]), abs=1e-12)
    theirs = np.ravel(intervals["x,y"])
    np.testing.assert_allclose(ours["ci95"], theirs, atol=0.05 * (theirs[1] - theirs[0]))
