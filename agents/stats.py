"""Aggregate statistics over training seeds, as defined by Agarwal et al. 2021, "Deep Reinforcement
Learning at the Edge of the Statistical Precipice" (NeurIPS), and its ``rliable`` library.

A score matrix has shape (runs, tasks): one row per training seed, one column per task (here one
evaluation episode or profile of a frozen suite). Every interval is a stratified percentile bootstrap:
for each task independently the runs are resampled with replacement, the statistic is taken on the
resampled matrix, ``reps`` times, and the interval is the pair of percentiles
``100 * (1 - confidence) / 2`` and ``100 * (1 + confidence) / 2`` of those values (numpy's default
linear interpolation). Each function draws from its own ``np.random.default_rng(seed)``, so a report is
reproducible.

Plain numpy: this module imports neither gymnasium nor torch.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Iterator
from functools import partial

import numpy as np
from numpy.typing import ArrayLike

IQM_TRIM = 0.25
"""Fraction of the pooled scores cut from each end by the interquartile mean, ``int(0.25 * n)`` values
each side, as ``scipy.stats.trim_mean(x, 0.25)``."""
RESAMPLE_BUDGET = 4_000_000
"""Most resampled elements held at once (reps x runs x tasks, times any per-sample width), about 32 MB
of float64; more reps are drawn in chunks of that size. The chunk size depends only on the shapes, so a
seed gives the same result on every machine."""

Statistic = Callable[[np.ndarray], float]


def _finite_array(values: ArrayLike, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.size == 0:
        raise ValueError(f"{name} is empty (shape {array.shape})")
    bad = ~np.isfinite(array)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name} holds a non-finite value {array[where]} at index {where}")
    return array


def _score_matrix(scores: ArrayLike, name: str = "scores") -> np.ndarray:
    matrix = np.asarray(scores, dtype=np.float64)
    if matrix.ndim != 2:
        raise ValueError(f"{name} must be a 2-D (runs, tasks) matrix, got shape {matrix.shape}")
    return _finite_array(matrix, name)


def _check_bootstrap_args(reps: int, confidence: float) -> int:
    reps = operator.index(reps)
    if reps < 1:
        raise ValueError(f"reps must be at least 1, got {reps}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in the open interval (0, 1), got {confidence}")
    return reps


def _percentile_interval(distribution: np.ndarray, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """Percentile interval over axis 0 of the bootstrap distribution, shape (reps, ...)."""
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(distribution, [tail, 100.0 - tail], axis=0)
    return low, high


def _chunk_size(elements_per_rep: int) -> int:
    return max(1, RESAMPLE_BUDGET // max(1, elements_per_rep))


def _stratified_resamples(matrix: np.ndarray, reps: int, chunk: int, rng: np.random.Generator) -> Iterator[np.ndarray]:
    """Yield resampled matrices in chunks of shape (k, runs, tasks), k <= chunk, ``reps`` in all: each
    column's rows drawn with replacement, independently of the other columns (stratified by task)."""
    runs, tasks = matrix.shape
    columns = np.arange(tasks)
    for start in range(0, reps, chunk):
        rows = rng.integers(0, runs, size=(min(chunk, reps - start), runs, tasks))
        yield matrix[rows, columns]


def _each_sample(statistic: Statistic, samples: np.ndarray) -> np.ndarray:
    return np.array([float(statistic(sample)) for sample in samples])


def _iqm_rows(samples: np.ndarray) -> np.ndarray:
    """Interquartile mean of each sample, pooled over all axes but the first: shape (k, ...) -> (k,)."""
    pooled = np.sort(samples.reshape(len(samples), -1), axis=1)
    n = pooled.shape[1]
    cut = int(IQM_TRIM * n)
    return pooled[:, cut : n - cut].mean(axis=1)


def _mean_rows(samples: np.ndarray) -> np.ndarray:
    return samples.reshape(len(samples), -1).mean(axis=1)


def iqm(scores: ArrayLike) -> float:
    """Interquartile mean of all scores pooled (runs and tasks alike): the mean of the middle 50 %,
    after cutting ``int(0.25 * n)`` of the ``n`` values from each end. Equal to
    ``scipy.stats.trim_mean(np.ravel(scores), 0.25)`` and to rliable's ``metrics.aggregate_iqm``
    (Agarwal et al. 2021, section 4.3).

    :param scores: any shape, usually (runs, tasks); non-empty and finite.
    """
    values = _finite_array(scores, "scores")
    return float(_iqm_rows(values.reshape(1, -1))[0])


