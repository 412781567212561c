"""The leaderboard's study section: MDT vs MuGIL under the study protocol, with seeds and differences.

Reads the measured rows of preset ``study`` (:mod:`benchmarks.study.runner`, one row per arm, pooled over
training seeds) and renders: per suite and on average, each method's mean ± s.d. over seeds and
its pooled rate with a Wilson interval; MuGIL − MDT with a 95% bootstrap interval
(:func:`benchmarks.comparison.bootstrap_difference`); ``predicted``, ``oracle-fine`` or ``oracle-both`` vs ``coarse``
language where both were run; MuGIL − MDT on LIBERO-PRO's perturbed suites where both were evaluated there; and
stage-wise plots with the methods' curves on the same axes.
"""

from __future__ import annotations

from collections.abc import Sequence

from benchmarks.comparison import BOOTSTRAP_RESAMPLES, bootstrap_difference, seed_difference, seed_spread
from benchmarks.leaderboard import Section
from benchmarks.results import EpisodeRecord
from benchmarks.rows import Rate, Row
from benchmarks.study.arms import (
    BUDGET_PAIRS,
    IMAGE_METHODS,
    LONG_METHODS,
    METHODS,
    PIXEL_CHECKS,
    PIXEL_METHODS,
    PRESET,
    ROBUSTNESS_PAIRS,
    SAL_PAIRS,
    TITLES,
)
from benchmarks.study.provenance import OTHER_DEMOS, training_lines
from benchmarks.tables import markdown_table, stage_plot
from mugil_envs.tasks.suites import EVAL_SUITES, ROBUSTNESS_SUITES, base_suite

__all__ = ["OTHER_DEMOS", "README_BEGIN", "README_END", "SECTION", "readme_results", "study_files", "study_section"]

PLOT = "study-stagewise-{suite}.png"
"""File name pattern of the 4000-step arms' stage-wise plots."""
LONG_PLOT = "study16k-stagewise-{suite}.png"
"""File name pattern of the 16000-step arms' stage-wise plots."""
PIXEL_PLOT = "study-rgb-stagewise-{suite}.png"
"""File name pattern of the pixel study's stage-wise plots."""


def _study_rows(rows: Sequence[Row], language: str = "coarse") -> dict[str, Row]:
    return {r.label: r for r in rows if r.preset == PRESET and r.language == language}


def _method_cell(row: Row | None, suites: Sequence[str]) -> str:
    """``mean ± s.d. (k seeds) · pooled [lo, hi] n=N`` over ``suites`` (their mean when several)."""
    if row is None or any(row.rate(s) is None for s in suites):
        return "—"
    per_seed = [row.seed_rates(s) for s in suites]
    k = min(len(r) for r in per_seed)
    seed_means = [sum(r[i].pct for r in per_seed) / len(suites) for i in range(k)]
    mean, sd = seed_spread(seed_means)
    spread = f"{mean:.1f} ± {sd:.1f} ({k} seeds)" if sd is not None else f"{mean:.1f} (1 seed)"
    rates = [row.rate(s) for s in suites]
    if len({r.n for r in rates}) > 1:  # pooling would weight the suites by their episodes: give their mean instead
        mean_pct = sum(r.pct for r in rates) / len(rates)
        return f"{spread} · {mean_pct:.1f} (mean of the suites' pooled rates, n = {'/'.join(str(r.n) for r in rates)})"
    pooled = Rate(sum(r.successes for r in rates), sum(r.n for r in rates))
    lo, hi = pooled.interval_pct
    return f"{spread} · {pooled.pct:.1f} [{lo:.1f}, {hi:.1f}] n={pooled.n}"


def _difference_cell(a: Row | None, b: Row | None, suites: Sequence[str]) -> str:
    if a is None or b is None or any(a.rate(s) is None or b.rate(s) is None for s in suites):
        return "—"
    diff, lo, hi = seed_difference(_by_seed(a, suites), _by_seed(b, suites))
    cell = f"{diff:+.1f} [{lo:+.1f}, {hi:+.1f}]"
    return cell if _same_demos(a, b, suites) else f"{cell} {OTHER_DEMOS}"


def _by_seed(row: Row, suites: Sequence[str]) -> dict:
    """``row``'s episodes of ``suites`` by training seed, from the seeds measured on every one of them."""
    seeds = [k for k in row.seeds if all(k in row.seeds_on(s) for s in suites)]
    return {k: [e for e in row.seeds[k] if e.suite in suites] for k in seeds}


