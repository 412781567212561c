"""Rendering helpers shared by the leaderboard pages: markdown tables and stage-wise plots."""

from __future__ import annotations

import io
from collections.abc import Iterable, Sequence

from benchmarks.rows import Row, stagewise

__all__ = ["markdown_table", "stage_plot"]


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return "\n".join(lines + ["| " + " | ".join(str(c) for c in row) + " |" for row in rows])


def stage_plot(suite: str, curves: Sequence[tuple[str, Row]], title: str) -> bytes:
    """PNG bytes: one stage-wise curve per ``(legend label, row)`` on ``suite`` (x = stage k, y = % reaching it)."""
    from matplotlib.figure import Figure  # object API: no pyplot state, no display backend

    fig = Figure(figsize=(6, 4), dpi=100)
    ax = fig.subplots()
    for label, row in curves:
        counts = stagewise(row.suite_episodes(suite))
        x = list(range(1, len(counts) + 1))
        ax.plot(x, [100.0 * r / n for r, n in counts], marker="o", label=label)
        ax.set_xticks(x)
    ax.set(xlabel="stage k (stages 1..k completed in order)", ylabel="% of episodes (tasks with a stage k)",
           ylim=(0, 105), title=title)  # fmt: skip
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()
