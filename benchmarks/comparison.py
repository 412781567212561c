"""Method comparisons for the leaderboard: spread over training seeds and differences with intervals.

Two numbers describe a learned method on a suite: the mean and standard deviation of the
per-seed success rates (training variance), and the pooled rate over all its episodes with a
95% Wilson interval (evaluation variance only: it says nothing of how much another training seed
would move the rate, which the s.d. beside it does).

A difference between two methods comes from :func:`seed_difference`, a hierarchical bootstrap
with the training seed as a level: each resample draws each method's seeds (with replacement,
from its own), the suite's tasks (one draw for both methods, which meet the same tasks), then
episodes within every drawn task, the same episode indices for every drawn seed of both methods
when all of them met the same episodes (the study's evaluations do: one run seed), else
independently per method. The interval is the 2.5th to 97.5th percentile of the resampled
differences; the average over suites resamples within each suite and averages the suites.
:func:`bootstrap_difference` is the same without the seed level (one pool of episodes per
method), for comparisons on one checkpoint (evaluation languages, perturbed suites of the same
checkpoints).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from benchmarks.results import EpisodeRecord

__all__ = ["BOOTSTRAP_RESAMPLES", "bootstrap_difference", "seed_difference", "seed_spread"]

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
        raise ValueError(f"both methods need episodes of the same tasks, got {sorted(tasks_a)} and {sorted(tasks_b)}")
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


def _seed_table(
    seeds: Mapping[Any, Sequence[EpisodeRecord]], suite: str, tasks: list[tuple[str, int]]
) -> tuple[np.ndarray, list]:
    """``(S, K, E)`` successes of one method's seeds on ``suite``'s ``tasks`` and the episode keys of each task."""
    table, keys = [], None
    # by training seed, not by the order the result files were read in: a renamed file moves no draw
    for seed, episodes in sorted(seeds.items(), key=lambda item: (item[0] is None, str(item[0]))):
        by_task: dict[tuple[str, int], dict[Any, float]] = defaultdict(dict)
        for e in episodes:
            if e.suite == suite:
                by_task[e.suite, e.task_id][e.key] = float(e.success)
        if sorted(by_task) != tasks:
            raise ValueError(f"seed {seed!r} has episodes of tasks {sorted(by_task)} on {suite}, expected {tasks}")
        these = [sorted(by_task[t]) for t in tasks]
        if len({len(k) for k in these}) != 1 or (keys is not None and these != keys):
            raise ValueError(
                f"the seeds of a method need the same episodes on every task of {suite} (seed {seed!r} differs)"
            )
        keys = these
        table.append([[by_task[t][k] for k in ks] for t, ks in zip(tasks, these, strict=True)])
    return np.asarray(table), keys


def seed_difference(
    a: Mapping[Any, Sequence[EpisodeRecord]],
    b: Mapping[Any, Sequence[EpisodeRecord]],
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float, float]:
    """``rate(a) - rate(b)`` in points with its 95% hierarchical bootstrap interval (module docstring).

    Args:
        a: one method's episodes by training seed; every seed covers the same tasks, and every seed
            met the same episodes.
        b: the other method's, likewise (on the same tasks).
        resamples: bootstrap resamples.
        seed: the resampling generator's seed.

    Returns:
        ``(difference, low, high)``: the difference of the means over seeds of each seed's rate (the
        mean over the suites of the mean over tasks), and the interval, in points.
    """
    if not a or not b:
        raise ValueError("seed_difference needs at least one training seed of each method")
    suites = sorted({e.suite for eps in (*a.values(), *b.values()) for e in eps})
    rng = np.random.default_rng(seed)
    point, samples = 0.0, np.zeros(resamples)
    for suite in suites:
        tasks = sorted({(e.suite, e.task_id) for eps in a.values() for e in eps if e.suite == suite})
        (ta, keys_a), (tb, keys_b) = _seed_table(a, suite, tasks), _seed_table(b, suite, tasks)
        point += ta.mean() - tb.mean()
        k = len(tasks)
        drawn = rng.integers(k, size=(resamples, k))  # tasks, shared by both methods
        paired = keys_a == keys_b
        episodes = rng.integers(ta.shape[2], size=(resamples, k, ta.shape[2]))
        diff = np.zeros(resamples)
        for sign, table in ((1.0, ta), (-1.0, tb)):
            seeds = rng.integers(len(table), size=(resamples, len(table)))
            if not paired and table is tb:
                episodes = rng.integers(tb.shape[2], size=(resamples, k, tb.shape[2]))
            for r0 in range(0, resamples, 1000):  # blocks keep the gathered array small
                r = slice(r0, r0 + 1000)
                values = table[seeds[r][:, :, None, None], drawn[r][:, None, :, None], episodes[r][:, None]]
                diff[r] += sign * values.mean(axis=(1, 2, 3))
        samples += diff
    point, samples = 100.0 * point / len(suites), 100.0 * samples / len(suites)
    low, high = np.percentile(samples, [2.5, 97.5])
    return float(point), float(low), float(high)
