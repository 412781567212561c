"""Leaderboard: ``leaderboard/results/*.json`` -> ``leaderboard/README.md``, per-suite pages, stage-wise plots.

``python -m benchmarks.leaderboard [--results DIR] [--out DIR]`` regenerates everything from
the result files alone (no simulator). Runs with the same agent (label, factory arguments),
preset, env settings, language, step limits and config form one *measured row*, their episodes
pooled; each success rate carries its episode count n and a 95% Wilson interval. The paper's
numbers (:mod:`benchmarks.reported`) are separate rows marked *reported* and never pooled.

Outputs (``--out``, default ``leaderboard``): ``README.md`` (the paper's Table II layout,
ablation tables when runs echo the config keys ``fine_language``, ``language_ratios`` or
``sal_weight``, and the list of runs), ``<suite>.md`` (per-task success and stage-wise counts)
and ``stagewise-<suite>.png`` (one curve per row: x = stage k, y = % of episodes that completed
stages 1..k in order, among episodes of tasks that have a stage k).
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks.reported import ABLATIONS, PAPER, ReportedRow, rows_for
from benchmarks.results import EpisodeRecord, RunResult, load_results, write_bytes_atomic
from mugil_envs.stages import count_stage_reaches
from mugil_envs.suites import EVAL_SUITES, SUITE_MAX_STEPS, SUITES

__all__ = ["Rate", "Row", "build", "main", "rows_from", "stagewise", "wilson_interval", "write"]

Z95 = 1.959963984540054
"""Two-sided 95% normal quantile."""
_GENERATED_PATTERNS = ("LIBERO-*.md", "stagewise-*.png")


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion, as fractions in [0, 1].

    Args:
        successes: number of successes, ``0 <= successes <= n``.
        n: number of trials, ``> 0``.
        z: normal quantile (default: 95% two-sided).
    """
    if n <= 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n > 0, got successes={successes}, n={n}")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class Rate:
    """A success count out of ``n`` episodes."""

    successes: int
    n: int

    @property
    def pct(self) -> float:
        """Success rate in percent."""
        return 100.0 * self.successes / self.n

    @property
    def interval_pct(self) -> tuple[float, float]:
        """95% Wilson interval in percent."""
        lo, hi = wilson_interval(self.successes, self.n)
        return 100.0 * lo, 100.0 * hi

    def cell(self) -> str:
        """``"70.0 [39.7, 89.2] n=10"``."""
        lo, hi = self.interval_pct
        return f"{self.pct:.1f} [{lo:.1f}, {hi:.1f}] n={self.n}"


@dataclass
class Row:
    """One measured leaderboard row: the pooled episodes of runs with the same settings."""

    label: str
    preset: str
    env: str
    language: str
    protocol: str
    config: dict[str, Any]
    run_ids: list[str] = field(default_factory=list)
    episodes: list[EpisodeRecord] = field(default_factory=list)
    variant: str = ""
    """What sets the row apart from others with the same label and preset (empty if none)."""

    @property
    def name(self) -> str:
        """Label, preset and variant, e.g. ``"mugil (quick)"``, ``"mugil (quick, fine_language=non_semantic)"``."""
        return f"{self.label} ({self.preset}{', ' + self.variant if self.variant else ''})"

    def describe(self) -> str:
        """What was measured: preset, observation mode and image size, language, protocol."""
        return f"measured · {self.preset} · {self.env} · {self.language} language · {self.protocol}"

    def suite_episodes(self, suite: str) -> list[EpisodeRecord]:
        """This row's episodes of ``suite``."""
        return [e for e in self.episodes if e.suite == suite]

    def rate(self, suite: str) -> Rate | None:
        """Pooled success over the suite's episodes (``None`` if none)."""
        eps = self.suite_episodes(suite)
        return Rate(sum(e.success for e in eps), len(eps)) if eps else None

    def average(self) -> tuple[float | None, Rate | None]:
        """Mean of the four evaluation suites' rates, and the pooled rate when their n are equal.

        With equal n the mean equals the pooled rate, so its Wilson interval applies; otherwise
        only the mean is given. ``(None, None)`` unless all four suites were evaluated.
        """
        rates = [self.rate(s) for s in EVAL_SUITES]
        if any(r is None for r in rates):
            return None, None
        mean = sum(r.pct for r in rates) / len(rates)
        pooled = Rate(sum(r.successes for r in rates), sum(r.n for r in rates))
        return mean, pooled if len({r.n for r in rates}) == 1 else None