def _same_demos(a: Row, b: Row, suites: Sequence[str], seeds: Sequence | None = None) -> bool:
    """Whether ``a`` and ``b`` were trained on the same demo sets for ``suites`` (true where either lacks a record)."""
    da, db = a.demo_sets(suites, seeds), b.demo_sets(suites, seeds)
    return not (da and db) or da == db


def _difference(a: Sequence[EpisodeRecord], b: Sequence[EpisodeRecord]) -> str:
    """Two pools of episodes of the same checkpoints (no seed level): the difference and its interval."""
    diff, lo, hi = bootstrap_difference(a, b)
    return f"{diff:+.1f} [{lo:+.1f}, {hi:+.1f}]"


def _seed_level(a: Row, b: Row, suite: str, seeds: Sequence) -> str:
    """``a − b`` on ``suite`` from their training ``seeds``, with the seed-level interval (:func:`seed_difference`)."""
    diff, lo, hi = seed_difference(
        {k: a.seed_episodes(suite, [k]) for k in seeds}, {k: b.seed_episodes(suite, [k]) for k in seeds}
    )
    return f"{diff:+.1f} [{lo:+.1f}, {hi:+.1f}]"


def _measured_suites(main: dict[str, Row], methods: Sequence[str]) -> list[str]:
    """The evaluation suites on which any of ``methods`` was measured, in :data:`EVAL_SUITES` order."""
    return [s for s in EVAL_SUITES if any(main[m].rate(s) for m in methods if m in main)]


def _comparison_table(main: dict[str, Row], methods: Sequence[str], average: bool) -> tuple[str, list[str]]:
    """The per-suite table of ``methods`` (the first is the baseline) and the suites it covers."""
    present = [m for m in methods if m in main]
    suites = _measured_suites(main, methods)
    base, others = methods[0], [m for m in present if m != methods[0]]
    header = ["Suite", *(TITLES[m] for m in present)]
    if base in main:
        header += [f"{TITLES[m]} − {TITLES[base]}" for m in others]
    sal = [(on, off) for on, off in SAL_PAIRS if on in present and off in present]
    header += ["SAL on − off"] * len(sal)
    groups = [(s, [s]) for s in suites] + ([("Avg. (4 suites)", list(EVAL_SUITES))] if average else [])
    body = []
    for label, group in groups:
        cells = [_method_cell(main[m], group) for m in present]
        if base in main:
            cells += [_difference_cell(main[m], main[base], group) for m in others]
        cells += [_difference_cell(main[on], main[off], group) for on, off in sal]
        body.append([label, *cells])
    return markdown_table(header, body), suites


