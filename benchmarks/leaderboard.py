"""Leaderboard: ``leaderboard/results/*.json`` -> ``leaderboard/README.md``, per-suite pages, stage-wise plots.

``python -m benchmarks.leaderboard [--results DIR] [--out DIR]`` regenerates everything from
the result files alone (no simulator). Runs with the same settings form one *measured row*
(:mod:`benchmarks.rows`), their episodes pooled over training seeds; each success rate carries
its episode count n and a 95% Wilson interval. The paper's numbers (:mod:`benchmarks.reported`)
are separate rows marked *reported* and never pooled.

Outputs (``--out``, default ``leaderboard``): ``README.md`` (the paper's Table II layout, the
sections other packages contribute (:class:`Section`, e.g. the paper's study,
:mod:`benchmarks.study.report`), the robustness tables, ablation tables for the config keys
MuGIL adds to MDT (``benchmarks.reported.ABLATIONS``), and the list of runs), ``<suite>.md``
(per-task success and stage-wise counts), ``stagewise-<suite>.png`` (one curve per row: x =
stage k, y = % of episodes that completed stages 1..k in order, among episodes of tasks that
have a stage k) and the sections' own files.
"""

from __future__ import annotations

import argparse
import os
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fnmatch import fnmatch
from functools import cache
from pathlib import Path
from typing import Any

from benchmarks.reported import ABLATIONS, PAPER, ReportedRow, rows_for
from benchmarks.results import RunResult, load_results
from benchmarks.robustness_report import robustness_files, robustness_section
from benchmarks.rows import Rate, Row, ablation_value, ratios, rows_from, stagewise, wilson_interval
from benchmarks.tables import markdown_table, stage_plot
from mugil_envs.errors import add_debug_option, run_main
from mugil_envs.files import write_bytes_atomic, write_text_atomic
from mugil_envs.tasks.suites import ALL_SUITES, EVAL_SUITES, SUITES, USER_SUITES

__all__ = ["Rate", "Row", "build", "main", "rows_from", "stagewise", "wilson_interval", "write"]
_GENERATED_PATTERNS = (
    "LIBERO-*.md",
    *(f"{s}.md" for s in USER_SUITES),
    "stagewise-*.png",
    "robustness-stagewise-*.png",
)
"""The leaderboard's own files besides README.md (a page per suite, user suites' included); a section declares its
own (:attr:`Section.patterns`). Every written file must match one (:func:`write` checks), so stale ones are always
found."""
SECTION_GROUP = "mugil_bench.leaderboard"
"""The entry-point group through which packages contribute leaderboard sections (``pyproject.toml``)."""


@dataclass(frozen=True)
class Section:
    """A part of the leaderboard that another package contributes, e.g. one study's comparison tables.

    The leaderboard imports no such package: it loads the :class:`Section` objects registered under
    :data:`SECTION_GROUP` (:func:`sections`) and calls them on the rows.

    Attributes:
        name: the section's name (its entry point's).
        markdown: ``rows -> lines`` of the leaderboard's README, after the main table (``[]``: nothing to show).
        files: ``rows -> {file name: text or PNG bytes}``, pages and plots of its own.
        patterns: glob patterns of every file ``files`` may write (for removing stale ones).
        readme: ``rows -> text`` of a block in the project's README, between ``readme_markers``.
        readme_markers: ``(begin, end)`` comment lines that delimit that block.
    """

    name: str
    markdown: Callable[[Sequence[Row]], list[str]]
    files: Callable[[Sequence[Row]], dict[str, str | bytes]] = lambda rows: {}
    patterns: tuple[str, ...] = ()
    readme: Callable[[Sequence[Row]], str] | None = None
    readme_markers: tuple[str, str] | None = None


@cache
def sections() -> tuple[Section, ...]:
    """The installed sections (entry points of :data:`SECTION_GROUP`), by name; read once per process."""
    from importlib.metadata import entry_points

    found = []
    for point in sorted(entry_points(group=SECTION_GROUP), key=lambda p: p.name):
        section = point.load()
        if not isinstance(section, Section):
            raise TypeError(
                f"entry point {point.name} = {point.value} must be a benchmarks.leaderboard.Section, "
                f"got {type(section).__name__}"
            )
        found.append(section)
    return tuple(found)


# --- rendering ------------------------------------------------------------------------------


