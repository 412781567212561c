"""The leaderboard's robustness section: each measured row on LIBERO-PRO's perturbed suites against its base suite.

For every row with episodes on a robustness variant (``MuGIL/LIBERO-Object-swap``, ...) and on the
variant's base suite, one table line: the base and perturbed success (Wilson intervals), and the
drop in points, base - perturbed, with a 95% bootstrap interval over tasks and episodes (task ``k``
of a variant is paired with task ``k`` of its base suite: :func:`benchmarks.comparison.bootstrap_difference`).
A variant whose tasks are not its base suite's in the same order (LIBERO-PRO's distractor scenes built
elsewhere: :func:`mugil_envs.tasks.suites.paired_with_base`) gets the drop without an interval.
Per variant, one stage-wise plot puts each row's base and perturbed curves on the same axes, so the
stage at which a perturbation breaks a policy is where its two curves part.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from benchmarks.comparison import bootstrap_difference
from benchmarks.results import EpisodeRecord
from benchmarks.rows import Rate, Row
from benchmarks.tables import episodes_stage_plot, markdown_table
from mugil_envs.tasks.suites import ROBUSTNESS_SUITES, base_suite, paired_with_base

__all__ = ["robustness_files", "robustness_section", "variants_measured"]


def variants_measured(rows: Sequence[Row]) -> list[str]:
    """The robustness variants some row has episodes of, and of their base suite too, in table order."""
    return [v for v in ROBUSTNESS_SUITES if _measured(rows, v)]


def _as_base(episodes: Sequence[EpisodeRecord], base: str) -> list[EpisodeRecord]:
    return [dataclasses.replace(e, suite=base) for e in episodes]


def _paired(row: Row, variant: str) -> tuple[list[EpisodeRecord], list[EpisodeRecord]]:
    """``row``'s base-suite and ``variant`` episodes, both from the training seeds evaluated on ``variant``.

    A row that pools several seeds on its base suite but was perturbed with only some of them is
    compared on those checkpoints alone, so the drop is measured on the same models.
    """
    seeds = row.seeds_on(variant)
    return row.seed_episodes(base_suite(variant), seeds), row.seed_episodes(variant, seeds)


def _drop(base: Sequence[EpisodeRecord], variant: Sequence[EpisodeRecord]) -> str:
    if not paired_with_base(variant[0].suite):
        return f"{Rate.of(base).pct - Rate.of(variant).pct:+.1f} (other tasks: no paired interval)"
    perturbed = _as_base(variant, base[0].suite)
    try:
        diff, lo, hi = bootstrap_difference(base, perturbed)
    except ValueError:  # the two cover different task ids: no paired interval
        return f"{Rate.of(base).pct - Rate.of(variant).pct:+.1f} (tasks differ: no interval)"
    return f"{diff:+.1f} [{lo:+.1f}, {hi:+.1f}]"


def _measured(rows: Sequence[Row], variant: str) -> list[tuple[Row, list[EpisodeRecord], list[EpisodeRecord]]]:
    """(row, its base episodes, its variant episodes) for each row with both, from the same seeds."""
    pairs = [(row, *_paired(row, variant)) for row in rows]
    return [(row, base, perturbed) for row, base, perturbed in pairs if base and perturbed]


def robustness_section(rows: Sequence[Row]) -> list[str]:
    """Markdown lines of the README's robustness section (none when no row has variant episodes)."""
    variants = variants_measured(rows)
    if not variants:
        return []
    body = []
    for variant in variants:
        for row, base, perturbed in _measured(rows, variant):
            body.append(
                [
                    f"[{variant}]({variant}.md)",
                    row.name,
                    Rate.of(base).cell() + row.subset_note(base_suite(variant), row.seeds_on(variant)),
                    Rate.of(perturbed).cell(),
                    _drop(base, perturbed),
                ]
            )
    return [
        "## Robustness (LIBERO-PRO perturbations)",
        "",
        "Each row on a perturbed suite against its own episodes of the base suite, both from the training "
        "seeds evaluated on the variant: success (%) with its "
        "95% Wilson interval, and the drop in points (base - perturbed) with a 95% bootstrap interval over "
        "tasks and episodes (task k of a variant paired with task k of its base; a variant built in another scene, "
        "with other tasks, has no interval). The plots put each row's "
        "base and perturbed stage-wise curves on the same axes.",
        "",
        markdown_table(["Variant", "Method", "Base suite", "Perturbed", "Drop (points)"], body),
        "",
        *(f"![stage-wise, {v} against {base_suite(v)}](robustness-stagewise-{v}.png)" for v in variants),
        "",
    ]


def robustness_files(rows: Sequence[Row]) -> dict[str, bytes]:
    """``robustness-stagewise-<variant>.png``: base and perturbed curves of every row, per measured variant."""
    files = {}
    for variant in variants_measured(rows):
        base = base_suite(variant)
        curves = []
        for row, on_base, perturbed in _measured(rows, variant):
            for suite, episodes in ((base, on_base), (variant, perturbed)):
                curves.append((f"{row.name}, {suite}: {Rate.of(episodes).pct:.1f}%", episodes))
        files[f"robustness-stagewise-{variant}.png"] = episodes_stage_plot(curves, f"{variant} against {base}")
    return files