def _env_label(env: dict[str, Any]) -> str:
    base = f"env v{env['env_version']}"
    if env.get("cameras"):
        return f"{env['obs_mode']} {'+'.join(env['cameras'])} {env['camera_size']}px {env['render_quality']} · {base}"
    return f"{env['obs_mode']} · {base}"


def _protocol_label(protocol: dict[str, Any]) -> str:
    limits = protocol["step_limits"]
    if all(SUITE_MAX_STEPS.get(s) == n for s, n in limits.items()):
        steps = "suite step limits"
    elif len(set(limits.values())) == 1:
        steps = f"{next(iter(limits.values()))} steps"
    else:
        steps = "step limits " + ", ".join(f"{s} {n}" for s, n in sorted(limits.items()))
    return f"{steps}, settle {protocol['settle_steps']}"


def rows_from(results: Iterable[RunResult]) -> list[Row]:
    """Group runs into measured rows (pooling their episodes), sorted by label and preset."""
    rows: dict[str, Row] = {}
    for run in results:
        row = Row(
            label=run.agent["label"],
            preset=run.preset,
            env=_env_label(run.env),
            language=run.protocol["language"],
            protocol=_protocol_label(run.protocol),
            config=run.config,
        )
        key = json.dumps(
            [
                row.label,
                run.agent.get("target"),
                run.agent.get("kwargs"),
                row.preset,
                row.env,
                row.language,
                row.protocol,
                row.config,
            ],
            sort_keys=True,
        )
        row = rows.setdefault(key, row)
        row.run_ids.append(run.run_id)
        row.episodes.extend(run.episodes)
    ordered = sorted(rows.values(), key=lambda r: (r.label, r.preset, r.env, r.language, r.protocol, r.run_ids))
    _name_variants(ordered)
    return ordered


def _name_variants(rows: Sequence[Row]) -> None:
    """Set :attr:`Row.variant` where rows share a label and preset: the settings that differ."""
    groups: dict[tuple[str, str], list[Row]] = defaultdict(list)
    for row in rows:
        groups[row.label, row.preset].append(row)
    for group in groups.values():
        if len(group) < 2:
            continue
        keys = sorted({k for row in group for k in row.config})
        differing = [k for k in keys if len({json.dumps(row.config.get(k), sort_keys=True) for row in group}) > 1]
        for row in group:
            parts = [
                f"{a}={getattr(row, a)}"
                for a in ("env", "language", "protocol")
                if len({getattr(r, a) for r in group}) > 1
            ]
            parts += [f"{k}={_ablation_value(k, row.config) if k in row.config else '—'}" for k in differing]
            row.variant = ", ".join(parts) or f"run {row.run_ids[0]}"


def stagewise(episodes: Sequence[EpisodeRecord]) -> list[tuple[int, int]]:
    """Stage-wise success counts over tasks with different numbers of stages.

    Args:
        episodes: records of one suite (any tasks).

    Returns:
        Per stage k (index k-1), ``(reached, eligible)``: episodes that completed stages 1..k in
        order, out of the episodes whose task has at least k stages.
    """
    by_task: dict[tuple[str, int], list[EpisodeRecord]] = defaultdict(list)
    for e in episodes:
        by_task[e.suite, e.task_id].append(e)
    depth = max((e.num_stages for e in episodes), default=0)
    reached, eligible = [0] * depth, [0] * depth
    for records in by_task.values():
        n = records[0].num_stages
        if any(r.num_stages != n for r in records):
            raise ValueError(f"task {records[0].suite} {records[0].task_id} has records with different num_stages")
        counts = count_stage_reaches([r.to_dict() for r in records], n)["ordered"]
        for k, c in enumerate(counts):
            reached[k] += c
            eligible[k] += len(records)
    return list(zip(reached, eligible, strict=True))