def mean(scores: ArrayLike) -> float:
    """Mean of all scores pooled (rliable's ``metrics.aggregate_mean`` for one score matrix).

    :param scores: any shape, usually (runs, tasks); non-empty and finite.
    """
    return float(_finite_array(scores, "scores").mean())


_BATCHED_STATISTICS: dict[Callable[..., float], Callable[[np.ndarray], np.ndarray]] = {iqm: _iqm_rows, mean: _mean_rows}
"""Vectorized forms, over a chunk of resamples, of the statistics this module defines."""


def stratified_bootstrap_ci(
    scores: ArrayLike,
    statistic: Statistic = iqm,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int | None = 0,
) -> tuple[float, float]:
    """Stratified percentile-bootstrap interval of ``statistic`` (Agarwal et al. 2021, section 4.1;
    rliable's ``StratifiedBootstrap`` with ``method="percentile"``).

    For each task (column) independently the runs (rows) are resampled with replacement; the statistic
    is taken on the resampled (runs, tasks) matrix; that is repeated ``reps`` times and the interval is
    the percentile pair around ``confidence`` (2.5 and 97.5 at the default).

    :param scores: shape (runs, tasks).
    :param statistic: maps a (runs, tasks) matrix to a float; ``iqm`` and ``mean`` run vectorized,
        any other callable is called once per resample.
    :param reps: number of bootstrap resamples, at least 1.
    :param confidence: interval coverage in (0, 1).
    :param seed: seed of the resampling generator, ``np.random.default_rng(seed)``.
    :return: (low, high).
    """
    matrix = _score_matrix(scores)
    reps = _check_bootstrap_args(reps, confidence)
    batched = _BATCHED_STATISTICS.get(statistic) or partial(_each_sample, statistic)
    rng = np.random.default_rng(seed)
    chunk = _chunk_size(matrix.size)
    distribution = np.concatenate([batched(s) for s in _stratified_resamples(matrix, reps, chunk, rng)])
    low, high = _percentile_interval(distribution, confidence)
    return float(low), float(high)


def aggregate(scores: ArrayLike, reps: int = 2000, confidence: float = 0.95, seed: int | None = 0) -> dict:
    """The report's summary of one score matrix: IQM, its stratified bootstrap interval, and the mean.

    The key ``"ci95"`` is kept whatever ``confidence`` is; it defaults to 0.95 and the report uses the
    default, so the name is true there.

    :param scores: shape (runs, tasks).
    :return: ``{"iqm": float, "ci95": [low, high], "mean": float}``.
    """
    low, high = stratified_bootstrap_ci(scores, iqm, reps=reps, confidence=confidence, seed=seed)
    return {"iqm": iqm(scores), "ci95": [low, high], "mean": mean(scores)}