def study_section(rows: Sequence[Row]) -> list[str]:
    """Markdown lines of the study section (empty without study rows): the headline per regime first."""
    main = _study_rows(rows)
    if not any(m in main for m in METHODS + LONG_METHODS + IMAGE_METHODS + PIXEL_METHODS):
        return []
    lines = [
        "## MDT vs MuGIL (study protocol)",
        "",
        "`python -m benchmarks.study`: 20 demos per task from freshly sampled scenes (LIBERO's fixed init states "
        "are held out), the same network for every arm (the `quick` training preset), 20 rollouts per task (n = 200 "
        "per suite and seed), suite step limits, coarse language. One headline table per regime: from pixels (the "
        "paper's claim) and from the privileged state; the other budgets and the checks follow. Each method cell: "
        "mean ± s.d. of the per-seed success rates (%) · the pooled rate over all seeds with its 95% Wilson interval "
        "and n. The Wilson interval covers evaluation noise only; the s.d. beside it is the training seeds'. "
        f"Differences: points, with a 95% hierarchical bootstrap interval ({BOOTSTRAP_RESAMPLES:,} resamples of each "
        "method's training seeds, then of tasks, then of episodes within each task, paired across methods).",
        "",
    ]
    lines += _variant_lines(
        main,
        PIXEL_METHODS,
        "From pixels: the paper's regime",
        "The policy reads the 64 px agentview frame (`fast` rendering) instead of the privileged "
        "state, as the paper's policies read the static camera: the `quick` preset's image network "
        "(ResNet-18 of width 16, MGF and CLA on), trained for the paper's budget of 50 passes over "
        "the suite's demo frames at batch 64, with bf16 matmuls; measured so far on {suites}.",
        plots=PIXEL_PLOT,
        average=True,
    )
    lines += _variant_lines(
        main,
        LONG_METHODS,
        "16000 training steps",
        "From the privileged state (proprio and object poses), trained for 16000 steps at batch 128: "
        "the privileged-state headline, measured so far on {suites}.",
        plots=LONG_PLOT,
        average=True,
    )
    if any(m in main for m in METHODS):
        table, suites = _comparison_table(main, METHODS, average=True)
        lines += [
            "### 4000 training steps",
            "",
            "From the privileged state, trained for 4000 steps: the study's first budget, which left the policies "
            "undertrained (the training-budget table below).",
            "",
            table,
            "",
            *(f"![study stage-wise, {s}]({PLOT.format(suite=s)})" for s in suites),
            *([""] if suites else []),
        ]
    lines += _variant_lines(
        main,
        ("mdt-rgb", *PIXEL_CHECKS),
        "From pixels: the checks",
        "`mdt-rgb` on LIBERO-Object (seed 0) against itself in float32, at 128 px, and trained "
        "for the `paper` preset's 50 epochs of 1000 steps (3.2 M samples).",
    )
    lines += _variant_lines(
        main,
        IMAGE_METHODS,
        "Image variant",
        "The same protocol with the policy reading a 64 px agentview frame (`fast` rendering) "
        "instead of the privileged state: the `quick` preset's image variant (ResNet-18 of width "
        "16, MGF on), 3000 steps at batch 64, demos recorded with frames.",
    )
    lines += _budget_lines(main)
    lines += _perturbation_lines(main)
    lines += _language_lines(rows, main)
    return lines + training_lines(main)


EVAL_LANGUAGES = {
    "predicted": "the fine instruction of the stage the agent's own SAL head names (a class covering several stages "
    "gives the first of them)",
    "oracle-fine": "the fine instruction of the stage the env's tracker says the episode is in (privileged)",
    "oracle-both": "the coarse instruction and that fine one together, the paper's *both* form (privileged)",
}
"""The evaluation languages compared with ``coarse`` on the same checkpoints, and what each feeds."""


def _language_lines(rows: Sequence[Row], main: dict[str, Row]) -> list[str]:
    """The subsection comparing each of :data:`EVAL_LANGUAGES` with coarse language, where both were run."""
    body, used = [], []
    for language in EVAL_LANGUAGES:
        other = _study_rows(rows, language)
        for m in other:
            for s in EVAL_SUITES:
                if not (other[m].rate(s) and m in main and main[m].rate(s)):
                    continue
                guided = other[m].suite_episodes(s)
                coarse = main[m].seed_episodes(s, other[m].seeds_on(s))
                body.append(
                    [
                        f"{m} · {s}",
                        f"`{language}`",
                        other[m].rate(s).cell(),
                        Rate.of(coarse).cell() + main[m].subset_note(s, other[m].seeds_on(s)),
                        _difference(guided, coarse),
                    ]
                )
                used += [language] if language not in used else []
    if not body:
        return []
    return [
        "### Language at evaluation",
        "",
        "The same checkpoints conditioned on another instruction than the coarse one: "
        + "; ".join(f"`{lang}` feeds {EVAL_LANGUAGES[lang]}" for lang in used)
        + ". Beside each, the coarse-language rate of the same training seeds.",
        "",
        markdown_table(["Arm · suite", "language", "success", "coarse (same seeds)", "difference (points)"], body),
        "",
    ]


def _variant_lines(
    main: dict[str, Row],
    methods: Sequence[str],
    title: str,
    about: str,
    plots: str | None = None,
    average: bool = False,
) -> list[str]:
    """A subsection comparing ``methods`` (the first the baseline), when any of them was measured.

    ``about`` may name the measured suites as ``{suites}``; ``plots``: the stage-wise plots' file name
    pattern (``{suite}``), embedded per measured suite (:func:`study_files` writes them); ``average``:
    add the four suites' average once every one of them was measured.
    """
    if not any(m in main for m in methods):
        return []
    complete = len(_measured_suites(main, methods)) == len(EVAL_SUITES)
    table, suites = _comparison_table(main, methods, average=average and complete)
    figures = [f"![{title}, stage-wise, {s}]({plots.format(suite=s)})" for s in suites] if plots else []
    return [
        f"### {title}",
        "",
        about.replace("{suites}", ", ".join(suites)),
        "",
        table,
        "",
        *figures,
        *([""] if figures else []),
    ]