# --- rendering ------------------------------------------------------------------------------


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _ratios(value: Any) -> tuple[float, float, float] | None:
    if isinstance(value, dict) and set(value) == {"coarse", "fine", "both"}:
        value = [value["coarse"], value["fine"], value["both"]]
    if isinstance(value, list | tuple) and len(value) == 3 and all(isinstance(v, int | float) for v in value):
        return float(value[0]), float(value[1]), float(value[2])
    return None


def _ablation_value(key: str, config: dict[str, Any]) -> str:
    value = config.get(key)
    if key == "language_ratios" and _ratios(value) is not None:
        return " : ".join(f"{v:g}" for v in _ratios(value))
    if key == "sal_weight" and isinstance(value, int | float):
        return f"on (λ={value:g})" if value > 0 else "off"
    return str(value)


def _flags(config: dict[str, Any]) -> tuple[str, str]:
    """The Table II columns ``Mixed Language`` and ``SAL`` (``–`` when the config does not say)."""
    ratios = _ratios(config.get("language_ratios"))
    mixed = "–" if ratios is None else ("✓" if ratios[1] + ratios[2] > 0 else "")
    sal = config.get("sal_weight")
    sal_flag = "–" if not isinstance(sal, int | float) else ("✓" if sal > 0 else "")
    return mixed, sal_flag


def _measured_cells(row: Row, suites: Sequence[str]) -> list[str]:
    cells = [r.cell() if (r := row.rate(s)) else "—" for s in suites]
    mean, pooled = row.average()
    if mean is None:
        avg = "—"
    elif pooled is None:
        avg = f"{mean:.2f} n={sum(row.rate(s).n for s in EVAL_SUITES)}"
    else:
        lo, hi = pooled.interval_pct
        avg = f"{mean:.2f} [{lo:.1f}, {hi:.1f}] n={pooled.n}"
    return [*cells, avg]


def _reported_cells(r: ReportedRow, suites: Sequence[str]) -> list[str]:
    return [f"{r.success[s]:.1f}" if s in r.success else "—" for s in suites] + [f"{r.stated_average:.2f}"]


def _reported_source(r: ReportedRow) -> str:
    return f"*reported* (paper {r.table})"


def _columns(rows: Sequence[Row]) -> list[str]:
    extra = [s for s in SUITES if s not in EVAL_SUITES and any(row.rate(s) for row in rows)]
    return [*EVAL_SUITES, *extra]


def _main_table(rows: Sequence[Row]) -> str:
    suites = _columns(rows)
    header = ["Method", "Mixed Language", "SAL", *suites, "Avg.", "Source"]
    body = [[row.name, *_flags(row.config), *_measured_cells(row, suites), row.describe()] for row in rows]
    for r in rows_for(table="Table II"):
        body.append([r.method, *_flags(r.config), *_reported_cells(r, suites), _reported_source(r)])
    return _table(header, body)


def _ablation_table(key: str, rows: Sequence[Row]) -> str:
    suites = list(EVAL_SUITES)
    header = ["Method", key, *suites, "Avg.", "Source"]
    body = [
        [row.name, _ablation_value(key, row.config), *_measured_cells(row, suites), row.describe()]
        for row in rows
        if key in row.config
    ]
    for r in rows_for(ablation=key):
        body.append([r.method, _ablation_value(key, r.config), *_reported_cells(r, suites), _reported_source(r)])
    return _table(header, body)