def _flags(config: dict[str, Any]) -> tuple[str, str]:
    """The Table II columns ``Mixed Language`` and ``SAL`` (``–`` when the config does not say).

    A trained agent without MuGIL's fields (MDT: coarse language, no stage head) has neither.
    """
    if "train_preset" in config and not any(k in config for k in ABLATIONS):
        return "", ""
    mix = ratios(config.get("language_ratios"))
    mixed = "–" if mix is None else ("✓" if mix[1] + mix[2] > 0 else "")
    sal = config.get("sal_weight")
    sal_flag = "–" if not isinstance(sal, int | float) else ("✓" if sal > 0 else "")
    return mixed, sal_flag


def _seeds_note(row: Row, suite: str) -> str:
    k = len([s for s in row.seeds_on(suite) if s is not None])
    return f" ({k} seeds)" if k > 1 else ""


def _measured_cells(row: Row, suites: Sequence[str]) -> list[str]:
    """Each suite's pooled rate (saying how many training seeds it pools), then the average over the four."""
    cells = [r.cell() + _seeds_note(row, s) if (r := row.rate(s)) else "—" for s in suites]
    mean, pooled = row.average()
    if mean is None:
        avg = "—"
    elif pooled is None:
        ns = "/".join(str(row.rate(s).n) for s in EVAL_SUITES)
        avg = f"{mean:.1f} (mean of the suites; n = {ns} differ, so no pooled interval)"
    else:
        lo, hi = pooled.interval_pct
        avg = f"{mean:.1f} [{lo:.1f}, {hi:.1f}] n={pooled.n}"
    return [*cells, avg]


def _settings(config: dict[str, Any]) -> str:
    """MuGIL's two additions as they were set: the language ratios and SAL with its weight (empty for others)."""
    parts = []
    mix = ratios(config.get("language_ratios"))
    if mix is not None and mix[1] + mix[2] > 0:
        parts.append("mixed language " + ":".join(f"{r:g}" for r in mix))
    sal = config.get("sal_weight")
    if isinstance(sal, int | float) and sal > 0:
        parts.append(f"SAL λ = {sal:g}" + (" (observation tokens)" if config.get("sal_input") == "observation" else ""))
    return ", ".join(parts)


def _budget(config: dict[str, Any]) -> str:
    """The training budget a learned agent's config echo records: steps (or passes over the data) x batch."""
    epochs, per_epoch, batch = config.get("epochs"), config.get("steps_per_epoch"), config.get("batch_size")
    if not isinstance(epochs, int) or not isinstance(batch, int):
        return "—"
    if per_epoch == 0:
        return f"{epochs} passes × {batch}"
    return f"{epochs * per_epoch} steps × {batch}" if isinstance(per_epoch, int) else "—"


def _seed_count(row: Row) -> str:
    seeds = [s for s in row.seeds if s is not None]
    return str(len(seeds)) if seeds else "—"


def _reported_cells(r: ReportedRow, suites: Sequence[str]) -> list[str]:
    return [f"{r.success[s]:.1f}" if s in r.success else "—" for s in suites] + [f"{r.stated_average:.2f}"]


def _reported_source(r: ReportedRow) -> str:
    return f"*reported* (paper {r.table})"


def _columns(rows: Sequence[Row]) -> list[str]:
    extra = [s for s in SUITES if s not in EVAL_SUITES and any(row.rate(s) for row in rows)]
    return [*EVAL_SUITES, *extra]


def _main_table(rows: Sequence[Row]) -> str:
    """Every measured row: observation, budget, seeds, each suite and Avg.; MuGIL's settings where any row has them."""
    suites = _columns(rows)
    settings = any(_settings(row.config) for row in rows)
    header = [
        "Method",
        *(["MuGIL settings"] if settings else []),
        "Observation",
        "Training",
        "Seeds",
        *suites,
        "Avg.",
        "Source",
    ]
    body = [
        [
            row.name,
            *([_settings(row.config)] if settings else []),
            row.env,
            _budget(row.config),
            _seed_count(row),
            *_measured_cells(row, suites),
            row.describe(),
        ]
        for row in rows
    ]
    return markdown_table(header, body)


def _reported_table() -> str:
    """The paper's own Table II, apart from every measured number."""
    suites = list(EVAL_SUITES)
    header = ["Method", "Mixed Language", "SAL", *suites, "Avg.", "Source"]
    body = [
        [r.method, *_flags(r.config), *_reported_cells(r, suites), _reported_source(r)]
        for r in rows_for(table="Table II")
    ]
    return markdown_table(header, body)


def _ablation_table(key: str, rows: Sequence[Row]) -> str:
    suites = list(EVAL_SUITES)
    header = ["Method", key, *suites, "Avg.", "Source"]
    body = [
        [row.name, ablation_value(key, row.config), *_measured_cells(row, suites), row.describe()]
        for row in rows
        if key in row.config
    ]
    for r in rows_for(ablation=key):
        body.append([r.method, ablation_value(key, r.config), *_reported_cells(r, suites), _reported_source(r)])
    return markdown_table(header, body)


