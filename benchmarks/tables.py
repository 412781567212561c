"""Rendering helpers shared by the leaderboard pages: markdown tables and stage-wise plots."""

from __future__ import annotations

import io
import textwrap
from collections.abc import Iterable, Sequence

from benchmarks.rows import Row, stagewise

__all__ = ["episodes_stage_plot", "markdown_table", "stage_plot", "task_table"]


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return "\n".join(lines + ["| " + " | ".join(str(c) for c in row) + " |" for row in rows])


def task_table(episodes: Sequence) -> str:
    """Markdown, one row per task: successes / episodes, and the failed episodes.

    Each failed episode is named by its init state and the stages it completed in order, ``init state
    (done/stages)``. ``episodes``: :class:`benchmarks.results.EpisodeRecord` objects.
    """
    by_task: dict[tuple[str, int], list] = {}
    for e in episodes:
        by_task.setdefault((e.suite, e.task_id), []).append(e)
    rows = []
    for (suite, task_id), eps in sorted(by_task.items()):
        eps = sorted(eps, key=lambda e: e.episode)
        failed = " ".join(f"{e.init_state} ({e.furthest_stage}/{e.num_stages})" for e in eps if not e.success)
        rows.append((suite, str(task_id), f"{sum(e.success for e in eps)}/{len(eps)}", failed or "-"))
    return markdown_table(("suite", "task", "success", "failed: init state (stages done/stages)"), rows)


def stage_plot(suite: str, curves: Sequence[tuple[str, Row]], title: str) -> bytes:
    """PNG bytes: one stage-wise curve per ``(legend label, row)`` on ``suite`` (x = stage k, y = % reaching it)."""
    return episodes_stage_plot([(label, row.suite_episodes(suite)) for label, row in curves], title)


def episodes_stage_plot(curves: Sequence[tuple[str, Sequence]], title: str) -> bytes:
    """PNG bytes: one stage-wise curve per ``(legend label, episodes)`` (x = stage k, y = % reaching it)."""
    from matplotlib.figure import Figure  # object API: no pyplot state, no display backend

    fig = Figure(figsize=(6, 4), dpi=100)
    ax = fig.subplots()
    for label, episodes in curves:
        counts = stagewise(episodes)
        x = list(range(1, len(counts) + 1))
        ax.plot(x, [100.0 * r / n for r, n in counts], marker="o", label=label)
        ax.set_xticks(x)
    ax.set(
        xlabel="stage k (stages 1..k completed in order)",
        ylabel="% of episodes (tasks with a stage k)",
        ylim=(0, 105),
        title=textwrap.fill(title, 64),  # a long title wraps instead of running off the figure
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()
