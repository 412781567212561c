"""The scripted expert against its targets, suite by suite, from the committed result files.

``python -m benchmarks.expert_report [--results leaderboard/results] [--write]`` pools the episodes of the
``scripted`` rows with exact physics and prints, per suite: the episodes; those set apart, because the
task's premise failed after settling (the episode's ``premise_ok``), MuJoCo reset the simulation as
unstable (``sim_stable``), or the task is out of reach as shipped (:data:`OUT_OF_REACH`, each with its
measured reason); the success rate on the rest, with its 95% Wilson
interval; the target and whether it is met; then each task's counted failures and the stage where they
stop. ``--write`` saves ``benchmarks/perf/results/expert.md``.

The targets: on the four base suites every task at least 45 of 50 and the average at least 96.6%
(the expert's rate before LIBERO-PRO's variants were measured); on the ``swap``, ``object``, ``lan``
and ``task`` variants at least 90% of the solvable episodes. The distractor (``with_*``) and shifted
(``temp_*``) variants have no target and are reported as measured.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from collections.abc import Sequence

from benchmarks.perf.report import emit
from benchmarks.results import EpisodeRecord, load_results
from benchmarks.rows import Rate, rows_from
from benchmarks.tables import markdown_table
from mugil_envs.errors import add_debug_option, run_main
from mugil_envs.tasks.suites import ALL_SUITES, EVAL_SUITES

__all__ = ["BASE_AVERAGE", "OUT_OF_REACH", "TARGETED", "expert_episodes", "failures", "main", "report"]

OUT_OF_REACH: dict[tuple[str, int], str] = {
    ("LIBERO-10-object", 0): "LIBERO-PRO's 1.5x alphabet soup can is 9.4 cm across; the Panda's fingers open 8 cm",
    ("LIBERO-10-object", 7): "LIBERO-PRO's 1.5x alphabet soup can is 9.4 cm across; the Panda's fingers open 8 cm",
    ("LIBERO-Object-object", 0): "LIBERO-PRO's 1.5x alphabet soup can is 9.4 cm across; the Panda's fingers open 8 cm",
    ("LIBERO-10-task", 3): (
        "the wine bottle (15.6 cm tall) stands 6 cm above the 6.8 cm deep bottom drawer, which jams on it short of "
        "closed; it fits only lying down, which a top-down grasp cannot place"
    ),
    ("LIBERO-Object-temp_y0.4", 5): "the basket's BDDL region lies at y = 10.25-10.27 m, off the table",
}
"""Tasks no top-down Panda grasp can solve as LIBERO-PRO ships them, with the measured reason (docs/expert.md)."""
TARGETED = ("swap", "object", "lan", "task")
"""The variant kinds with a target (90% of the solvable episodes)."""
BASE_AVERAGE = 96.6
"""The base suites' target average (%)."""
BASE_TASK = 45
"""Each base task's target: successes of 50."""


def expert_episodes(results_dir: str) -> tuple[list[EpisodeRecord], dict[str, list[str]]]:
    """The episodes of the ``scripted`` rows with exact physics (the leaderboard's expert rows).

    Also, per suite, the run ids they come from.
    """
    results = load_results(results_dir)
    rows = [r for r in rows_from(results) if r.label == "scripted" and "lean" not in r.env]
    runs = {run_id for row in rows for run_id in row.run_ids}
    sources: dict[str, list[str]] = defaultdict(list)
    for run in results:
        if run.run_id in runs:
            for suite in sorted({e.suite for e in run.episodes}):
                sources[suite].append(run.run_id)
    return [e for row in rows for e in row.episodes], dict(sources)


def _set_apart(e: EpisodeRecord) -> str:
    """Why ``e`` does not count against the expert: ``"premise"``, ``"unstable"``, ``"reach"``, or ``""``.

    ``"reach"``: its task is in :data:`OUT_OF_REACH`.
    """
    if e.premise_ok is False:
        return "premise"
    if e.sim_stable is False:
        return "unstable"
    return "reach" if (e.suite, e.task_id) in OUT_OF_REACH else ""


def _kind(suite: str) -> str:
    return next((k for k in TARGETED if suite.endswith(f"-{k}")), "")


