"""Validate a physics mode by its outcomes: per-task success of a run against a reference run, with intervals.

``python -m benchmarks.perf.physics_check --reference EXACT.json --candidate LEAN.json [--write]``
reads two result files of the same agent and episodes (for example the scripted expert over the 50
init states of the 40 tasks, once with ``physics="exact"`` and once with ``--physics lean``) and
prints, per task, both success counts with 95% Wilson intervals, whether the candidate's rate lies
inside the reference's interval, and how many paired episodes (same task, init state and seed)
changed outcome; per suite, both pooled rates with Wilson intervals and the candidate's difference
with a 95% bootstrap interval over tasks and episodes (:func:`benchmarks.comparison.bootstrap_difference`).
Lean physics is not bit-identical to LIBERO's, so this is how it is validated: the trajectories may
differ, the outcomes must not measurably. ``--write NAME`` saves the table as
``benchmarks/perf/results/NAME.md`` (default ``physics_check``).
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

from benchmarks.comparison import bootstrap_difference
from benchmarks.perf.report import emit
from benchmarks.results import load_result
from benchmarks.rows import wilson_interval
from benchmarks.tables import markdown_table

__all__ = ["compare", "main", "suite_summary"]


def _by_task(*runs) -> dict[tuple[str, int], dict[int, bool]]:
    out: dict[tuple[str, int], dict[int, bool]] = defaultdict(dict)
    for run in runs:
        for e in run.episodes:
            out[e.suite, e.task_id][e.episode] = bool(e.success)
    return out


def compare(reference, *candidates) -> tuple[list[list[str]], int, int]:
    """Table rows ``[suite, task, reference, candidate, inside, flipped]``, tasks inside, tasks compared.

    ``candidates``: one run, or several that together cover the reference's tasks (one per suite, say).
    """
    ref, cand = _by_task(reference), _by_task(*candidates)
    common = sorted(set(ref) & set(cand))
    if not common:
        raise ValueError("the two runs share no task: compare runs of the same suites and tasks")
    rows, inside = [], 0
    for key in common:
        episodes = sorted(set(ref[key]) & set(cand[key]))
        k_ref, k_cand, n = sum(ref[key][e] for e in episodes), sum(cand[key][e] for e in episodes), len(episodes)
        lo, hi = wilson_interval(k_ref, n)
        ok = lo <= k_cand / n <= hi
        inside += ok
        clo, chi = wilson_interval(k_cand, n)
        flipped = sum(ref[key][e] != cand[key][e] for e in episodes)
        rows.append(
            [
                key[0],
                str(key[1]),
                f"{k_ref}/{n} [{100 * lo:.0f}, {100 * hi:.0f}]",
                f"{k_cand}/{n} [{100 * clo:.0f}, {100 * chi:.0f}]",
                "yes" if ok else "**no**",
                str(flipped),
            ]
        )
    return rows, inside, len(common)


def suite_summary(reference, *candidates) -> list[list[str]]:
    """Table rows ``[suite, reference, candidate, candidate - reference]`` over the episodes both runs have."""
    ref = {(e.suite, e.task_id, e.episode): e for e in reference.episodes}
    cand = {(e.suite, e.task_id, e.episode): e for run in candidates for e in run.episodes}
    common = sorted(ref.keys() & cand.keys())
    rows = []
    for suite in sorted({k[0] for k in common}):
        keys = [k for k in common if k[0] == suite]
        a, b = [cand[k] for k in keys], [ref[k] for k in keys]
        diff, lo, hi = bootstrap_difference(a, b)
        rows.append([suite, _rate_cell(b), _rate_cell(a), f"{diff:+.1f} [{lo:+.1f}, {hi:+.1f}]"])
    return rows


def _rate_cell(episodes) -> str:
    k, n = sum(bool(e.success) for e in episodes), len(episodes)
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} = {100 * k / n:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(prog="python -m benchmarks.perf.physics_check", description=__doc__.splitlines()[0])
    p.add_argument("--reference", required=True, help="a result file (e.g. physics exact)")
    p.add_argument(
        "--candidate",
        required=True,
        nargs="+",
        help="result files of the same agent and episodes (e.g. lean), one or one per suite",
    )
    p.add_argument(
        "--write",
        nargs="?",
        const="physics_check",
        default=None,
        metavar="NAME",
        help="save as benchmarks/perf/results/NAME.md (default NAME: physics_check)",
    )
    p.add_argument("--note", default="", help="a sentence for the header, e.g. how the runs were made")
    args = p.parse_args(argv)
    reference, candidates = load_result(Path(args.reference)), [load_result(Path(c)) for c in args.candidate]
    modes = [run.env.get("physics", "exact") for run in (reference, *candidates)]
    if len(set(modes[1:])) != 1:
        raise SystemExit(f"the candidate runs mix physics modes {sorted(set(modes[1:]))}: compare one mode at a time")
    rows, inside, total = compare(reference, *candidates)
    names = ", ".join(f"`{c.run_id}`" for c in candidates)
    body = (
        f"Reference `{reference.run_id}` (physics {modes[0]}), candidate {names} (physics "
        f"{modes[1]}), agent {reference.agent['label']}. Success per task with 95% Wilson intervals; *inside*: "
        "the candidate's rate lies in the reference's interval; *flipped*: paired episodes (same task, init "
        f"state and seed) whose outcome differs.\n\n"
        + markdown_table(
            ["suite", "reference", "candidate", "candidate − reference (points)"], suite_summary(reference, *candidates)
        )
        + f"\n\n**{inside} of {total} tasks inside.**\n\n"
        + markdown_table(["suite", "task", "reference", "candidate", "inside", "flipped"], rows)
        + "\n"
    )
    emit(
        args.write or "physics_check",
        f"Physics {modes[1]} against {modes[0]}: outcomes per task",
        body,
        args.write is not None,
        note=args.note,
    )
    return 0 if inside == total else 1


if __name__ == "__main__":
    raise SystemExit(main())