def _budget_lines(main: dict[str, Row]) -> list[str]:
    """The training-budget table: each budget arm against its 4000-step arm on the same training seeds."""
    body = []
    for short, long in BUDGET_PAIRS:
        if short not in main or long not in main:
            continue
        for s in EVAL_SUITES:
            if not main[long].rate(s):
                continue
            a, b = _seed_episodes(main[long], main[short], s)
            if a and b:
                shared = _shared_seeds(main[long], main[short], s)
                demos = "same" if _same_demos(main[long], main[short], [s], shared) else "other draw"
                body.append(
                    [
                        f"{TITLES[short]} · {s}",
                        ", ".join(map(str, shared)),
                        demos,
                        Rate.of(b).cell(),
                        Rate.of(a).cell(),
                        _seed_level(main[long], main[short], s, shared),
                    ]
                )
    if not body:
        return []
    return [
        "### Training budget",
        "",
        "The same network and seeds trained for 16000 optimiser steps instead of the study's 4000. *Demos*: whether "
        "both budgets were trained on the same demo files of the suite (their digest); with another draw, the "
        "difference also holds the change of demos.",
        "",
        markdown_table(["Method · suite", "seeds", "demos", "4000 steps", "16000 steps", "16000 − 4000"], body),
        "",
    ]


def _shared_seeds(a: Row, b: Row, suite: str) -> list[int]:
    """The training seeds both ``a`` and ``b`` have episodes of ``suite`` from, in ascending order."""
    return sorted(k for k in a.seeds_on(suite) if k in b.seeds_on(suite))


def _seed_episodes(a: Row, b: Row, suite: str) -> tuple[list[EpisodeRecord], list[EpisodeRecord]]:
    """``a``'s and ``b``'s episodes of ``suite`` from the training seeds both have there."""
    seeds = _shared_seeds(a, b, suite)
    return a.seed_episodes(suite, seeds), b.seed_episodes(suite, seeds)


def _perturbation_lines(main: dict[str, Row]) -> list[str]:
    """MuGIL − MDT on each perturbed suite both were evaluated on, beside the same difference on its base suite."""
    body = []
    for mdt, mugil in ROBUSTNESS_PAIRS:
        if mdt not in main or mugil not in main:
            continue
        on_base: dict[tuple, str] = {}  # (base suite, seeds) -> its difference (one bootstrap per pair)
        for variant in ROBUSTNESS_SUITES:
            on_variant = set(main[mdt].seeds_on(variant))
            seeds = [k for k in main[mugil].seeds_on(variant) if k in on_variant]  # both arms perturbed
            if not seeds:
                continue
            a, b = main[mugil].seed_episodes(variant, seeds), main[mdt].seed_episodes(variant, seeds)
            key = (base_suite(variant), tuple(seeds))
            if key not in on_base:
                base_a, base_b = (main[mugil].seed_episodes(key[0], seeds), main[mdt].seed_episodes(key[0], seeds))
                on_base[key] = _seed_level(main[mugil], main[mdt], key[0], seeds) if base_a and base_b else ""
            if on_base[key]:
                body.append(
                    [
                        f"{variant} · {mdt} vs {mugil}",
                        Rate.of(b).cell(),
                        Rate.of(a).cell(),
                        _seed_level(main[mugil], main[mdt], variant, seeds),
                        on_base[key],
                    ]
                )
    if not body:
        return []
    return [
        "### Under perturbation (LIBERO-PRO)",
        "",
        "The same checkpoints evaluated on perturbed suites (`benchmarks.study --robustness`, 10 rollouts per "
        "task): MuGIL − MDT there, beside MuGIL − MDT on the base suite, both from the training seeds that "
        "both arms have on the variant.",
        "",
        markdown_table(["Variant · arms", "MDT", "MuGIL", "MuGIL − MDT", "MuGIL − MDT on the base suite"], body),
        "",
    ]