def report(episodes: Sequence[EpisodeRecord], sources: dict[str, list[str]] | None = None) -> str:
    """The Markdown tables: per suite, then the base tasks below target and the tasks out of reach.

    ``sources``: per suite, the runs its episodes come from (a column of links), if given.
    """
    by_suite: dict[str, list[EpisodeRecord]] = defaultdict(list)
    for e in episodes:
        by_suite[e.suite].append(e)
    lines, base_rates, low_tasks = [], [], []
    for suite in (s for s in ALL_SUITES if s in by_suite):
        eps = by_suite[suite]
        why = [_set_apart(e) for e in eps]
        premise, reach = why.count("premise"), why.count("reach")
        recorded = any(e.sim_stable is not None for e in eps)  # files from before the field cannot say
        unstable = why.count("unstable") if recorded else "—"
        rate = Rate.of([e for e, w in zip(eps, why, strict=True) if not w])
        if suite in EVAL_SUITES:
            per_task = defaultdict(list)
            for e in eps:
                per_task[e.task_id].append(e.success)
            low = [(t, sum(s), len(s)) for t, s in sorted(per_task.items()) if sum(s) < BASE_TASK * len(s) / 50]
            low_tasks += [(suite, *t) for t in low]
            base_rates.append(Rate.of(eps))  # the average's target counts every episode, as it was set
            below = f"no: {len(low)} task{'s' if len(low) > 1 else ''} below"
            target, met = f"every task ≥ {BASE_TASK}/50", below if low else "yes"
        elif _kind(suite):
            target, met = "≥ 90% of the solvable", "yes" if rate.pct >= 90 else "no"
        else:
            target, met = "—", "—"
        runs = ", ".join(f"[{r}](../../../leaderboard/results/{r}.json)" for r in (sources or {}).get(suite, []))
        cells = [suite, len(eps), premise, unstable, reach, rate.cell(), target, met]
        lines.append(cells + ([runs] if sources else []))
    header = ["suite", "episodes", "premise failed", "unstable", "out of reach", "success on the rest", "target", "met"]
    out = [markdown_table(header + (["run"] if sources else []), lines)]
    if len(base_rates) == len(EVAL_SUITES):
        pooled = Rate(sum(r.successes for r in base_rates), sum(r.n for r in base_rates))
        met = "met" if pooled.pct >= BASE_AVERAGE else "not met"
        out += ["", f"Base suites, every episode: {pooled.cell()} (target ≥ {BASE_AVERAGE}%: {met})."]
    if low_tasks:
        out += ["", "Base tasks below 45/50: " + "; ".join(f"{s} task {t}: {k}/{n}" for s, t, k, n in low_tasks) + "."]
    reasons = sorted({(s, t, why) for (s, t), why in OUT_OF_REACH.items() if s in by_suite})
    if reasons:
        out += ["", "Out of reach as shipped:", ""] + [f"- {s} task {t}: {why}." for s, t, why in reasons]
    return "\n".join(out) + "\n"


def failures(episodes: Sequence[EpisodeRecord]) -> str:
    """Markdown, one row per task with counted failures: how many, and where the tracker's stages stop.

    Counted: not set apart for a failed premise, an unstable simulation or a task out of reach. An episode
    stops at the first stage it did not complete in order (``furthest_stage``), named ``kind object`` from
    the task's plan; ``done`` when every stage was reached once but the goal did not hold at the end.
    """
    from mugil_envs.tasks.stages import plan_for
    from mugil_envs.tasks.suites import get_task

    stops: dict[tuple[str, int], dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for e in episodes:
        if e.success or _set_apart(e):
            continue
        stages = plan_for(get_task(e.suite, e.task_id)).stages
        where = (
            "done"
            if e.furthest_stage >= len(stages)
            else f"{stages[e.furthest_stage].kind} {stages[e.furthest_stage].obj}"
        )
        stops[e.suite, e.task_id][where] += 1
    order = {s: i for i, s in enumerate(ALL_SUITES)}
    rows = [
        [suite, task, sum(by.values()), "; ".join(f"{w}: {n}" for w, n in sorted(by.items(), key=lambda x: -x[1]))]
        for (suite, task), by in sorted(stops.items(), key=lambda kv: (order[kv[0][0]], kv[0][1]))
    ]
    return markdown_table(["suite", "task", "failed", "where the stages stop (episodes)"], rows)


def main(argv: list[str] | None = None) -> None:
    """CLI: print (and with ``--write`` save) the expert's report."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.expert_report", description=__doc__.splitlines()[0])
    parser.add_argument("--results", default="leaderboard/results", help="folder of result files (default: ours)")
    parser.add_argument("--write", action="store_true", help="also write benchmarks/perf/results/expert.md")
    add_debug_option(parser)
    args = parser.parse_args(argv)
    episodes, sources = expert_episodes(args.results)
    if not episodes:
        raise ValueError(f"{args.results} holds no scripted result with exact physics")
    note = (
        f"From the episodes of the scripted rows in {args.results} (each result file names its own machine and date)."
    )
    emit(
        "expert",
        "The scripted expert against its targets",
        "\n" + report(episodes, sources) + "\n## Counted failures\n\n" + failures(episodes),
        args.write,
        note=note,
    )


if __name__ == "__main__":
    raise SystemExit(run_main(main, "python -m benchmarks.expert_report"))