def _stage_plot(suite: str, rows: Sequence[Row]) -> bytes:
    curves = [(f"{row.name}, n={row.rate(suite).n}, success {row.rate(suite).pct:.1f}%", row) for row in rows]
    return stage_plot(suite, curves, f"{suite}: stage-wise success")


def _suite_page(suite: str, rows: Sequence[Row]) -> str:
    measured = [row for row in rows if row.rate(suite)]
    parts = [
        f"# {suite}",
        "",
        "Generated by `python -m benchmarks.leaderboard`; do not edit. [Leaderboard](README.md)",
        "",
    ]
    body = [[row.name, row.rate(suite).cell(), row.describe()] for row in measured]
    body += [
        [r.method, f"{r.success[suite]:.1f}", _reported_source(r)]
        for r in rows_for(table="Table II")
        if suite in r.success
    ]
    parts += ["## Success (%), 95% Wilson interval", "", markdown_table(["Method", suite, "Source"], body), ""]

    tasks = sorted({(e.task_id, e.task_name) for row in measured for e in row.suite_episodes(suite)})
    task_rows = []
    for task_id, task_name in tasks:
        cells = []
        for row in measured:
            eps = [e for e in row.suite_episodes(suite) if e.task_id == task_id]
            k = sum(e.success for e in eps)
            cells.append(f"{k}/{len(eps)} ({100.0 * k / len(eps):.0f}%)" if eps else "—")
        task_rows.append([f"{task_id}: {task_name}", *cells])
    task_table = markdown_table(["Task", *(r.name for r in measured)], task_rows)
    parts += ["## Per task (successes / episodes)", "", task_table, ""]

    curves = [stagewise(row.suite_episodes(suite)) for row in measured]
    depth = max(len(c) for c in curves)
    stage_rows = [
        [
            str(k + 1),
            *(f"{c[k][0]}/{c[k][1]} ({100.0 * c[k][0] / c[k][1]:.1f}%)" if k < len(c) else "—" for c in curves),
        ]
        for k in range(depth)
    ]
    parts += [
        "## Stage-wise success",
        "",
        "Episodes that completed stages 1..k in order, out of the episodes whose task has a stage k "
        "(tasks have 2 to 8 stages; `mugil_envs/tasks/TASKS.md` lists them).",
        "",
        f"![stage-wise success, {suite}](stagewise-{suite}.png)",
        "",
        markdown_table(["Stage k", *(r.name for r in measured)], stage_rows),
        "",
    ]
    return "\n".join(parts)


def _runs_table(results: Sequence[RunResult]) -> str:
    body = []
    for run in sorted(results, key=lambda r: r.run_id):
        commit = run.git.get("commit") or "unknown"
        commit = commit[:10] + ("-dirty" if run.git.get("dirty") else "")
        counts = defaultdict(int)
        for e in run.episodes:
            counts[e.suite] += 1
        suites = ", ".join(f"{s} {n}" for s, n in sorted(counts.items()))
        hw = run.hardware
        gpus = ", ".join(hw.get("gpus") or []) or "no GPU"
        body.append(
            [
                f"`{run.run_id}`",
                run.agent["label"],
                run.preset,
                suites or "—",
                f"`{commit}`",
                f"{hw.get('cpu')} ×{hw.get('cores')}, {gpus}",
                run.finished,
            ]
        )
    return markdown_table(["Run", "Agent", "Preset", "Episodes", "Commit", "Hardware", "Finished"], body)


