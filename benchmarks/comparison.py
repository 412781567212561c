"""Method comparisons for the leaderboard: spread over training seeds and differences with intervals.

Two numbers describe a learned method on a suite: the mean and standard deviation of the
per-seed success rates (training variance), and the pooled rate over all its episodes with a
95% Wilson interval (evaluation variance). A difference between two methods comes from
:func:`bootstrap_difference`: a two-level bootstrap that resamples the suite's tasks (the same
draw for both methods, since they meet the same tasks), then each method's episodes within each
drawn task, pooled over seeds; the interval is the 2.5th to 97.5th percentile of the resampled
differences. The average over suites resamples within each suite and averages the suites.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence

import numpy as np

from benchmarks.results import EpisodeRecord

__all__ = ["BOOTSTRAP_RESAMPLES", "bootstrap_difference", "seed_spread"]

BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
"""Fixed, so a regenerated leaderboard prints the same intervals."""


def seed_spread(rates: Sequence[float]) -> tuple[float, float | None]:
    """Mean and sample standard deviation (``None`` for one seed) of per-seed rates."""
    if not rates:
        raise ValueError("seed_spread needs at least one rate")
    mean = sum(rates) / len(rates)
    if len(rates) < 2:
        return mean, None
    return mean, math.sqrt(sum((r - mean) ** 2 for r in rates) / (len(rates) - 1))


def _by_task(episodes: Sequence[EpisodeRecord]) -> dict[tuple[str, int], np.ndarray]:
    out: dict[tuple[str, int], list[float]] = defaultdict(list)
    for e in episodes:
        out[e.suite, e.task_id].append(float(e.success))
    return {k: np.asarray(v) for k, v in out.items()}


def bootstrap_difference(
    a: Sequence[EpisodeRecord],
    b: Sequence[EpisodeRecord],
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float, float]:
    """``rate(a) - rate(b)`` in percentage points, with its 95% bootstrap interval (module docstring).

    Rates are means over the suites of the mean over each suite's tasks of the per-task success
    rate (with equal episodes per task, the pooled rate). Both record sets must cover the same
    tasks.

    Returns:
        ``(difference, low, high)`` in points.
    """
    tasks_a, tasks_b = _by_task(a), _by_task(b)
    if not tasks_a or set(tasks_a) != set(tasks_b):
        raise ValueError(
            f"both methods need episodes of the same tasks, got {sorted(tasks_a)} and {sorted(tasks_b)}"
        )
    suites = sorted({s for s, _ in tasks_a})
    rng = np.random.default_rng(seed)
    point = 0.0
    samples = np.zeros(resamples)
    for suite in suites:
        keys = sorted(k for k in tasks_a if k[0] == suite)
        point += np.mean([tasks_a[k].mean() - tasks_b[k].mean() for k in keys])
        drawn = rng.integers(len(keys), size=(resamples, len(keys)))  # tasks, shared by both methods
        diff = np.zeros(resamples)
        for slot in range(len(keys)):  # every drawn task gets fresh episode resamples of both methods
            for j, key in enumerate(keys):
                rows = np.flatnonzero(drawn[:, slot] == j)
                for sign, table in ((1.0, tasks_a), (-1.0, tasks_b)):
                    x = table[key]
                    diff[rows] += sign * x[rng.integers(len(x), size=(len(rows), len(x)))].mean(axis=1)
        samples += diff / len(keys)
    point, samples = 100.0 * point / len(suites), 100.0 * samples / len(suites)
    low, high = np.percentile(samples, [2.5, 97.5])
    return float(point), float(low), float(high)