def _improvement_rows(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) of each sample pair: x (..., N, T) and y (..., K, T) -> (...,).

    Per task, (#{x > y} + 0.5 #{x == y}) / (N K) over the N x K pairs: the Mann-Whitney U statistic
    divided by N K.
    """
    xs = x[..., :, None, :]
    ys = y[..., None, :, :]
    pairs = (-3, -2)
    wins = np.count_nonzero(xs > ys, axis=pairs) + 0.5 * np.count_nonzero(xs == ys, axis=pairs)
    return (wins / (x.shape[-2] * y.shape[-2])).mean(axis=-1)


def probability_of_improvement(
    x: ArrayLike,
    y: ArrayLike,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int | None = 0,
) -> dict:
    """Average probability of improvement of algorithm X over Y (Agarwal et al. 2021, section 4.3;
    rliable's ``metrics.probability_of_improvement``).

    P(X > Y) = (1/M) sum over tasks m of P(X_m > Y_m), with
    P(X_m > Y_m) = (1 / (N K)) sum_i sum_j S(x_im, y_jm), S = 1 if x > y, 0.5 if equal, 0 otherwise.
    The interval resamples the runs of x and the runs of y independently, each stratified by task
    (rliable's ``StratifiedIndependentBootstrap``).

    :param x: shape (N runs, M tasks).
    :param y: shape (K runs, M tasks), the same tasks in the same order.
    :return: ``{"p": float, "ci95": [low, high]}``; the key stays ``"ci95"`` whatever ``confidence``.
    """
    xs = _score_matrix(x, "x")
    ys = _score_matrix(y, "y")
    if xs.shape[1] != ys.shape[1]:
        raise ValueError(f"x has {xs.shape[1]} tasks but y has {ys.shape[1]}: both need the same tasks")
    reps = _check_bootstrap_args(reps, confidence)
    rng = np.random.default_rng(seed)
    chunk = _chunk_size(xs.shape[0] * ys.shape[0] * xs.shape[1])  # the pairwise comparison array
    distribution = np.concatenate(
        [
            _improvement_rows(xb, yb)
            for xb, yb in zip(
                _stratified_resamples(xs, reps, chunk, rng),
                _stratified_resamples(ys, reps, chunk, rng),
            )
        ]
    )
    low, high = _percentile_interval(distribution, confidence)
    return {"p": float(_improvement_rows(xs, ys)), "ci95": [float(low), float(high)]}


def _profile_rows(samples: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Fraction of each sample's scores above each tau: (k, runs, tasks) -> (k, len(taus))."""
    pooled = samples.reshape(len(samples), 1, -1)
    return (pooled > taus[None, :, None]).mean(axis=2)


def _taus(taus: ArrayLike) -> np.ndarray:
    thresholds = _finite_array(taus, "taus")
    if thresholds.ndim != 1:
        raise ValueError(f"taus must be 1-D, got shape {thresholds.shape}")
    return thresholds


def performance_profile(scores: ArrayLike, taus: ArrayLike) -> np.ndarray:
    """Run-score distribution (Agarwal et al. 2021, section 4.2; rliable's ``create_performance_profile``
    with score distributions): for each tau the fraction of all (run, task) scores strictly above tau.

    :param scores: shape (runs, tasks).
    :param taus: shape (T,): thresholds.
    :return: shape (T,): fractions in [0, 1], non-increasing in tau.
    """
    matrix = _score_matrix(scores)
    return _profile_rows(matrix[None], _taus(taus))[0]


def performance_profile_ci(
    scores: ArrayLike,
    taus: ArrayLike,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int | None = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Performance profile with pointwise stratified percentile-bootstrap bands.

    :param scores: shape (runs, tasks).
    :param taus: shape (T,): thresholds.
    :return: (profile, low, high), each shape (T,).
    """
    matrix = _score_matrix(scores)
    thresholds = _taus(taus)
    reps = _check_bootstrap_args(reps, confidence)
    rng = np.random.default_rng(seed)
    chunk = _chunk_size(matrix.size * thresholds.size)
    distribution = np.concatenate(
        [_profile_rows(s, thresholds) for s in _stratified_resamples(matrix, reps, chunk, rng)]
    )
    low, high = _percentile_interval(distribution, confidence)
    return _profile_rows(matrix[None], thresholds)[0], low, high


def normalized(scores: ArrayLike, low: ArrayLike, high: ArrayLike) -> np.ndarray:
    """``(scores - low) / (high - low)`` elementwise with numpy broadcasting, so ``low`` and ``high``
    may be scalars or per-task arrays of shape (tasks,) against a (runs, tasks) matrix; ``low`` maps to 0
    and ``high`` to 1 (the human- or random-normalized scores of Agarwal et al. 2021).

    :raises ValueError: where ``high == low`` anywhere, naming the task index; where the shapes do not
        broadcast; on empty or non-finite inputs.
    """
    values = _finite_array(scores, "scores")
    lows = _finite_array(low, "low")
    highs = _finite_array(high, "high")
    try:
        np.broadcast_shapes(values.shape, lows.shape, highs.shape)
    except ValueError:
        raise ValueError(
            f"shapes do not broadcast: scores {values.shape}, low {lows.shape}, high {highs.shape}"
        ) from None
    span = highs - lows
    if (span == 0).any():
        if span.ndim == 0:
            raise ValueError(f"high == low == {float(lows)}: the normalization is undefined")
        where = tuple(int(i) for i in np.argwhere(span == 0)[0])
        raise ValueError(
            f"high == low == {float(np.broadcast_to(lows, span.shape)[where])} at task index {where[-1]}"
            f" (index {where}): the normalization is undefined"
        )
    return (values - lows) / span