def build(
    results: Sequence[RunResult], results_link: str = "results", extra: Sequence[Section] | None = None
) -> dict[str, str | bytes]:
    """Every leaderboard file from ``results``: ``{file name: text or PNG bytes}`` (pure).

    Args:
        results: loaded runs (:func:`benchmarks.results.load_results`).
        results_link: the results folder relative to the output folder, for links.
        extra: the contributed sections (default: :func:`sections`).
    """
    extra = sections() if extra is None else extra
    rows = rows_from(results)
    suites = [s for s in ALL_SUITES if any(row.rate(s) for row in rows)]
    files: dict[str, str | bytes] = {}
    parts = [
        "# MuGIL Bench leaderboard",
        "",
        f"Generated by `python -m benchmarks.leaderboard` from [`{results_link}/`]({results_link}/) "
        "(one JSON per evaluation run); do not edit by hand.",
        "",
    ]
    for section in extra:  # the contributed sections first: they hold the headline comparisons
        parts += section.markdown(rows)
    parts += [
        "## Every measured row (%), LIBERO suites",
        "",
        "Cells: success rate, 95% Wilson interval, n episodes, pooled over the row's runs (and over its training "
        "seeds, as the cell says). Avg. is the mean of the four suites, with the pooled interval when their n are "
        "equal. *Training*: steps (or passes over the demos) × batch.",
        "",
        _main_table(rows) if rows else "No measured runs yet: `python -m benchmarks.run --agent ...` adds one.",
        "",
        "## The paper's reported numbers",
        "",
        f"The paper's own Table II ({PAPER}; 20 rollouts per task, 224 x 224 images): not measured here, and never "
        "pooled with measured rows.",
        "",
        _reported_table(),
        "",
    ]
    parts += robustness_section(rows)
    if suites:
        parts += ["## Per suite", "", *(f"- [{s}]({s}.md): per-task success and stage-wise counts" for s in suites), ""]
        parts += ["## Stage-wise success", ""]
        parts += [f"![stage-wise success, {s}](stagewise-{s}.png)" for s in suites] + [""]
    for key, title in ABLATIONS.items():
        if any(key in row.config for row in rows):
            parts += [
                f"## Ablation: {title}",
                "",
                f"Rows by the config key `{key}`.",
                "",
                _ablation_table(key, rows),
                "",
            ]
    if results:
        parts += ["## Runs", "", _runs_table(results), ""]
    files["README.md"] = "\n".join(parts)
    for suite in suites:
        files[f"{suite}.md"] = _suite_page(suite, rows)
        files[f"stagewise-{suite}.png"] = _stage_plot(suite, [row for row in rows if row.rate(suite)])
    for section in extra:
        files.update(section.files(rows))
    files.update(robustness_files(rows))
    return files


def write(
    files: dict[str, str | bytes], out_dir: str | os.PathLike, extra: Sequence[Section] | None = None
) -> list[Path]:
    """Write ``files`` into ``out_dir`` atomically and delete generated files no longer produced."""
    out = Path(out_dir)
    patterns = (*_GENERATED_PATTERNS, *(p for s in (sections() if extra is None else extra) for p in s.patterns))
    undeclared = [n for n in files if n != "README.md" and not any(fnmatch(n, p) for p in patterns)]
    if undeclared:  # a new kind of page or plot: declare its pattern, or its stale copies would never be removed
        raise ValueError(f"generated files {undeclared} match none of the declared patterns {patterns}")
    written = [
        write_bytes_atomic(out / name, data.encode() if isinstance(data, str) else data) for name, data in files.items()
    ]
    for pattern in patterns:
        for stale in out.glob(pattern):
            if stale.name not in files:
                stale.unlink()
    return written


def write_readme(
    results: Sequence[RunResult], readme: str | os.PathLike, extra: Sequence[Section] | None = None
) -> Path:
    """Replace each section's block of ``readme`` (between its markers) with the section's text for ``results``."""
    path = Path(readme)
    text = path.read_text()
    rows = rows_from(results)
    for section in sections() if extra is None else extra:
        if section.readme is None or section.readme_markers is None:
            continue
        begin, end = section.readme_markers
        start, stop = text.find(begin), text.find(end, text.find(begin))
        if start < 0 or stop < start:
            raise ValueError(f"{path}: expected the {section.name} block's markers {begin!r} ... {end!r}")
        text = text[:start] + section.readme(rows) + text[stop + len(end) :]
    return write_text_atomic(path, text)


def main(argv: list[str] | None = None) -> int:
    """CLI: regenerate the leaderboard from the result files."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.leaderboard", description=__doc__.splitlines()[0])
    parser.add_argument("--results", default="leaderboard/results", help="folder of result JSON files")
    parser.add_argument("--out", default="leaderboard", help="folder for README.md, <suite>.md and plots")
    parser.add_argument(
        "--readme",
        default=None,
        help="a README whose study results block to regenerate (default: README.md when --results "
        "is the project's leaderboard/results, else none)",
    )
    add_debug_option(parser)
    args = parser.parse_args(argv)
    results = load_results(args.results)
    link = os.path.relpath(Path(args.results).resolve(), Path(args.out).resolve())
    written = write(build(results, results_link=Path(link).as_posix()), args.out)
    readme = args.readme if args.readme is not None else "README.md" if args.results == "leaderboard/results" else ""
    if readme:
        written.append(write_readme(results, readme))
    print(f"{len(results)} result files -> {len(written)} files in {args.out}")
    return 0


if __name__ == "__main__":  # run the imported module's main, so that sections see one Section class
    from benchmarks.leaderboard import main as _main

    raise SystemExit(run_main(_main, "python -m benchmarks.leaderboard"))
