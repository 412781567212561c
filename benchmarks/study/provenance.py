"""What the study's jobs trained on and what training them cost, as the leaderboard's study section lists them.

:func:`demo_lines`: which arms and seeds trained on which draw of a suite's demos (:attr:`benchmarks.rows.Row.demos`);
:func:`cost_lines`: each job's samples and training wall time (:attr:`benchmarks.rows.Row.training`).
"""

from __future__ import annotations

from benchmarks.rows import Row
from benchmarks.study.arms import TITLES
from benchmarks.tables import markdown_table
from mugil_envs.tasks.suites import EVAL_SUITES

__all__ = ["OTHER_DEMOS", "cost_lines", "demo_lines", "training_lines"]

OTHER_DEMOS = "(other demos)"
"""Marks a difference between arms trained on different demo sets of the suite (:attr:`Row.demos`)."""


def training_lines(main: dict[str, Row]) -> list[str]:
    """:func:`demo_lines`, then :func:`cost_lines`."""
    return demo_lines(main) + cost_lines(main)


def demo_lines(main: dict[str, Row]) -> list[str]:
    """Which arms and seeds were trained on which demo set of each suite (by the sets' digests)."""
    body, several = [], False
    for s in EVAL_SUITES:
        trained: dict[str, list[str]] = {}
        for label, row in sorted(main.items()):
            for seed in sorted((k for k in row.seeds if (k, s) in row.demos), key=lambda k: (k is None, k)):
                trained.setdefault(row.demos[seed, s], []).append(f"{label} s{seed}")
        body += [[s, f"`{digest[:10]}`", ", ".join(jobs)] for digest, jobs in trained.items()]
        several = several or len(trained) > 1
    if not several:
        return []
    return [
        "### Training data",
        "",
        "A suite's demos are generated deterministically, but a change to the simulation code or another CPU can "
        "change the expert's trajectories, and a later unit then trains on another draw. Differences between arms "
        f"trained on different draws are marked {OTHER_DEMOS}.",
        "",
        markdown_table(["Suite", "demos (digest)", "arms and training seeds trained on them"], body),
        "",
    ]


def cost_lines(main: dict[str, Row]) -> list[str]:
    """What each job's training cost, where its results record it (:attr:`Row.training`)."""
    body, cpus = [], set()
    for s in EVAL_SUITES:
        for label, row in sorted(main.items()):
            jobs = sorted((seed, cost) for (seed, suite), cost in row.training.items() if suite == s)
            if not jobs:
                continue
            cpus.update(cpu for _, (_, _, cpu) in jobs)
            samples = sorted({n for _, (n, _, _) in jobs})
            body.append(
                [
                    f"{TITLES.get(label, label)} · {s}",
                    ", ".join(str(seed) for seed, _ in jobs),
                    " / ".join(f"{n / 1e6:.2f} M" for n in samples),
                    ", ".join(f"{seconds / 3600:.1f}" for _, (_, seconds, _) in jobs),
                ]
            )
    if not body:
        return []
    return [
        "### Training cost",
        "",
        "Samples each job trained on (optimiser steps × batch) and the training loop's wall time per seed, read off "
        "its checkpoint's log (data loading, saves and steps redone after a stop are not counted). One core per job "
        "(`--jobs 2` on a 2-core machine, so two jobs shared it), on "
        f"{', '.join(sorted(cpus))}; the result files name each machine.",
        "",
        markdown_table(["Method · suite", "seeds", "samples per job", "hours per seed"], body),
        "",
    ]