def _stage_plot(suite: str, rows: Sequence[Row]) -> bytes:
    from matplotlib.figure import Figure  # object API: no pyplot state, no display backend

    fig = Figure(figsize=(6, 4), dpi=100)
    ax = fig.subplots()
    for row in rows:
        counts = stagewise(row.suite_episodes(suite))
        x = list(range(1, len(counts) + 1))
        y = [100.0 * r / n for r, n in counts]
        rate = row.rate(suite)
        ax.plot(x, y, marker="o", label=f"{row.name}, n={rate.n}, success {rate.pct:.1f}%")
        ax.set_xticks(x)
    ax.set_xlabel("stage k (stages 1..k completed in order)")
    ax.set_ylabel("% of episodes (tasks with a stage k)")
    ax.set_ylim(0, 105)
    ax.set_title(f"{suite}: stage-wise success")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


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
    parts += ["## Success (%), 95% Wilson interval", "", _table(["Method", suite, "Source"], body), ""]

    tasks = sorted({(e.task_id, e.task_name) for row in measured for e in row.suite_episodes(suite)})
    task_rows = []
    for task_id, task_name in tasks:
        cells = []
        for row in measured:
            eps = [e for e in row.suite_episodes(suite) if e.task_id == task_id]
            k = sum(e.success for e in eps)
            cells.append(f"{k}/{len(eps)} ({100.0 * k / len(eps):.0f}%)" if eps else "—")
        task_rows.append([f"{task_id}: {task_name}", *cells])
    parts += ["## Per task (successes / episodes)", "", _table(["Task", *(r.name for r in measured)], task_rows), ""]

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
        "(tasks have 2 to 8 stages; `mugil_envs/TASKS.md` lists them).",
        "",
        f"![stage-wise success, {suite}](stagewise-{suite}.png)",
        "",
        _table(["Stage k", *(r.name for r in measured)], stage_rows),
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
    return _table(["Run", "Agent", "Preset", "Episodes", "Commit", "Hardware", "Finished"], body)


def build(results: Sequence[RunResult], results_link: str = "results") -> dict[str, str | bytes]:
    """Every leaderboard file from ``results``: ``{file name: text or PNG bytes}`` (pure).

    Args:
        results: loaded runs (:func:`benchmarks.results.load_results`).
        results_link: the results folder relative to the output folder, for links.
    """
    rows = rows_from(results)
    suites = [s for s in SUITES if any(row.rate(s) for row in rows)]
    files: dict[str, str | bytes] = {}
    parts = [
        "# MuGIL Bench leaderboard",
        "",
        f"Generated by `python -m benchmarks.leaderboard` from [`{results_link}/`]({results_link}/) "
        "(one JSON per evaluation run); do not edit by hand.",
        "",
        "## Success rates (%), LIBERO suites",
        "",
        "Measured cells: success rate, 95% Wilson interval, n episodes (pooled over the row's runs). "
        "Avg. is the mean of the four suites; its interval is given when their n are equal. "
        f"*Reported* rows are the paper's own numbers ({PAPER}; 20 rollouts per task, 224 x 224 images), "
        "not measured here and never pooled with measured rows.",
        "",
        _main_table(rows),
        "",
    ]
    if not rows:
        parts += ["No measured runs yet: `python -m benchmarks.run --agent ...` adds one.", ""]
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
    return files


def write(files: dict[str, str | bytes], out_dir: str | os.PathLike) -> list[Path]:
    """Write ``files`` into ``out_dir`` atomically and delete generated files no longer produced."""
    out = Path(out_dir)
    written = [
        write_bytes_atomic(out / name, data.encode() if isinstance(data, str) else data) for name, data in files.items()
    ]
    for pattern in _GENERATED_PATTERNS:
        for stale in out.glob(pattern):
            if stale.name not in files:
                stale.unlink()
    return written


def main(argv: list[str] | None = None) -> int:
    """CLI: regenerate the leaderboard from the result files."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.leaderboard", description=__doc__.splitlines()[0])
    parser.add_argument("--results", default="leaderboard/results", help="folder of result JSON files")
    parser.add_argument("--out", default="leaderboard", help="folder for README.md, <suite>.md and plots")
    args = parser.parse_args(argv)
    results = load_results(args.results)
    link = os.path.relpath(Path(args.results).resolve(), Path(args.out).resolve())
    written = write(build(results, results_link=Path(link).as_posix()), args.out)
    print(f"{len(results)} result files -> {len(written)} files in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