def _plot(suite: str, rows: dict[str, Row], methods: Sequence[str], budget: str) -> bytes:
    curves = []
    for m in methods:
        if m in rows and rows[m].rate(suite):
            k, rate = len(rows[m].seed_rates(suite)), rows[m].rate(suite)
            curves.append((f"{TITLES[m]} ({k} seed{'s' * (k != 1)}, n={rate.n}): {rate.pct:.1f}%", rows[m]))
    return stage_plot(suite, curves, f"{suite}: stage-wise success, study protocol, {budget}")


def study_files(rows: Sequence[Row]) -> dict[str, bytes]:
    """``study-stagewise-<suite>.png`` per suite with study rows; :data:`LONG_PLOT` per suite with 16000-step rows."""
    main = _study_rows(rows)
    files = {}
    for methods, pattern, budget in (
        (METHODS, PLOT, "4000 steps"),
        (LONG_METHODS, LONG_PLOT, "16000 steps"),
        (PIXEL_METHODS, PIXEL_PLOT, "from pixels, 50 passes"),
    ):
        for s in EVAL_SUITES:
            if any(m in main and main[m].rate(s) for m in methods):
                files[pattern.format(suite=s)] = _plot(s, main, methods, budget)
    return files


README_BEGIN, README_END = "<!-- study results: generated by python -m benchmarks.leaderboard -->", "<!-- end -->"
"""The markers around the README's results tables, which :func:`readme_results` writes."""


def _paper_difference(suites: Sequence[str]) -> str:
    from benchmarks.reported import REPORTED

    by = {r.method: r for r in REPORTED if r.table == "Table II"}
    mugil, mdt = by["MuGIL (mixed language + SAL)"], by["MDT"]
    return f"{sum(mugil.success[s] - mdt.success[s] for s in suites) / len(suites):+.1f}"


def _readme_table(main: dict[str, Row], methods: Sequence[str]) -> str:
    """Suites and their average: MDT, MuGIL with SAL off, MuGIL, MuGIL − MDT, SAL on − off, the paper's difference."""
    mdt, nosal, mugil = methods
    header = [  # the leaderboard's names, and its row labels, so that a reader finds each row in both
        "suite",
        *(f"{TITLES[m]} (`{m}`)" for m in methods),
        f"{TITLES[mugil]} − {TITLES[mdt]}",
        "SAL on − off",
        "the paper's MuGIL − MDT",
    ]
    suites = _measured_suites(main, methods)
    groups = [(s, [s]) for s in suites]
    if len(suites) == len(EVAL_SUITES):
        groups.append(("the four suites", list(EVAL_SUITES)))
    body = [
        [
            label,
            *(_method_cell(main.get(m), group) for m in methods),
            _difference_cell(main.get(mugil), main.get(mdt), group),
            _difference_cell(main.get(mugil), main.get(nosal), group),
            _paper_difference(group),
        ]
        for label, group in groups
    ]
    return markdown_table(header, body)


def readme_results(rows: Sequence[Row]) -> str:
    """The README's results tables, between :data:`README_BEGIN` and :data:`README_END`.

    The pixel study, then the privileged-state study at 16000 steps, each as far as it is measured.
    """
    main = _study_rows(rows)
    parts = []
    if any(m in main for m in PIXEL_METHODS):
        parts += [
            "**From pixels** (64 px agentview, 50 passes over the demos at batch 64; the paper's regime):",
            "",
            _readme_table(main, PIXEL_METHODS),
            "",
        ]
    if any(m in main for m in LONG_METHODS):
        parts += [
            "**Privileged state** (proprio + object poses, 16000 steps at batch 128):",
            "",
            _readme_table(main, LONG_METHODS),
            "",
        ]
    cell = (
        "Cells: success (%) as the mean ± s.d. over training seeds (k seeds) · the pooled rate with its 95% "
        "Wilson interval (evaluation noise only) and n. Differences: points with a 95% hierarchical bootstrap "
        "interval (training seeds, then tasks, then episodes); the paper's from its Table II."
    )
    return "\n".join([README_BEGIN, *parts, cell, README_END])


SECTION = Section(
    name="study",
    markdown=study_section,
    files=study_files,
    patterns=tuple(p.replace("{suite}", "*") for p in (PLOT, LONG_PLOT, PIXEL_PLOT)),
    readme=readme_results,
    readme_markers=(README_BEGIN, README_END),
)
"""The study's part of the leaderboard, registered as the ``study`` entry point of ``mugil_bench.leaderboard``."""
